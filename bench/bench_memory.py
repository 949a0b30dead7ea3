"""Memory estimates against measured peaks (the calibration of ``flightctl.memory``); never asserts.

    PYTHONPATH=src python bench/bench_memory.py [--quick]

Each case runs in a fresh process, after a first process has compiled what it needs (the
estimate's compile part is left out of the comparison: a warm cache compiles nothing). The peak
is Linux's VmHWM after resetting it (/proc/self/clear_refs), glibc told to return freed memory at
once (MALLOC_MMAP_THRESHOLD_, MALLOC_TRIM_THRESHOLD_) so that the peak is the work's own.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[1] / "src")

PROBE = textwrap.dedent(
    """
    import json, sys, tempfile

    def rss():
        out = {}
        for line in open("/proc/self/status"):
            if line.startswith(("VmRSS:", "VmHWM:")):
                key, value = line.split(":")
                out[key] = int(value.split()[0]) * 1024
        return out

    kind, text, workers = sys.argv[1], sys.argv[2], int(sys.argv[3])
    import pandas, pyarrow  # imports are not the work
    if kind == "campaign":
        from flightctl.campaigns.plan import prepare
        from flightctl.campaigns.runner import campaign_memory as memory, run_campaign as run
        from flightctl.campaigns.spec import from_text
        spec = from_text(text, "c.toml")
        est = memory(prepare(spec))
        kwargs = {"figures": None}
    else:
        from flightctl.league.plan import prepare
        from flightctl.campaigns.runner import grid_memory
        from flightctl.league.runner import LEAGUE, run_league as run
        from flightctl.league.spec import from_text
        spec = from_text(text, "l.toml")
        est = grid_memory(prepare(spec), LEAGUE, workers)
        kwargs = {"figures": False}
    open("/proc/self/clear_refs", "w").write("5")
    before = rss()["VmRSS"]
    run(spec, tempfile.mkdtemp() + "/out", workers=workers, **kwargs)
    peak = rss()["VmHWM"] - before
    work = sum(b for label, b in est.parts if not label.startswith("compiling"))
    print(json.dumps({"peak": peak, "estimate": work}))
    """
)

CAMPAIGN = """
[campaign]
name = "m"
runs = {n}
seed = 1
controllers = [{controllers}]
chunk_runs = {n}
[scenario]
source = "paper"
duration_s = {duration}
[plant]
actuators = true
[uncertainty.moment_factors]
distribution = "table1"
scale = 0.5
"""

LEAGUE = """
[league]
name = "m"
samples = {n}
seed = 1
chunk_runs = {n}
controllers = [{controllers}]
scenarios = ["paper"]
duration_s = {duration}
[conditions]
speed_fps = [500.0, 600.0]
altitude_ft = [10000.0]
[uncertainty.moment_factors]
distribution = "table1"
scale = 0.5
"""


def probe(kind: str, text: str, workers: int) -> dict:
    env = dict(
        os.environ,
        PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""),
        MALLOC_MMAP_THRESHOLD_="65536",
        MALLOC_TRIM_THRESHOLD_="0",
    )
    args = [sys.executable, "-c", PROBE, kind, text, str(workers)]
    proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=1800)
    if proc.returncode:
        raise SystemExit(proc.stderr[-2000:])
    return json.loads(proc.stdout.splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="two small cases only")
    args = ap.parse_args()
    cases = [
        ("campaign", 40, 20.0, 1, ["backstepping"]),
        ("campaign", 40, 20.0, 1, ["backstepping", "adaptive"]),
        ("campaign", 100, 20.0, 1, ["backstepping"]),
        ("campaign", 5, 100.0, 1, ["backstepping"]),
        ("league", 40, 20.0, 1, ["backstepping", "indi"]),
        ("league", 40, 20.0, 2, ["backstepping", "indi"]),
    ]
    if args.quick:
        cases = cases[:1] + cases[4:5]
    print(f"load average: {open('/proc/loadavg').read().split()[:3]}")
    print(f"{'case':52s} {'measured MB':>12s} {'estimate MB':>12s} {'ratio':>6s}")
    for kind, n, duration, workers, controllers in cases:
        text = (CAMPAIGN if kind == "campaign" else LEAGUE).format(
            n=n, duration=duration, controllers=", ".join(f'"{c}"' for c in controllers)
        )
        probe(kind, text, workers)  # compiles what the case needs, if the cache lacks it
        got = probe(kind, text, workers)
        label = f"{kind} {n} x {duration:g} s, {'+'.join(controllers)}, workers {workers}"
        print(
            f"{label:52s} {got['peak'] / 1e6:12.1f} {got['estimate'] / 1e6:12.1f} "
            f"{got['estimate'] / got['peak']:6.2f}"
        )


if __name__ == "__main__":
    main()
