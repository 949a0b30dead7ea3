"""The default fair league: wall time, runs per second, cells decided and tied; never asserts.

    PYTHONPATH=src python bench/bench_league.py [--samples 40] [--workers 2] [--no-cold]
                                                [--no-warm] [--quick] [--table] [--keep DIR]

The default league (``flightctl league example``: 6 controllers x 5 scenarios x 4 flight
conditions x 5 points of every controller's bandwidth family x 40 samples = 24,000 runs of
20 s at 5 ms, actuators and sensors on, Table-1 model errors, actuator lag, effectiveness and
mass dispersions, tracking bounds) is flown in a fresh process, with its verdicts (fronts,
paired bootstrap intervals, Holm's correction), league.md, league.json, the heat map and one
front figure per cell:
  * compile included: an empty compile cache (FLIGHTCTL_CACHE_DIR in a temporary folder), so
    every controller's run function and the load-factor function are generated and compiled
    with gcc before the first run;
  * then the same league again on the warm cache (``--no-warm`` skips it).
Each row gives the phases (prepare: trims and plans; build: compile or load and map the run
functions; compute: the chunks, flights and per-run metrics; results: assemble, the verdicts
and the figures), runs per second, and the share of the flown cells decided (a winner at equal
effort), partly decided and tied. The machine's load average is printed before and after: the
cores may be shared. ``--table`` prints league.md of the last run; ``--keep DIR`` copies its
folder (league.md, league.json, metrics.parquet, figures/) to DIR.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CHILD = """
import json, sys, time
t0 = time.perf_counter()
from flightctl.league.runner import run_league
from flightctl.league.spec import from_text
spec = from_text(sys.argv[1], "bench.toml")
res = run_league(spec, sys.argv[2], workers=int(sys.argv[3]))
import pathlib
md = (pathlib.Path(sys.argv[2]) / "league.md").read_text()
print(json.dumps({"total_s": time.perf_counter() - t0, "timings": res.timings_s,
                  "runs": res.runs_computed, "cells": res.cells, "flown": res.cells_flown,
                  "summary": res.results["cells_summary"],
                  "correction": res.results["report"]["correction"], "league_md": md}))
"""


def spec_text(samples: int) -> str:
    src = str(Path(__file__).resolve().parents[1] / "src")
    sys.path.insert(0, src)
    from flightctl.league.spec import example_spec

    return example_spec().replace("samples = 40 ", f"samples = {samples} ")


def one(
    text: str, workers: int, cold: bool, cache: str | None = None, keep: str | None = None
) -> dict:
    env = dict(os.environ)
    src = str(Path(__file__).resolve().parents[1] / "src")
    env["PYTHONPATH"] = src + os.pathsep + env.get("PYTHONPATH", "")
    with tempfile.TemporaryDirectory(prefix="flightctl-bench-league-") as tmp:
        if cold:
            env["FLIGHTCTL_CACHE_DIR"] = str(Path(tmp) / "cache")
        elif cache:
            env["FLIGHTCTL_CACHE_DIR"] = cache
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-c", CHILD, text, str(Path(tmp) / "out"), str(workers)],
            env=env,
            capture_output=True,
            text=True,
        )
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            raise SystemExit(f"benchmark child failed:\n{proc.stderr[-3000:]}")
        info = json.loads(proc.stdout.strip().splitlines()[-1])
        if keep:
            shutil.copytree(
                Path(tmp) / "out", keep, dirs_exist_ok=True, ignore=shutil.ignore_patterns("chunks")
            )
    info["process_s"] = wall
    return info


def row(label: str, info: dict) -> str:
    t = info["timings"]
    runs = info["runs"]
    s = info["summary"]
    flown = max(s["flown"], 1)
    return (
        f"| {label} | {runs} | {info['process_s']:.1f} | {runs / info['process_s']:.0f} | "
        f"{t.get('prepare_s', 0):.1f} | {t.get('build_s', 0):.1f} | {t.get('compute_s', 0):.1f} "
        f"| {t.get('assemble_s', 0) + t.get('results_and_figures_s', 0):.1f} | "
        f"{s['decided']} ({100 * s['decided'] / flown:.0f} %) | "
        f"{s['partly_decided']} ({100 * s['partly_decided'] / flown:.0f} %) | "
        f"{s['tied']} ({100 * s['tied'] / flown:.0f} %) | {s['flown']} / {s['cells']} |"
    )


def _load() -> str:
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return f"{load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=40)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--table", action="store_true", help="print the last run's league.md")
    ap.add_argument("--quick", action="store_true", help="4 samples, warm cache only")
    ap.add_argument("--no-cold", action="store_true", help="skip the compile-included row")
    ap.add_argument("--no-warm", action="store_true", help="skip the warm-cache row")
    ap.add_argument("--keep", metavar="DIR", help="copy the last run's folder to DIR")
    args = ap.parse_args(argv)
    if args.no_cold and args.no_warm:
        ap.error("--no-cold and --no-warm: nothing left to run")
    samples = 4 if args.quick else args.samples
    print(
        f"flightctl default fair league ({os.cpu_count()} CPUs, load average {_load()} before "
        f"the start; {args.workers} workers)"
    )
    print(
        "\n| run | runs | wall s (fresh process) | runs/s | prepare s | build s | compute s | "
        "results s | decided | partly | tied | flown |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|"
    )
    text = spec_text(samples)
    with tempfile.TemporaryDirectory(prefix="flightctl-bench-cache-") as cache:
        warm = args.quick or not args.no_warm
        if not (args.quick or args.no_cold):
            info = one(text, args.workers, cold=True, keep=None if warm else args.keep)
            print(row(f"{samples} samples, compile included", info), flush=True)
            print(f"load average: {_load()}", flush=True)
        if warm:
            one(spec_text(1), args.workers, cold=False, cache=cache)  # fills this run's cache
            info = one(text, args.workers, cold=False, cache=cache, keep=args.keep)
            print(row(f"{samples} samples, warm cache", info), flush=True)
    print(f"\n{info['correction']}")
    print(f"load average at the end: {_load()}")
    if args.table:
        print(f"\n--- league.md of the {samples}-sample run ---\n\n{info['league_md']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
