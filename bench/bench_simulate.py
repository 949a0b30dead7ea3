"""The Python around a run: ``simulate()`` end to end against its compiled run (``execute``).

The adaptive paper run (Table 1 error, 4,000 RK4 steps of 5 ms, warm compile and trim caches)
timed three ways, alternately, best of ``--rounds``: ``simulate(cfg, modeling_error=paper())``
as a user calls it (setup, memory check, the compiled run, the trajectory and its divergence
checks), ``execute(cfg, setup)`` (the compiled run with its buffers), and the compiled function
alone on reused buffers. Wall and CPU time of this thread (``time.thread_time``: less inflated
by a busy machine). Issue 22's target: simulate within 1.5x of execute. Prints, never asserts.

    python bench/bench_simulate.py [--rounds 30] [--controller adaptive]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

TARGET_RATIO = 1.5


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=30)
    ap.add_argument("--controller", default="adaptive")
    args = ap.parse_args(argv)
    from flightctl.sim.closed_loop import ClosedLoopConfig
    from flightctl.sim.scenario import paper_scenario
    from flightctl.sim.simulate import execute, run_function, setup_run, simulate
    from flightctl.uncertainty.modeling_error import paper

    cfg = ClosedLoopConfig(controller=args.controller)
    err = paper()
    simulate(cfg, modeling_error=err)  # compile / load, trim: not timed
    setup = setup_run(cfg, paper_scenario(), err)
    run, _ = run_function(cfg, setup.steps)
    buf, evaluate = run.buffer()
    keep = [
        np.ascontiguousarray(setup.z0),
        np.ascontiguousarray(setup.step_inputs().T),
        np.ascontiguousarray(setup.params.vector()),
    ]
    for i, a in enumerate(keep):
        buf.set_arg(i, memoryview(a))
    res = [np.empty((setup.steps, run.size1_out(i))) for i in range(2)]
    for i, a in enumerate(res):
        buf.set_res(i, memoryview(a))
    calls = {
        "simulate()": lambda: simulate(cfg, modeling_error=err),
        "execute()": lambda: execute(cfg, setup),
        "compiled call alone": evaluate,
    }
    best = {k: [float("inf"), float("inf")] for k in calls}
    for _ in range(args.rounds):
        for name, call in calls.items():
            t0, c0 = time.perf_counter(), time.thread_time()
            call()
            wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
            best[name] = [min(best[name][0], wall), min(best[name][1], cpu)]
    load = os.getloadavg()
    print(
        f"{args.controller} paper run, Table 1 error, {setup.steps} steps; best of "
        f"{args.rounds}; load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f}"
    )
    print(f"  {'':<22}{'wall':>10}{'cpu':>10}")
    for name, (wall, cpu) in best.items():
        print(f"  {name:<22}{wall * 1e3:>8.2f}ms{cpu * 1e3:>8.2f}ms")
    (sw, sc), (ew, ec) = best["simulate()"], best["execute()"]
    verdict = "met" if max(sw / ew, sc / ec) <= TARGET_RATIO else "NOT met"
    print(
        f"  simulate / execute: wall {sw / ew:.2f}, cpu {sc / ec:.2f} "
        f"(target <= {TARGET_RATIO}: {verdict})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
