"""Start-up time of the ``flightctl`` command line, end to end; prints figures, never asserts.

    python bench/bench_startup.py [--repeat 7] [--src src]

Each command runs in a fresh process (``python -m flightctl.cli`` from ``--src``, or the
installed package without it), ``--repeat`` times after one warm-up run (which fills the
compile cache of ``flightctl simulate``); the table gives the median and the minimum wall time
[s], and the median CPU time (user + system) of the process, which a busy machine inflates
less than the wall time. The compile cache is FLIGHTCTL_CACHE_DIR if set, else a temporary
folder. Targets of issue 9: ``flightctl --help`` under 0.25 s and a cached ``flightctl
simulate`` under 0.6 s.

``--imports`` also prints the modules each command imports that take longest
(``python -X importtime``), to see where the time goes.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

COMMANDS = {
    "--help": ["--help"],
    "--version": ["--version"],
    "simulate --help": ["simulate", "--help"],
    "campaign --help": ["campaign", "--help"],
    "bad flag (exit 2)": ["simulate", "--dt-s", "-1"],
    "trim (text)": ["trim", "--speed-fps", "500", "--altitude-ft", "10000"],
    "simulate (cached)": ["simulate"],
    "simulate --json (cached)": ["simulate", "--json"],
}


def _env(src: str | None) -> dict:
    env = dict(os.environ)
    if src:
        env["PYTHONPATH"] = os.path.abspath(src) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _time(args: list[str], env: dict, repeat: int) -> tuple[list[float], list[float]]:
    """(wall times, CPU times) [s] of ``repeat`` fresh runs of ``flightctl ARGS``."""
    cmd = [sys.executable, "-m", "flightctl.cli", *args]
    subprocess.run(cmd, env=env, capture_output=True)  # warm-up (compile cache, page cache)
    wall, cpu = [], []
    for _ in range(repeat):
        c0, t0 = _cpu(), time.perf_counter()
        subprocess.run(cmd, env=env, capture_output=True)
        wall.append(time.perf_counter() - t0)
        cpu.append(_cpu() - c0)
    return wall, cpu


def _imports(args: list[str], env: dict, top: int = 8) -> list[tuple[float, str]]:
    cmd = [sys.executable, "-X", "importtime", "-m", "flightctl.cli", *args]
    err = subprocess.run(cmd, env=env, capture_output=True, text=True).stderr
    rows = []
    for line in err.splitlines():
        if not line.startswith("import time:") or "|" not in line:
            continue
        _, cum, name = line.split("|")
        try:
            rows.append((int(cum) / 1e6, name.rstrip()))
        except ValueError:
            continue
    # top-level imports only (no leading spaces beyond the first)
    first = [(t, n.strip()) for t, n in rows if not n.startswith("  ")]
    return sorted(first, reverse=True)[:top]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--src", default=None, help="source folder to run (default: installed)")
    ap.add_argument("--imports", action="store_true", help="show the slowest imports")
    args = ap.parse_args()
    env = _env(args.src)
    with tempfile.TemporaryDirectory() as tmp:
        env.setdefault("FLIGHTCTL_CACHE_DIR", tmp)
        print(f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs, load {os.getloadavg()}")
        print(f"{'command':<28} {'median [s]':>10} {'min [s]':>9} {'CPU [s]':>9}")
        for label, cmd in COMMANDS.items():
            t, c = _time(cmd, env, args.repeat)
            print(
                f"{label:<28} {statistics.median(t):10.3f} {min(t):9.3f} "
                f"{statistics.median(c):9.3f}",
                flush=True,
            )
            if args.imports:
                for cum, name in _imports(cmd, env):
                    print(f"    {cum:7.3f} s  {name}")


if __name__ == "__main__":
    main()
