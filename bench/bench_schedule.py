"""Gain schedules (issue 18 item 3): is "backstepping fails at 800 ft/s" the law or its gains?
Prints figures; never asserts.

    PYTHONPATH=src python bench/bench_schedule.py [--samples 24] [--validation 100]
        [--max-iter 15] [--workers 2] [--scenario alpha-doublets] [--json FILE]

Backstepping (k1, k2) flies the alpha doublets (relative to each condition's trim) at 350 and
800 ft/s, 5,000 ft, with actuators, Table-1-sized moment errors of random sign and a 3 % mass
and actuator-lag dispersion. Four sets of gains, each flown on the same validation samples (a
seed the tunings never saw) at both conditions:

* ``paper``: the paper's k1 = 3, k2 = 8 at both speeds;
* ``tuned at 350``: k1, k2 tuned on training samples at 350 ft/s alone, flown at both;
* ``tuned at 800``: tuned at 800 ft/s alone;
* ``scheduled``: a schedule of k1 and k2 over dynamic pressure with a breakpoint at each
  condition's trim qbar, fitted on the training samples of both conditions in one problem.

Every tuning minimises the mean cost (``flightctl.sim.sensitivity.CostWeights``) under a bound on
the RMS surface-command rate at each condition: the paper gains' on the same training samples,
so no set wins by using more control. ``--shared-effort`` bounds the schedule's effort over both
conditions together instead (what a single bound over a grid allows: effort moved from one
speed to the other). ``--grid`` checks the tunings by exhaustion: every (k1, k2) of a grid
flown on the validation samples at each condition, and the best of those whose median RMS
surface rate is at most the paper gains' there (and at most 5 % above it). The table gives,
per condition, the runs that diverged, the median and 95th percentile of the largest |alpha
error| and the median RMS surface rate. If the 350-ft/s gains fail at 800 ft/s where the
800-ft/s gains (or the schedule) do not, the failure belongs to the gains; if every set fails
there, to the law.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

SPEC = """
[campaign]
name = "schedule-study"
runs = 100
seed = 1801
controllers = ["backstepping"]
chunk_runs = 20

[scenario]
source = "SCENARIO"

[plant]
aero = "morelli"
actuators = true
dt_s = 0.005
control_mode = "sampled"
speed_mode = "autothrottle"

[uncertainty]
mass_rel = { distribution = "normal", std = 0.03 }
actuator_tau_s = { distribution = "uniform", low = 0.035, high = 0.07 }

