"""Simulations to the first violation, per falsification method, on the ARCH-COMP F16 box at
an unsafe starting altitude. Prints figures, never asserts.

    python bench/bench_falsify.py [--altitude-ft 2300] [--seeds 20] [--budget 2000]
        [--starts 4] [--horizon-s 15]

The example spec (``flightctl falsify example``) at ``--altitude-ft``; every method runs with
``--seeds`` seeds (0, 1, ...), stops at its first violation, and the table gives the number of
simulations it needed (median, mean, range over the seeds; a gradient evaluation, the run and
its adjoint, counts as one), the share of seeds that found one within the budget, and the
median seconds. For the uniform method the expectation is 1 / (the violating share of the box).
The compiled functions are built before timing.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from dataclasses import replace


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--altitude-ft", type=float, default=2300.0)
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--budget", type=int, default=2000)
    ap.add_argument("--starts", type=int, default=4)
    ap.add_argument("--horizon-s", type=float, default=15.0)
    args = ap.parse_args(argv)

    from flightctl.falsify.methods import run_method
    from flightctl.falsify.problem import Problem
    from flightctl.falsify.spec import METHODS, example_spec, from_text

    text = example_spec().replace("alt_ft = 4040.0", f"alt_ft = {args.altitude_ft}")
    spec = from_text(text, "example.toml")
    spec = replace(
        spec,
        duration_s=args.horizon_s,
        budget=args.budget,
        stop_at_violation=True,
        starts=args.starts,
    )
    print(f"load: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    t0 = time.perf_counter()
    problem = Problem(spec)
    build = problem.warm_up()
    print(f"built in {time.perf_counter() - t0:.1f} s (compiled functions {build:.1f} s)")
    print(f"box at {args.altitude_ft:g} ft, {args.horizon_s:g} s, budget {args.budget}, "
          f"{args.seeds} seeds")  # fmt: skip
    print(f"  {'method':<24}{'found':>7}{'median':>8}{'mean':>8}{'min':>6}{'max':>7}"
          f"{'with grad':>11}{'median s':>10}")  # fmt: skip
    for name in METHODS:
        sims, grads, secs, found = [], [], [], 0
        for seed in range(args.seeds):
            res = run_method(name, problem, replace(spec, seed=seed))
            c = res.counter
            if c.first_violation is not None:
                found += 1
                sims.append(c.first_violation)
                grads.append(c.gradients)
                secs.append(c.seconds)
        if sims:
            print(
                f"  {name:<24}{found:>4}/{args.seeds:<3}{statistics.median(sims):8.1f}"
                f"{statistics.mean(sims):8.1f}{min(sims):6d}{max(sims):7d}"
                f"{statistics.median(grads):11.1f}{statistics.median(secs):10.3f}"
            )
        else:
            print(f"  {name:<24}{found:>4}/{args.seeds:<3} none within the budget")
    print(f"load: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
