"""The league's robustness axis ([robustness.LABEL] cases: force-model errors, ghat2 errors of
either sign, actuator bandwidth, sensor delay): parsed in one-line messages; every case's
perturbation reaches its cells' runs, and nothing else changes (common random numbers); a case's
cell is the run ``simulate`` flies with that error; the ranking says which laws adapt and
whether their learning is protected."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from flightctl.analysis.components import MOMENT_COEFFICIENTS
from flightctl.campaigns.sampling import EFFECTIVENESS_COLUMNS, PLANT_COLUMNS
from flightctl.league import plan as league_plan
from flightctl.league.results import _adapts, adaptation, league_markdown
from flightctl.league.runner import run_league
from flightctl.league.spec import example_spec, from_text
from flightctl.metrics.tracking import summary
from flightctl.sim.simulate import execute, setup_run, to_trajectory
from flightctl.uncertainty.modeling_error import CONTROL_DERIVATIVES, ModelingError

pytest.importorskip("pyarrow")

CASES = """
[robustness.nominal]
[robustness.forces]
force_model_rel = { Cx = 0.2, Cz = -0.15, thrust = 0.1 }
[robustness."ghat2-30%"]
ghat2_rel = -0.3
[robustness."ghat2+100%"]
ghat2_rel = 1.0
[robustness.slow-actuators]
actuator_tau_s = 0.12
"""

SPEC = (
    """
[league]
name = "robust"
samples = 2
seed = 5
chunk_runs = 2
controllers = ["indi"]
scenarios = ["paper"]
duration_s = 3.0
points = [1.0]             # the cases at its own gains (the fronts are test_fronts.py's)

[conditions]
speed_fps = [500.0]
altitude_ft = [10000.0]

[uncertainty]
mass_rel = { distribution = "normal", std = 0.03 }
actuator_tau_s = { distribution = "uniform", low = 0.035, high = 0.07 }