[uncertainty.moment_factors]
distribution = "table1"
scale = 1.0
signs = "random"
magnitude = "uniform"
"""
CONDITIONS = ((350.0, 5000.0), (800.0, 5000.0))
METRIC = "max_abs_error_alpha_deg"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=24, help="training samples per condition")
    ap.add_argument("--validation", type=int, default=100, help="validation samples per cond.")
    ap.add_argument("--max-iter", type=int, default=15)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scenario", default="alpha-doublets")
    ap.add_argument("--json", default=None, help="write the figures to this file")
    ap.add_argument("--shared-effort", action="store_true", help="one effort bound for both")
    ap.add_argument("--grid", action="store_true", help="the exhaustive check over (k1, k2)")
    args = ap.parse_args()

    from dataclasses import replace

    import numpy as np

    from flightctl.campaigns.plan import loop_config
    from flightctl.campaigns.spec import from_text
    from flightctl.league.spec import Condition
    from flightctl.tuning.problem import make_problem
    from flightctl.tuning.samples import draw_grid_samples, schedule_at_conditions
    from flightctl.tuning.solver import tune
    from flightctl.tuning.validate import validate

    spec = from_text(SPEC.replace("SCENARIO", args.scenario), "schedule-study")
    cfg = loop_config(spec, "backstepping")
    conds = [Condition(v, h, 0.35) for v, h in CONDITIONS]
    v_seed = spec.seed + 1

    def samples(which, n, seed=None, loop=cfg):
        return draw_grid_samples(spec, loop, n, which, seed=seed, alpha_relative_to_trim=True)

    val = {c.key: samples([c], args.validation, v_seed) for c in conds}
    sets, timings = {"paper": cfg}, {}
    for c in conds:
        t0 = time.perf_counter()
        res = tune(
            make_problem(cfg, max_iter=args.max_iter, workers=args.workers),
            samples([c], args.samples),
        )
        timings[f"tuned at {c.speed_fps:g}"] = time.perf_counter() - t0
        sets[f"tuned at {c.speed_fps:g}"] = res.config()
        print(f"tuned at {c.speed_fps:g} ft/s: {res.message}; gains", {
            k: round(res.gains[k], 3) for k in res.problem.tuned
        }, f"({timings[f'tuned at {c.speed_fps:g}']:.0f} s)", flush=True)  # fmt: skip
    sched_cfg = replace(cfg, schedule=schedule_at_conditions(cfg, conds))
    t0 = time.perf_counter()
    train = samples(conds, args.samples, loop=sched_cfg)
    if args.shared_effort:
        train = replace(train, conditions=())  # one group: one effort bound over both
    res = tune(make_problem(sched_cfg, max_iter=args.max_iter, workers=args.workers), train)
    timings["scheduled"] = time.perf_counter() - t0
    sets["scheduled"] = res.config()
    print(f"scheduled: {res.message}; gains", {
        k: round(res.gains[k], 3) for k in res.problem.tuned
    }, f"breakpoints {sched_cfg.schedule.qbar_psf} lbf/ft^2 ({timings['scheduled']:.0f} s)",
        flush=True)  # fmt: skip

    rows = []
    for name, c_cfg in sets.items():
        for c in conds:
            v = validate(c_cfg, val[c.key], workers=args.workers)
            rows.append(
                {
                    "gains": name,
                    "condition": c.key,
                    "samples": v.size,
                    "diverged": int(np.sum(v.diverged)),
                    f"{METRIC}_median": v.quantile(METRIC, 0.5),
                    f"{METRIC}_p95": v.quantile(METRIC, 0.95),
                    "rms_surface_rate_dps_median": v.quantile("rms_surface_rate_dps", 0.5),
                    "reasons": sorted({r.split(": ", 1)[-1] for r in v.reasons if r}),
                }
            )
    print(
        "\n| gains | condition | diverged | median max abs alpha error [deg] | p95 [deg] | "
        "median RMS surface rate [deg/s] |\n|---|---|---|---|---|---|"
    )
    for r in rows:
        print(
            f"| {r['gains']} | {r['condition']} | {r['diverged']} / {r['samples']} | "
            f"{r[f'{METRIC}_median']:.3f} | {r[f'{METRIC}_p95']:.3f} | "
            f"{r['rms_surface_rate_dps_median']:.3f} |"
        )
    gains = {k: c.gains() for k, c in sets.items()}
    grid = _grid(cfg, conds, val, rows, args.workers) if args.grid else []
    if args.json:
        Path(args.json).write_text(
            json.dumps({"rows": rows, "gains": gains, "timings_s": timings, "grid": grid}, indent=1)
        )


K1 = (2.0, 3.0, 4.7, 7.0, 10.0, 14.0)
K2 = (4.0, 5.5, 8.0, 12.0, 18.0, 25.0, 35.0)


def _grid(cfg, conds, val, rows, workers) -> list[dict]:
    """Every (k1, k2) of ``K1`` x ``K2`` on the validation samples of each condition; the best
    within the paper gains' median effort there (and within 5 % above it)."""
    import numpy as np

    from flightctl.tuning.validate import validate

    out = []
    for c in conds:
        paper = next(r for r in rows if r["gains"] == "paper" and r["condition"] == c.key)
        budget = paper["rms_surface_rate_dps_median"]
        points = []
        for k1 in K1:
            for k2 in K2:
                v = validate(cfg.with_gains({"k1": k1, "k2": k2}), val[c.key], workers=workers)
                points.append({
                    "k1": k1, "k2": k2, "diverged": int(np.sum(v.diverged)),
                    "effort": v.quantile("rms_surface_rate_dps", 0.5),
                    "error": v.quantile(METRIC, 0.5),
                })  # fmt: skip
        for slack in (1.0, 1.05):
            ok = [p for p in points if p["effort"] <= slack * budget]
            best = min(ok, key=lambda p: (p["diverged"], p["error"])) if ok else None
            out.append({"condition": c.key, "effort_slack": slack, "budget": budget,
                        "best": best, "points": points})  # fmt: skip
            if best:
                print(
                    f"grid at {c.key}, effort <= {slack:g} x {budget:.3f} deg/s: best k1 "
                    f"{best['k1']:g}, k2 {best['k2']:g}: {best['diverged']} diverged, median "
                    f"max |alpha error| {best['error']:.3f} deg, effort {best['effort']:.3f}"
                )
    return out


if __name__ == "__main__":
    main()
