"""The cost of wind, turbulence and failures: per RK4 step, and in a 1,000-run campaign. Never
asserts on time.

    PYTHONPATH=src python bench/bench_environment.py [--runs 1000] [--controller backstepping]
                                                     [--plant flat] [--quick]

Part 1, per step (the paper's 20-s run, 4000 steps, compiled, warm cache, best CPU time of 20
interleaved runs, ``time.thread_time``): the loop in still air against the same loop with
turbulence (the gust inputs and the aerodynamics at the gusty air data), with turbulence and a
sheared wind, and with turbulence, wind and the fault grid's failures; the step's size
(``Function.n_instructions``); and the NumPy draw of the turbulence per step (done once per run,
outside the compiled run), and turbulence's whole cost per step with its draw counted
(``--plant round-earth``: the same over the round Earth).

Part 2, a campaign of ``--runs`` paper runs in moderate turbulence (the library scenario
``moderate-turbulence``, Table-1 moment errors, 2 CasADi threads, warm cache) against the same
campaign in still air: wall time and runs per second.

The machine's load (``os.getloadavg``) is printed beside the figures: other work on a shared
machine inflates every wall time.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from dataclasses import replace

CAMPAIGN = """\
[campaign]
name = "bench-environment"
runs = {runs}
seed = 1
controllers = ["{controller}"]
chunk_runs = 50

[scenario]
source = "{scenario}"

[plant]
plant = "{plant}"

[uncertainty.moment_factors]
distribution = "table1"
signs = "random"
magnitude = "uniform"
"""


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f}"


def per_step(controller: str, repeats: int, plant: str = "flat") -> dict:
    from flightctl.model.params import f16_params
    from flightctl.model.turbulence import Turbulence, draw_gusts, field_at
    from flightctl.model.wind import Shear, Wind
    from flightctl.sim.closed_loop import ClosedLoopConfig, build_step
    from flightctl.sim.faults import Failures, SurfaceFailure
    from flightctl.sim.scenario import paper_scenario
    from flightctl.sim.simulate import execute, run_function, setup_run

    still = ClosedLoopConfig(controller=controller, plant=plant)
    turb = replace(still, turbulence=Turbulence("moderate"))
    windy = replace(turb, wind=Wind(speed_fps=40.0, shear=Shear.LINEAR, gradient_fps_per_ft=0.003))
    failing = replace(
        windy,
        failures=Failures(
            (
                ("elevator", SurfaceFailure("elevator", "loss", 2.0, loss_rel=0.5)),
                ("aileron", SurfaceFailure("aileron", "stuck", 1e12)),
                ("rudder", SurfaceFailure("rudder", "loss", 1e12, loss_rel=1.0)),
            )
        ),
    )
    configs = {
        "still air": still,
        "turbulence": turb,
        "+ sheared wind": windy,
        "+ failures": failing,
    }
    setups = {}
    for name, cfg in configs.items():
        setups[name] = setup_run(cfg, paper_scenario(), turbulence_seed=1)
        run_function(cfg, setups[name].steps)  # build or load once
    # interleaved repeats: a loaded machine's slow spells spread over every configuration
    cpu = {name: [] for name in configs}
    for _ in range(repeats):
        for name, cfg in configs.items():
            c0 = time.thread_time()
            execute(cfg, setups[name])
            cpu[name].append(time.thread_time() - c0)
    out = {
        name: {
            "us_per_step": min(cpu[name]) / setups[name].steps * 1e6,
            "n_instructions": build_step(cfg.structure()).n_instructions(),
        }
        for name, cfg in configs.items()
    }
    base = out["still air"]["us_per_step"]
    for v in out.values():
        v["vs_still_air_pct"] = 100.0 * (v["us_per_step"] / base - 1.0)
    field = field_at(Turbulence("moderate"), 10000.0, 500.0, f16_params().b_ft)
    draw_gusts(field, 0.005, 4000, 0)  # the filters' discretisation, cached per condition
    cpu = []
    for seed in range(repeats):
        c0 = time.thread_time()
        draw_gusts(field, 0.005, 4000, seed)
        cpu.append(time.thread_time() - c0)
    out["turbulence draw (NumPy, per run)"] = {"us_per_step": min(cpu) / 4000 * 1e6}
    whole = (
        out["turbulence"]["us_per_step"] + out["turbulence draw (NumPy, per run)"]["us_per_step"]
    )
    out["turbulence with its draw"] = {
        "us_per_step": whole,
        "vs_still_air_pct": 100.0 * (whole / base - 1.0),
    }
    # a campaign that samples the scale: a new field each run (the unit field's filters cached)
    cpu = []
    for seed in range(repeats):
        scaled = field_at(
            Turbulence("moderate", 0.5 + 0.01 * seed), 10000.0, 500.0, field.wingspan_ft
        )
        c0 = time.thread_time()
        draw_gusts(scaled, 0.005, 4000, seed)
        cpu.append(time.thread_time() - c0)
    out["draw, a new scale each run"] = {"us_per_step": min(cpu) / 4000 * 1e6}
    return out


def campaign(controller: str, runs: int, scenario: str, plant: str = "flat") -> dict:
    from flightctl.campaigns.runner import run_campaign
    from flightctl.campaigns.spec import from_text

    spec = from_text(
        CAMPAIGN.format(runs=runs, controller=controller, scenario=scenario, plant=plant)
    )
    tmp = tempfile.mkdtemp(prefix="flightctl-bench-env-")
    try:
        # a first small campaign warms the compile cache of this structure
        run_campaign(replace(spec, runs=50), os.path.join(tmp, "warm"), workers=2, figures=False)
        load = _load()
        t0 = time.perf_counter()
        res = run_campaign(spec, os.path.join(tmp, "camp"), workers=2, figures=False)
        wall = time.perf_counter() - t0
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return {"runs": runs, "wall_s": wall, "runs_per_s": runs / wall, "load": load,
            "timings_s": res.timings_s}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--controller", default="backstepping")
    ap.add_argument("--plant", default="flat", help="flat (default), round-earth or nesc")
    ap.add_argument("--quick", action="store_true", help="5 repeats, 100 runs")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    repeats, runs = (5, 100) if args.quick else (20, args.runs)
    result = {"controller": args.controller, "plant": args.plant, "load_before": _load()}
    result["per_step"] = per_step(args.controller, repeats, args.plant)
    result["per_step_load"] = _load()
    result["campaign_still_air"] = campaign(args.controller, runs, "paper", args.plant)
    result["campaign_moderate_turbulence"] = campaign(
        args.controller, runs, "moderate-turbulence", args.plant
    )
    if args.json:
        print(json.dumps(result, indent=2))
        return
    load = result["per_step_load"]
    print(
        f"{args.controller}, plant {args.plant}: cost per RK4 step (best CPU of {repeats}), {load}"
    )
    for name, v in result["per_step"].items():
        extra = ""
        if "n_instructions" in v:
            extra = f"  {v['n_instructions']:6d} instructions  {v['vs_still_air_pct']:+6.1f} %"
        elif "vs_still_air_pct" in v:
            extra = f"  {'':19s} {v['vs_still_air_pct']:+6.1f} %"
        print(f"  {name:34s} {v['us_per_step']:7.2f} us/step{extra}")
    for key in ("campaign_still_air", "campaign_moderate_turbulence"):
        c = result[key]
        print(f"{key}: {c['runs']} runs in {c['wall_s']:.1f} s, {c['runs_per_s']:.1f} runs/s "
              f"({c['load']})")  # fmt: skip


if __name__ == "__main__":
    main()
