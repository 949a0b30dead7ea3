"""Closed-loop benchmark: a 20 s paper run (backstepping, adaptive), compiled.

Prints, per controller and control mode: cold build (fresh cache folder: codegen + gcc), cached
start (a new process loading the library from the disk cache), wall time of a run (best of 20),
cost per RK4 step and the real-time factor. Never asserts on time.

    python bench/bench_closed_loop.py
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import paper_scenario
from flightctl.sim.simulate import execute, run_function, setup_run
from flightctl.uncertainty.modeling_error import paper
ctrl, mode = sys.argv[1], sys.argv[2]
cfg = ClosedLoopConfig(controller=ctrl, control_mode=mode)
t1 = time.perf_counter()
setup = setup_run(cfg, paper_scenario(), paper())
fun, info = run_function(cfg, setup.steps)
t2 = time.perf_counter()
walls = [execute(cfg, setup)[2] for _ in range(20)]
print(json.dumps({"import_s": t1 - t0, "build_s": t2 - t1, "cached": info.cached,
                  "backend": info.backend, "steps": setup.steps, "best_run_s": min(walls),
                  "median_run_s": sorted(walls)[10]}))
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


def main() -> None:
    print("20 s paper run (Table 1 error), dt 5 ms = 4000 RK4 steps, one core")
    print(
        f"{'controller':<14}{'mode':<12}{'cold build':>11}{'cached':>9}{'run':>9}"
        f"{'per step':>10}{'x real time':>12}"
    )
    from flightctl.control.registry import names

    for ctrl in names():
        for mode in ("sampled", "continuous"):
            with tempfile.TemporaryDirectory() as cache:
                cold = child(ctrl, mode, cache)
                warm = child(ctrl, mode, cache)
            run = warm["best_run_s"]
            print(
                f"{ctrl:<14}{mode:<12}{cold['build_s']:>10.2f}s{warm['build_s']:>8.3f}s"
                f"{run * 1e3:>7.1f}ms{run / warm['steps'] * 1e6:>8.2f}us"
                f"{20.0 / run:>12.0f}"
            )
    print(
        "cold build = trim + SX graph + C codegen + gcc -O3; cached = trim + graph + hash + "
        "load of the cached library in a new process (import time excluded)"
    )
    _ = time


if __name__ == "__main__":
    main()