[uncertainty.moment_factors]
distribution = "table1"
signs = "random"
magnitude = "uniform"
"""
    + CASES
)
"""INDI (the law whose robustness the axis was asked for) on 3 s of the paper's manoeuvre (the
alpha step at 1 s), 2 samples in each of 5 cases: one compiled structure"""


# ----------------------------------------------------------------------------- parsing
def test_cases_are_cells_and_round_trip():
    spec = from_text(SPEC, "robust.toml")
    keys = [c.key for c in spec.conditions()]
    assert keys == [
        "V500-h10000-cg0.35-nominal",
        "V500-h10000-cg0.35-forces",
        "V500-h10000-cg0.35-ghat2-30%",
        "V500-h10000-cg0.35-ghat2+100%",
        "V500-h10000-cg0.35-slow-actuators",
    ]
    assert spec.conditions()[1].label == "500 ft/s, 10000 ft, xcg 0.35, forces"
    assert from_text(spec.to_toml(), "again.toml") == spec
    assert spec.case("forces").force_factors == (0.2, 0.0, -0.15, 0.1)
    # Without cases, nothing changes: the grid's keys and the spec's dict.
    plain = from_text(SPEC.replace(CASES, ""), "plain.toml")
    assert [c.key for c in plain.conditions()] == ["V500-h10000-cg0.35"]
    assert "robustness" not in plain.to_dict()
    assert plain.fingerprint() != spec.fingerprint()


def test_a_delay_case_gives_its_cells_loops_of_their_own():
    text = example_spec().replace("samples = 100 ", "samples = 1 ")
    text += "\n[robustness.nominal]\n[robustness.delay-40ms]\ndelay_steps = 8\n"
    spec = from_text(text, "delay.toml")
    assert spec.configs()["indi"].sensors.delay_steps == 2
    assert spec.configs(spec.case("delay-40ms"))["indi"].sensors.delay_steps == 8
    assert spec.case("delay-40ms").template(spec.template).sensors.delay_steps == 8
    assert spec.case("nominal").template(spec.template) == spec.template


@pytest.mark.parametrize(
    "table, message",
    [
        (
            "[robustness.x]\nghat2_rel = -0.5",
            r"robustness\.x\.ghat2_rel must be a number in \(-0\.5, 100\]; got -0\.5",
        ),
        (
            "[robustness.x]\nforce_model_rel = { Cm = 0.1 }",
            r"robustness\.x\.force_model_rel must be a table with only the keys Cx, Cy, Cz, thrust; got unknown key\(s\) 'Cm'",
        ),
        (
            "[robustness.x]\nforce_model_rel = { Cz = -1.0 }",
            r"robustness\.x\.force_model_rel\.Cz must be a number in \(-1, 100\]",
        ),
        (
            "[robustness.x]\nactuator_tau_s = 0.0",
            r"robustness\.x\.actuator_tau_s must be a number in \(0, 1\]",
        ),
        (
            "[robustness.x]\ndelay_steps = 3",
            r"robustness\.x\.delay_steps must be a league with a \[sensors\] table; got no \[sensors\]",
        ),
        (
            "[robustness.x]\nsigma = 3",
            r"robustness\.x must be a table with only the keys force_model_rel, ghat2_rel",
        ),
        ('[robustness."a b"]', r"robustness\.a b must be a case label without spaces or slashes"),
    ],
)
def test_bad_cases_are_one_line(table, message):
    with pytest.raises(ValueError, match=message) as info:
        from_text(SPEC.replace(CASES, "") + table, "bad.toml")
    assert "\n" not in str(info.value)


def test_a_tau_case_needs_actuators():
    text = SPEC.replace(CASES, "").replace(
        'controllers = ["indi"]', 'controllers = ["backstepping"]'
    )
    text = text.replace(
        'actuator_tau_s = { distribution = "uniform", low = 0.035, high = 0.07 }\n', ""
    )
    text += "\n[plant]\nactuators = false\n[robustness.slow]\nactuator_tau_s = 0.1\n"
    with pytest.raises(
        ValueError, match=r"robustness\.slow\.actuator_tau_s must be a league with actuators"
    ):
        from_text(text, "bad.toml")


def test_the_ranking_says_which_laws_adapt_and_which_are_protected():
    """Planned only (trims, no flights): the entries' adaptation and protection, as the
    results' ranking records them (the flown league below: indi's row says "no")."""
    text = SPEC.replace(CASES, "").replace(
        'controllers = ["indi"]',
        'controllers = ["indi", "adaptive", "adaptive-hedged", "command-filtered-adaptive"]',
    )
    text += (
        '\n[controller.adaptive-hedged]\ntype = "adaptive"\noptions = { protection = "hedged" }\n'
    )
    plan = league_plan.prepare(from_text(text, "adapt.toml").with_samples(1))
    overall = {c: adaptation(cfg.controller) for c, cfg in plan.configs.items()}
    assert not overall["indi"]["adapts"] and overall["indi"]["saturation_protection"] is None
    assert overall["adaptive"]["adapts"] and overall["adaptive"]["saturation_protection"] is None
    assert "hedging" in overall["adaptive-hedged"]["saturation_protection"]
    assert "compensat" in overall["command-filtered-adaptive"]["saturation_protection"]
    assert [_adapts(overall[c]) for c in ("indi", "adaptive")] == ["no", "yes, unprotected"]
    assert _adapts(overall["adaptive-hedged"]).startswith("yes, protected: pseudo-control")


# ----------------------------------------------------------------------------- flown
@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    spec = from_text(SPEC, "robust.toml")
    out = tmp_path_factory.mktemp("robust") / "league"
    run_league(spec, out, workers=1, figures=False)
    df = pd.read_parquet(out / "metrics.parquet")
    return spec, out, df.set_index(["condition", "sample"])


def _cell(df, case):
    return df.loc[f"V500-h10000-cg0.35-{case}"]


def test_each_case_changes_its_perturbation_and_nothing_else(flown):
    spec, out, df = flown
    nominal = _cell(df, "nominal")
    for n in CONTROL_DERIVATIVES:
        assert np.all(_cell(df, "ghat2-30%")[f"factor_{n}"] == -0.3)
        assert np.all(_cell(df, "ghat2+100%")[f"factor_{n}"] == 1.0)
    assert np.all(_cell(df, "slow-actuators")["actuator_tau_s"] == 0.12)
    assert nominal["actuator_tau_s"].between(0.035, 0.07).all()
    # Every other sampled column is the nominal cell's (common random numbers across cases).
    others = [
        "mass_slug",
        *(f"factor_{m}" for m in MOMENT_COEFFICIENTS if m not in CONTROL_DERIVATIVES),
    ]
    for case in ("forces", "ghat2-30%", "ghat2+100%", "slow-actuators"):
        pd.testing.assert_frame_equal(_cell(df, case)[others], nominal[others])
        assert not np.allclose(_cell(df, case)["rms_norm_error_deg"], nominal["rms_norm_error_deg"])
    # INDI's rate loop sees ghat2 only: over-estimated it is slower, under-estimated faster
    # (monotonic in the factor: test_indi_robustness), whatever the sample's other errors.
    faster, slower = _cell(df, "ghat2-30%"), _cell(df, "ghat2+100%")
    assert np.all(slower["max_norm_error_deg"] > 1.5 * faster["max_norm_error_deg"])
    assert np.all(_cell(df, "slow-actuators")["max_norm_error_deg"] > nominal["max_norm_error_deg"])
    r = json.loads((Path(out) / "league.json").read_text())
    assert r["league"]["robustness"]["forces"]["force_model_rel"]["Cz"] == -0.15
    assert [c["case"] for c in r["cells"]] == [c.label for c in spec.cases]
    md = league_markdown(r)
    assert "- ghat2+100%: ghat2_rel = 1" in md and "| no |" in md
    assert "- forces: force_model_rel Cx +0.2, Cz -0.15, thrust +0.1" in md


def test_a_force_case_is_the_run_simulate_flies_with_that_error(flown):
    """Sample 0 of the forces cell flown alone through setup_run: its modeling error (the
    sampled moment factors, the case's force factors) and its sampled truth and actuator, from
    the cell's own columns."""
    spec, _, df = flown
    row = _cell(df, "forces").loc[0]
    plan = league_plan.prepare(spec)
    cell = next(c for c in plan.cells if c.condition.case == "forces")
    cfg = cell.plan.configs["indi"]
    error = ModelingError(
        tuple(float(row[f"factor_{m}"]) for m in MOMENT_COEFFICIENTS), "forces",
        spec.case("forces").force_factors,
    )  # fmt: skip
    setup = setup_run(cfg, cell.plan.scenario, error, duration_s=spec.duration_s)
    params = replace(
        setup.params,
        plant_params=tuple(float(row[c]) for c in PLANT_COLUMNS),
        effectiveness=tuple(float(row[c]) for c in EFFECTIVENESS_COLUMNS),
        actuator_tau_s=float(row["actuator_tau_s"]),
    )
    assert params.force_factors == (0.2, 0.0, -0.15, 0.1)
    setup = replace(setup, params=params)
    zs, outs, _ = execute(cfg, setup, True)
    s = summary(to_trajectory(cfg, setup, zs, outs))
    nominal = _cell(df, "nominal").loc[0]
    for c in ("alpha", "beta", "phi"):
        rms = s["rms_error_deg"][c]
        assert rms == pytest.approx(float(row[f"rms_error_{c}_deg"]), rel=1e-9, abs=1e-12), c
    assert abs(s["rms_error_deg"]["alpha"] - float(nominal["rms_error_alpha_deg"])) > 1e-4
