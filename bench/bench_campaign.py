"""Campaign throughput: runs per second for paper runs (20 s each), never asserts.

    PYTHONPATH=src python bench/bench_campaign.py [--runs 1000] [--quick]

For backstepping and adaptive, on 1 and 2 CasADi worker threads, each campaign is run in a
fresh process (so imports, trim, building and loading the run function count):
  * compile included: an empty compile cache (FLIGHTCTL_CACHE_DIR in a temporary folder), so
    the C code is generated and compiled with gcc before the first run;
  * compile excluded: the warm on-disk cache; also shown is the pure compute phase.
Then the scaling with the number of runs (adaptive, 2 workers, warm cache). Figures are not
drawn (no ``figures`` hook); summary.json/summary.md are written. Random Table-1-sized errors.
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

SPEC = """\
[campaign]
name = "bench"
runs = {runs}
seed = 1
controllers = ["{controller}"]
chunk_runs = 50

[uncertainty.moment_factors]
distribution = "table1"
signs = "random"
magnitude = "uniform"
"""

CHILD = """
import json, sys, time
t0 = time.perf_counter()
from flightctl.campaigns.runner import run_campaign
from flightctl.campaigns.spec import from_text
spec = from_text(sys.argv[1])
res = run_campaign(spec, sys.argv[2], workers=int(sys.argv[3]))
print(json.dumps({"total_s": time.perf_counter() - t0, "timings": res.timings_s}))
"""


def one(controller: str, runs: int, workers: int, cold: bool) -> dict:
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parents[1] / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    with tempfile.TemporaryDirectory(prefix="flightctl-bench-") as tmp:
        if cold:
            env["FLIGHTCTL_CACHE_DIR"] = str(Path(tmp) / "cache")
        spec = SPEC.format(runs=runs, controller=controller)
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-c", CHILD, spec, str(Path(tmp) / "out"), str(workers)],
            env=env,
            capture_output=True,
            text=True,
        )
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            raise SystemExit(f"benchmark child failed:\n{proc.stderr}")
        info = json.loads(proc.stdout.strip().splitlines()[-1])
    info["process_s"] = wall
    return info


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--quick", action="store_true", help="200 runs, no cold-cache rows")
    args = ap.parse_args(argv)
    runs = 200 if args.quick else args.runs
    print(f"flightctl campaign throughput, {runs} paper runs of 20 s ({os.cpu_count()} CPUs)")
    print(
        f"{'controller':14s} {'workers':>7s} {'cache':>6s} {'process s':>10s} "
        f"{'runs/s':>8s} {'build s':>8s} {'compute s':>10s} {'compute runs/s':>15s}"
    )
    for controller in ("backstepping", "adaptive"):
        for workers in (1, 2):
            for cold in (False,) if args.quick else (True, False):
                r = one(controller, runs, workers, cold)
                t = r["timings"]
                print(
                    f"{controller:14s} {workers:7d} {'cold' if cold else 'warm':>6s} "
                    f"{r['process_s']:10.2f} {runs / r['process_s']:8.1f} "
                    f"{t.get('build_s', 0):8.2f} {t['compute_s']:10.2f} "
                    f"{runs / t['compute_s']:15.1f}",
                    flush=True,
                )
    print("\nscaling with the number of runs (adaptive, 2 workers, warm cache)")
    print(f"{'runs':>6s} {'process s':>10s} {'runs/s':>8s} {'compute runs/s':>15s}")
    for n in (50, 100, 200) if args.quick else (100, 300, 1000, 3000):
        r = one("adaptive", n, 2, False)
        print(
            f"{n:6d} {r['process_s']:10.2f} {n / r['process_s']:8.1f} "
            f"{n / r['timings']['compute_s']:15.1f}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
