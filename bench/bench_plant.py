"""Benchmark of the F-16 plant: derivative evaluations and a compiled 20 s open-loop RK4 run.

Prints figures, never asserts. Run from the checkout:

    PYTHONPATH=src python bench/bench_plant.py [--aero morelli|tables] [--repeats N]

Figures: derivative evaluations per second for one state (NumPy path of ``state_derivative``,
the CasADi SX virtual machine, the compiled C function), and for the 20 s open-loop RK4 run at
dt 0.01 s and 0.001 s from the paper's trim (``flightctl.sim.open_loop``): build + compile time
cold (empty temporary cache) and cached (a fresh process loading the library), and wall time per
run and per RK4 step, with the size of one RK4 step (``Function.n_instructions()``). Issue 2
targets: RK4 step < 2 us, 20 s at 100 Hz < 4 ms, cached start < 0.5 s; issue 9: the same
RK4 step < 2 us with ``--aero tables`` (3.2 us before).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

T_END_S = 20.0
DTS = (0.01, 0.001)
TARGET_STEP_US = 2.0
TARGET_RUN_100HZ_MS = 4.0
TARGET_CACHED_START_S = 0.5


def _plant(aero: str):
    from flightctl.model.aero import aero_model
    from flightctl.model.dynamics import F16

    return F16(aero=aero_model(aero))


def _paper_trim(plant):
    from flightctl.analysis.trim import TrimCondition, trim

    res = trim(plant, TrimCondition(speed_fps=500.0, altitude_ft=10000.0))
    if not res.converged:
        raise SystemExit(f"paper trim failed: {res.message}")
    return res.state, res.input


def _rate(fn, min_time_s: float = 0.5) -> float:
    """calls per second of ``fn()`` (best of 3 batches lasting at least ``min_time_s``)."""
    n, best = 1, float("inf")
    while True:
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        el = time.perf_counter() - t0
        if el >= min_time_s / 3:
            break
        n *= 4
    for _ in range(3):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return 1.0 / best


def _buffered(fun, x0, u0):
    """``fun`` evaluated through ``Function.buffer()`` (no DM conversion of arguments)."""
    import numpy as np

    x, u, out = np.ascontiguousarray(x0, float), np.ascontiguousarray(u0, float), np.empty(13)
    buf, evaluate = fun.buffer()
    buf.set_arg(0, memoryview(x))
    buf.set_arg(1, memoryview(u))
    buf.set_res(0, memoryview(out))
    evaluate.keep = (buf, x, u, out)  # keep the buffers alive with the callable
    return evaluate


def _time_run(run, x0, u, repeats: int) -> float:
    run(x0, u)  # warm
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        run(x0, u)
        best = min(best, time.perf_counter() - t0)
    return best


def _child(aero: str, dt: float, steps: int) -> None:
    """Fresh process: build the run (loading the cached library) and report the start time."""
    t0 = time.perf_counter()
    import numpy as np

    from flightctl.sim.open_loop import open_loop_run

    t_import = time.perf_counter() - t0
    plant = _plant(aero)
    t1 = time.perf_counter()
    run = open_loop_run(plant, dt, steps)
    t_build = time.perf_counter() - t1
    x0 = np.zeros(13)
    x0[[0, 1, 4, 11, 12]] = (500.0, 0.0464, 0.0464, 10000.0, 8.7)
    t2 = time.perf_counter()
    run(x0, np.array([0.134, -0.0299, 0.0, 0.0]))
    t_first = time.perf_counter() - t2
    print(
        json.dumps(
            {
                "import_s": t_import,
                "build_load_s": t_build,
                "first_run_s": t_first,
                "total_s": time.perf_counter() - t0,
                "cached": run.info.cached,
                "backend": run.info.backend,
            }
        )
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--aero", choices=("morelli", "tables"), default="morelli")
    ap.add_argument("--repeats", type=int, default=20, help="timed repetitions per run")
    ap.add_argument("--_child", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args._child:
        _child(args.aero, float(args._child[0]), int(args._child[1]))
        return 0

    cache = tempfile.mkdtemp(prefix="flightctl-bench-cache-")
    os.environ["FLIGHTCTL_CACHE_DIR"] = cache  # cold: nothing compiled yet

    import casadi as ca

    from flightctl.model.dynamics import state_derivative
    from flightctl.sim.compile import c_compiler, compile_function
    from flightctl.sim.open_loop import open_loop_run, rk4_step

    plant = _plant(args.aero)
    x0, u0 = _paper_trim(plant)
    print(
        f"flightctl plant benchmark: aero {args.aero}, US-1976, paper trim 500 ft/s, "
        f"10,000 ft; casadi {ca.__version__}, C compiler {c_compiler()}, "
        f"{os.cpu_count()} CPUs"
    )

    print("\nderivative, one state (Python call per evaluation):")
    f_vm = plant.derivative_function
    f_c, info = compile_function(f_vm)
    rows = [
        ("NumPy path (state_derivative)", lambda: state_derivative(x0, u0, plant)),
        ("CasADi SX virtual machine", lambda: f_vm(x0, u0)),
        (f"compiled C ({info.backend})", lambda: f_c(x0, u0)),
        ("compiled C, zero-copy buffer", _buffered(f_c, x0, u0)),
    ]
    for name, fn in rows:
        r = _rate(fn)
        print(f"  {name:<32s}{r:12,.0f} evals/s  ({1e6 / r:9.1f} us/eval)")

    print(
        f"\nopen-loop RK4, {T_END_S:g} s from the trim (one mapaccum call; one step = "
        f"{rk4_step(plant, DTS[0]).n_instructions():,} SX instructions):"
    )
    x_run = x0.copy()
    x_run[1] += 0.01  # a small alpha disturbance so the run is not a constant
    for dt in DTS:
        steps = round(T_END_S / dt)
        t0 = time.perf_counter()
        run = open_loop_run(plant, dt, steps)
        cold = time.perf_counter() - t0
        wall = _time_run(run, x_run, u0, args.repeats)
        vm = open_loop_run(plant, dt, steps, compiled=False)
        wall_vm = _time_run(vm, x_run, u0, max(1, args.repeats // 10))
        child = subprocess.run(
            [
                sys.executable,
                str(Path(__file__).resolve()),
                "--aero",
                args.aero,
                "--_child",
                str(dt),
                str(steps),
            ],
            capture_output=True,
            text=True,
            env=dict(os.environ),
            check=True,
        )
        warm = json.loads(child.stdout.strip().splitlines()[-1])
        print(f"  dt {dt:g} s ({steps} steps, backend {run.info.backend}):")
        print(f"    build + compile, cold cache    {cold:8.2f} s")
        print(
            f"    fresh process, cached library  {warm['total_s']:8.2f} s total "
            f"(import {warm['import_s']:.2f} s, build + load {warm['build_load_s']:.2f} s, "
            f"first run {warm['first_run_s'] * 1e3:.1f} ms; cached={warm['cached']})"
        )
        print(
            f"    wall time per run, compiled    {wall * 1e3:8.2f} ms  "
            f"({wall / steps * 1e6:.2f} us per RK4 step)"
        )
        print(
            f"    wall time per run, VM          {wall_vm * 1e3:8.2f} ms  "
            f"({wall_vm / steps * 1e6:.2f} us per RK4 step)"
        )
        if dt == 0.01:
            step_us, run_ms, start_s = wall / steps * 1e6, wall * 1e3, warm["build_load_s"]
    print("\ntargets (issue 2):")
    print(
        f"  RK4 step < {TARGET_STEP_US:g} us: {step_us:.2f} us "
        f"({'met' if step_us < TARGET_STEP_US else 'NOT met'})"
    )
    print(
        f"  20 s at 100 Hz < {TARGET_RUN_100HZ_MS:g} ms: {run_ms:.2f} ms "
        f"({'met' if run_ms < TARGET_RUN_100HZ_MS else 'NOT met'})"
    )
    print(
        f"  cached start < {TARGET_CACHED_START_S:g} s (build + load of the cached run, "
        f"after imports): {start_s:.2f} s "
        f"({'met' if start_s < TARGET_CACHED_START_S else 'NOT met'})"
    )
    print(f"\n(cache used: {cache})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
