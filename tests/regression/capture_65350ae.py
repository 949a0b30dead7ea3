"""Record the numbers of main at commit 65350ae, before the controller-interface refactor.

This script ran once against that commit's API (``ClosedLoopConfig(controller=...)``, moment
factors as an array); it does not run on later code. Its output, ``baseline_65350ae.json``, is the
regression guard of ``test_no_result_moves.py``: the refactor must not move any result by more than
1e-9. It is a snapshot of the earlier code, kept on top of (never instead of) the correctness
tests that compare against published and independent numbers.
"""

import json
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from flightctl.control.backstepping import BacksteppingGains
from flightctl.control.neural import AdaptiveGains
from flightctl.model.actuators import Actuators
from flightctl.model.aero import aero_model
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import paper_scenario
from flightctl.sim.simulate import simulate
from flightctl.uncertainty.modeling_error import paper

EVERY = 100  # keep every 100th sample (0.5 s at 5 ms)

# name -> (config kwargs, modeling error on?)
CASES = {
    "backstepping_exact": ({"controller": "backstepping"}, False),
    "adaptive_exact": ({"controller": "adaptive"}, False),
    "two_timescale_exact": ({"controller": "two-timescale"}, False),
    "backstepping_table1": ({"controller": "backstepping"}, True),
    "adaptive_table1": ({"controller": "adaptive"}, True),
    "two_timescale_table1": ({"controller": "two-timescale"}, True),
    "adaptive_literal_table1": ({"controller": "adaptive", "adaptive": {"form": "literal"}}, True),
    "adaptive_r2_table1": ({"controller": "adaptive", "adaptive": {"form": "R2"}}, True),
    "adaptive_statesu_table1": (
        {"controller": "adaptive", "adaptive": {"inputs": "states+u"}},
        True,
    ),
    "adaptive_hidden5_table1": ({"controller": "adaptive", "adaptive": {"hidden": 5}}, True),
    "adaptive_actuators_table1": ({"controller": "adaptive", "actuators": True}, True),
    "backstepping_actuators_table1": ({"controller": "backstepping", "actuators": True}, True),
    "backstepping_vdot_exact": (
        {"controller": "backstepping", "gains": {"include_vdot_term": True}},
        False,
    ),
    "backstepping_fixed_throttle": (
        {"controller": "backstepping", "speed_mode": "fixed_throttle"},
        False,
    ),
    "adaptive_frozen_v_table1": ({"controller": "adaptive", "speed_mode": "frozen_v"}, True),
    "adaptive_continuous_table1": (
        {"controller": "adaptive", "control_mode": "continuous"},
        True,
    ),
    "adaptive_50hz_table1": ({"controller": "adaptive", "control_period_steps": 4}, True),
    "backstepping_tables_exact": ({"controller": "backstepping", "plant_aero": "tables"}, False),
    "adaptive_tables_exact": ({"controller": "adaptive", "plant_aero": "tables"}, False),
    "backstepping_k2_30_table1": ({"controller": "backstepping", "gains": {"k2": 30.0}}, True),
    "adaptive_gamma10_table1": (
        {"controller": "adaptive", "adaptive": {"gamma_w": 10.0, "gamma_v": 10.0}},
        True,
    ),
}


def config(kw: dict) -> ClosedLoopConfig:
    kw = dict(kw)
    if "adaptive" in kw:
        kw["adaptive"] = AdaptiveGains(**kw["adaptive"])
    if "gains" in kw:
        kw["gains"] = BacksteppingGains(**kw["gains"])
    if kw.get("actuators"):
        kw["actuators"] = Actuators()
    if "plant_aero" in kw:
        kw["plant_aero"] = aero_model(kw["plant_aero"])
    return ClosedLoopConfig(**kw)


def record_run(kw: dict, with_error: bool) -> dict:
    traj = simulate(config(kw), paper_scenario(), paper().as_array() if with_error else (0.0,) * 13)
    idx = np.arange(0, len(traj.time_s), EVERY)
    return {
        "config": kw,
        "modeling_error": "paper" if with_error else "none",
        "diverged": traj.diverged,
        "samples": len(traj.time_s),
        "every": EVERY,
        "states": traj.states[idx].tolist(),
        "deflections": traj.deflections[idx].tolist(),
        "references": traj.references[idx].tolist(),
        "max_abs_error_rad": np.max(np.abs(traj.tracking_error), axis=0).tolist(),
        "rms_error_rad": np.sqrt(np.mean(traj.tracking_error**2, axis=0)).tolist(),
        "max_abs_deflection_rad": np.max(np.abs(traj.deflections), axis=0).tolist(),
        "max_weight_norm": float(np.max(traj.weight_norm)),
        "lyapunov": traj.lyapunov[idx].tolist(),
    }


def record_campaign(example: Path, runs: int) -> dict:
    import pandas as pd

    with tempfile.TemporaryDirectory() as tmp:
        spec = Path(tmp) / "spec.toml"
        text = example.read_text().replace("runs = 1000", f"runs = {runs}")
        spec.write_text(text)
        out = Path(tmp) / "out"
        subprocess.run(
            [
                "flightctl",
                "campaign",
                "run",
                str(spec),
                "--out",
                str(out),
                "--workers",
                "2",
                "--json",
            ],
            check=True,
            capture_output=True,
        )
        df = pd.read_parquet(out / "metrics.parquet")
    num = df.select_dtypes(include=[np.number, bool])
    return {
        "runs": runs,
        "rows": len(df),
        "columns": {c: num[c].astype(float).tolist() for c in num.columns},
        "controller": df["controller"].tolist(),
    }


def main() -> None:
    here = Path(__file__).parent
    out = {
        "commit": "65350ae",
        "runs": {name: record_run(kw, err) for name, (kw, err) in CASES.items()},
        "campaign_table1_200": record_campaign(
            here.parents[1] / "examples" / "campaign_table1.toml", 200
        ),
    }
    (here / "baseline_65350ae.json").write_text(json.dumps(out) + "\n")


if __name__ == "__main__":
    main()
