"""flightctl's adaptive 20 s paper run against JSBSim's F-16, timed in one process.

JSBSim (``pip install jsbsim``, the ``bench`` extra) flies its own F-16 (aircraft "f16", with
the flight-control system of its ``f16.xml``) for 20 s of simulated time: trimmed at the
paper's condition (500 ft/s, 10,000 ft), engine running, ``fdm.run()`` called in a Python loop
at JSBSim's default rate (120 Hz: 2,400 calls). flightctl flies the run of
``bench/bench_closed_loop.py``: the adaptive controller (Theorem 2, R1), sampled-data control,
the Table 1 modeling error, 4,000 RK4 steps of 5 ms, one ``execute`` call (the compiled run,
cached; its buffers and checks included).

The two are timed alternately, ``--rounds`` times each, after a warm-up; the table gives the
best wall time and the best CPU time of this thread (``time.thread_time``: a busy machine
inflates it far less than the wall time) and the ratio flightctl / JSBSim. Issue 9's target:
a ratio of at most 0.25. Prints figures, never asserts.

    python bench/bench_jsbsim.py [--rounds 30]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time

T_END_S = 20.0
TARGET_RATIO = 0.25


@contextlib.contextmanager
def _quiet_stdout():
    """JSBSim prints a banner from C++ when an FDM is created: silence file descriptor 1."""
    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        try:
            yield
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)


def jsbsim_run():
    """A callable that flies JSBSim's F-16 for 20 s from a fresh trim (the FDM is built and
    trimmed outside the timed part) and returns (wall s, cpu s, final state)."""
    import jsbsim

    def fly():
        with _quiet_stdout():
            fdm = jsbsim.FGFDMExec(jsbsim.get_default_root_dir())
            fdm.set_debug_level(0)
            fdm.load_model("f16")
        fdm["ic/h-sl-ft"] = 10000.0
        fdm["ic/vt-fps"] = 500.0
        fdm["ic/psi-true-deg"] = 0.0
        fdm.run_ic()
        fdm["propulsion/set-running"] = -1
        fdm["fcs/throttle-cmd-norm"] = 0.6
        with _quiet_stdout():
            fdm["simulation/do_simple_trim"] = 1  # JSBSim's own longitudinal trim
        steps = round(T_END_S / fdm.get_delta_t())
        run = fdm.run
        t0, c0 = time.perf_counter(), time.thread_time()
        for _ in range(steps):
            run()
        wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
        state = {
            "sim_time_s": fdm.get_sim_time(),
            "steps": steps,
            "vt_fps": fdm["velocities/vt-fps"],
            "alt_ft": fdm["position/h-sl-ft"],
            "alpha_deg": fdm["aero/alpha-deg"],
        }
        return wall, cpu, state

    return fly


def flightctl_run():
    """A callable that flies the adaptive paper run once (compiled, cached) and returns
    (wall s, cpu s, steps)."""
    from flightctl.sim.closed_loop import ClosedLoopConfig
    from flightctl.sim.scenario import paper_scenario
    from flightctl.sim.simulate import execute, run_function, setup_run
    from flightctl.uncertainty.modeling_error import paper

    cfg = ClosedLoopConfig(controller="adaptive", control_mode="sampled")
    setup = setup_run(cfg, paper_scenario(), paper())
    run_function(cfg, setup.steps)  # build or load the compiled run (not timed)

    def fly():
        # The whole library call (buffers, the compiled run, the divergence check), as a user
        # pays it; the compiled call alone is execute's own wall time (its third result).
        t0, c0 = time.perf_counter(), time.thread_time()
        execute(cfg, setup)
        return time.perf_counter() - t0, time.thread_time() - c0, setup.steps

    return fly


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=30, help="timed runs of each (best is kept)")
    args = ap.parse_args(argv)
    try:
        import jsbsim
    except ImportError:
        print("jsbsim is not installed: pip install 'flightctl[bench]' (or jsbsim==1.3.3)")
        return 1

    fly_jsb, fly_ours = jsbsim_run(), flightctl_run()
    _, _, state = fly_jsb()  # warm-up of both
    _, _, steps = fly_ours()
    best = {"jsbsim": [float("inf")] * 2, "flightctl": [float("inf")] * 2}
    for _ in range(args.rounds):
        for name, fly in (("jsbsim", fly_jsb), ("flightctl", fly_ours)):
            wall, cpu = fly()[:2]
            best[name] = [min(best[name][0], wall), min(best[name][1], cpu)]

    load = os.getloadavg()
    print(
        f"20 s of flight, best of {args.rounds} alternating runs; JSBSim {jsbsim.__version__}, "
        f"{os.cpu_count()} CPUs, load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f}"
    )
    print(
        f"  JSBSim f16 + FCS: {state['steps']} x fdm.run() (dt {T_END_S / state['steps'] * 1e3:.2f}"
        f" ms), end: {state['vt_fps']:.1f} ft/s, {state['alt_ft']:.0f} ft, alpha "
        f"{state['alpha_deg']:.2f} deg"
    )
    print(f"  flightctl adaptive, sampled, Table 1 error: {steps} RK4 steps of 5 ms")
    print(f"{'':<28}{'wall':>10}{'cpu':>10}{'cpu per step':>15}")
    for name, n in (("jsbsim", state["steps"]), ("flightctl", steps)):
        wall, cpu = best[name]
        print(f"  {name:<26}{wall * 1e3:>8.2f}ms{cpu * 1e3:>8.2f}ms{cpu / n * 1e6:>12.2f}us")
    ratio_wall = best["flightctl"][0] / best["jsbsim"][0]
    ratio_cpu = best["flightctl"][1] / best["jsbsim"][1]
    # Met only if both are: on a busy machine the wall time penalises JSBSim's longer loop
    # (2,400 calls, preempted more often) and flatters the ratio.
    verdict = "met" if max(ratio_wall, ratio_cpu) <= TARGET_RATIO else "NOT met"
    print(
        f"  ratio flightctl / JSBSim: wall {ratio_wall:.3f}, cpu {ratio_cpu:.3f} "
        f"(target <= {TARGET_RATIO}: {verdict})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
