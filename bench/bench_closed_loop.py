"""Closed-loop benchmark: a 20 s paper run (backstepping, adaptive), compiled.

Prints, per controller and control mode: cold build (fresh cache folder: codegen + gcc), cached
start (a new process loading the library from the disk cache), wall time of a run (best of 20),
the CPU time of the run (best of 20, ``time.thread_time``: a busy machine inflates it far less
than the wall time), cost per RK4 step, the step's size (``Function.n_instructions()`` of the
SX step) and the CPU time per instruction, and the real-time factor. Never asserts on time.

    python bench/bench_closed_loop.py [--controller adaptive] [--mode sampled]

The JSBSim comparison of issue 9 (adaptive, sampled, against JSBSim's F-16 in the same process)
is ``bench/bench_jsbsim.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
from flightctl.sim.closed_loop import ClosedLoopConfig, build_step
from flightctl.sim.scenario import paper_scenario
from flightctl.sim.simulate import execute, run_function, setup_run
from flightctl.uncertainty.modeling_error import paper
ctrl, mode = sys.argv[1], sys.argv[2]
cfg = ClosedLoopConfig(controller=ctrl, control_mode=mode)
t1 = time.perf_counter()
setup = setup_run(cfg, paper_scenario(), paper())
fun, info = run_function(cfg, setup.steps)
t2 = time.perf_counter()
walls, cpus = [], []
for _ in range(20):
    c0 = time.thread_time()
    walls.append(execute(cfg, setup)[2])
    cpus.append(time.thread_time() - c0)
print(json.dumps({"import_s": t1 - t0, "build_s": t2 - t1, "cached": info.cached,
                  "backend": info.backend, "steps": setup.steps, "best_run_s": min(walls),
                  "median_run_s": sorted(walls)[10], "best_cpu_s": min(cpus),
                  "n_instructions": build_step(cfg.structure()).n_instructions()}))
"""


def child(ctrl: str, mode: str, cache: str) -> dict:
    env = dict(os.environ, FLIGHTCTL_CACHE_DIR=cache)
    src = os.path.join(os.path.dirname(__file__), "..", "src")
    env["PYTHONPATH"] = os.path.abspath(src) + os.pathsep + env.get("PYTHONPATH", "")
    out = subprocess.run(
        [sys.executable, "-c", CHILD, ctrl, mode],
        env=env,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", action="append", help="only these controllers (repeatable)")
    ap.add_argument("--mode", action="append", choices=("sampled", "continuous"))
    args = ap.parse_args(argv)
    from flightctl.control.registry import names

    load = os.getloadavg()
    print(
        "20 s paper run (Table 1 error), dt 5 ms = 4000 RK4 steps, one core; load average "
        f"{load[0]:.1f} (2 cores: timings of a busy machine are noisy, the CPU time less so)"
    )
    print(
        f"{'controller':<14}{'mode':<12}{'cold build':>11}{'cached':>9}{'run':>9}{'cpu':>9}"
        f"{'per step':>10}{'instr':>7}{'ns/instr':>9}{'x real time':>12}"
    )
    for ctrl in args.controller or names():
        for mode in args.mode or ("sampled", "continuous"):
            with tempfile.TemporaryDirectory() as cache:
                cold = child(ctrl, mode, cache)
                warm = child(ctrl, mode, cache)
            run, cpu, n = warm["best_run_s"], warm["best_cpu_s"], warm["n_instructions"]
            per_step = cpu / warm["steps"]
            print(
                f"{ctrl:<14}{mode:<12}{cold['build_s']:>10.2f}s{warm['build_s']:>8.3f}s"
                f"{run * 1e3:>7.1f}ms{cpu * 1e3:>7.1f}ms{per_step * 1e6:>8.2f}us{n:>7d}"
                f"{per_step / n * 1e9:>9.3f}{20.0 / run:>12.0f}"
            )
    print(
        "cold build = trim + SX graph + C codegen + gcc -O3; cached = trim + graph + hash + "
        "load of the cached library in a new process (import time excluded); run = wall time "
        "of the compiled call, cpu = CPU time of execute(); per step and ns/instr from the CPU "
        "time; instr = SX instructions of one step"
    )


if __name__ == "__main__":
    main()
