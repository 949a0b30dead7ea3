"""Benchmark of NASA's check cases and the round-Earth plants. Prints figures, never asserts.

    PYTHONPATH=src python bench/bench_checkcase.py [--cold] [--repeats N]

Figures (the machine's load average printed beside them):

1. cases 11 (180 s) and 13.1 (20 s) as ``flightctl checkcase`` flies them (trim, compiled run
   at 10 ms RK4 steps with the DAVE-ML control law in every stage, NASA's output columns):
   total wall time with the compiled library cached, and the run alone; ``--cold`` also times
   the first flight with an empty compile cache (build + gcc);
2. steps per second of the closed loop (backstepping, the paper's 20 s at 5 ms) on the
   flat-Earth plant, on the same F-16 over the round Earth, and on the nesc plant (the DAVE-ML
   F-16 over the round Earth), with the instructions of one RK4 step;
3. the DAVE-ML F-16's aerodynamics against the built-in table model on the flat Earth: the
   same closed loop with plant_aero "daveml" and "tables" (per-step time, instructions).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time


def _load() -> str:
    try:
        return " ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:
        return "n/a"


def _cases(repeats: int, cold: bool) -> None:
    from flightctl.sim.checkcase import fly, load_case

    print(f"1. check cases (load {_load()})")
    for cid in ("11", "13p1"):
        case = load_case(cid)
        if cold:
            with tempfile.TemporaryDirectory() as d:
                os.environ["FLIGHTCTL_CACHE_DIR"] = d
                t0 = time.perf_counter()
                fly(case)
                print(f"   case {cid}: first flight, empty cache {time.perf_counter() - t0:7.1f} s")
                del os.environ["FLIGHTCTL_CACHE_DIR"]
        fly(case)  # compile (or load) once
        best_total = best_run = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            run = fly(case)
            best_total = min(best_total, time.perf_counter() - t0)
            best_run = min(best_run, run.trajectory.wall_time_s)
        steps = round(case.duration_s / case.dt_s)
        print(
            f"   case {cid} ({case.duration_s:g} s, {steps} steps): total {best_total:6.2f} s, "
            f"run {best_run * 1e3:7.1f} ms ({best_run / steps * 1e6:5.2f} us/step), "
            f"load {_load()}"
        )


def _loop(cfg, repeats: int):
    from flightctl.sim.closed_loop import build_step
    from flightctl.sim.scenario import paper_scenario
    from flightctl.sim.simulate import execute, setup_run

    setup = setup_run(cfg, paper_scenario())
    execute(cfg, setup)  # compile or load
    best = min(execute(cfg, setup)[2] for _ in range(repeats))
    return setup.steps / best, build_step(cfg).n_instructions()


def _plants(repeats: int) -> None:
    from flightctl.sim.closed_loop import ClosedLoopConfig

    print(f"2. closed loop (backstepping, the paper's 20 s at 5 ms), load {_load()}")
    base = None
    for plant in ("flat", "round-earth", "nesc"):
        rate, n = _loop(ClosedLoopConfig(plant=plant), repeats)
        base = base or rate
        print(
            f"   {plant:12s} {rate / 1e3:8.1f} k steps/s ({1e6 / rate:5.2f} us/step, "
            f"{base / rate:4.2f} x flat) {n:6d} instructions/step"
        )


def _aero(repeats: int) -> None:
    from flightctl.model.aero import aero_model
    from flightctl.sim.closed_loop import ClosedLoopConfig

    print(f"3. flat-Earth closed loop, truth aero DAVE-ML vs tables, load {_load()}")
    for name in ("tables", "daveml"):
        rate, n = _loop(ClosedLoopConfig(plant_aero=aero_model(name)), repeats)
        print(f"   {name:8s} {1e6 / rate:6.2f} us/step {n:6d} instructions/step")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cold", action="store_true", help="also time first flights, empty cache")
    ap.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    args = ap.parse_args()
    _cases(args.repeats, args.cold)
    _plants(args.repeats)
    _aero(args.repeats)


if __name__ == "__main__":
    main()
