"""The league: a small league runs; resuming, rechunking, more threads or Dask change no number;
a cell is the campaign of that scenario at that condition; cells that cannot be flown are
reported with the reason."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from flightctl.campaigns import batch as campaign_batch
from flightctl.campaigns import plan as campaign_plan
from flightctl.campaigns.columns import LYAPUNOV_COLUMNS, METRIC_COLUMNS
from flightctl.campaigns.grid import CELL_COLUMNS
from flightctl.campaigns.sampling import PARAM_COLUMNS
from flightctl.campaigns.spec import from_text as campaign_from_text
from flightctl.league import plan as league_plan
from flightctl.league.runner import MANIFEST, run_league
from flightctl.league.spec import example_spec, from_text, load_spec
from flightctl.metrics.performance import PERFORMANCE_COLUMNS
from flightctl.model.state import X
from flightctl.sim.scenario import library_scenarios, scenario

pytest.importorskip("pyarrow")

UNCERTAINTY = """
[uncertainty]
mass_rel = { distribution = "normal", std = 0.03 }
actuator_tau_s = { distribution = "uniform", low = 0.035, high = 0.07 }
aileron_loss_rel = { distribution = "uniform", low = 0.0, high = 0.1 }

[uncertainty.moment_factors]
distribution = "table1"
signs = "random"
magnitude = "uniform"
"""

SMALL = (
    """
[league]
name = "small"
samples = 5
seed = 11
chunk_runs = 2
controllers = ["backstepping", "indi"]
scenarios = ["paper", "bank-to-bank"]
duration_s = 2.0
points = [1.0]

[conditions]
speed_fps = [500.0]
altitude_ft = [10000.0, 25000.0]
"""
    + UNCERTAINTY
)
"""2 controllers x 2 scenarios x 2 conditions x 5 samples at their own gains (one front point),
2-s flights (the 1-s steps of both scenarios inside them), chunks of 2 samples: 12 chunks"""


def _metrics(out) -> pd.DataFrame:
    return pd.read_parquet(Path(out) / "metrics.parquet")


def _results(out) -> dict:
    return json.loads((Path(out) / "league.json").read_text())


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    spec = from_text(SMALL, "small.toml")
    out = tmp_path_factory.mktemp("league") / "ref"
    res = run_league(spec, out, workers=1)
    return spec, out, res, _metrics(out)


def test_a_small_league_runs(ref):
    spec, out, res, df = ref
    assert len(df) == 2 * 2 * 5 * 2 and res.cells == res.cells_flown == 4
    assert res.chunks_total == res.chunks_computed == 12 and res.runs_computed == 40
    for col in (*CELL_COLUMNS, *PERFORMANCE_COLUMNS, *PARAM_COLUMNS, *METRIC_COLUMNS):
        assert col in df, col
    assert not df.duplicated(["cell", "sample", "controller"]).any()
    # Cells in order, samples in order within each, every sample flown by both controllers.
    assert list(df["cell"]) == [c for c in range(4) for _ in range(10)]
    assert list(df["sample"][:10]) == [i for i in range(5) for _ in range(2)]
    assert set(df["scenario"]) == {"paper", "bank-to-bank"}
    assert set(df["condition"]) == {"V500-h10000-cg0.35", "V500-h25000-cg0.35"}
    # The same sampled uncertainty in every cell (common random numbers across cells).
    per_cell = df.pivot_table(index="sample", columns="cell", values="factor_Clda")
    assert np.all(per_cell.nunique(axis=1) == 1)
    assert df["failed"].dtype == bool and pd.api.types.is_string_dtype(df["envelope_violation"])
    for name in ("spec.toml", "versions.json", MANIFEST, "league.json", "league.md"):
        assert (out / name).exists(), name
    assert (out / "figures" / "heatmap.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert json.loads((out / MANIFEST).read_text())["status"] == "complete"
    assert load_spec(out / "spec.toml") == spec


def test_results_of_a_small_league(ref):
    spec, out, res, df = ref
    r = _results(out)
    assert [c["scenario"] for c in r["cells"]] == ["paper"] * 2 + ["bank-to-bank"] * 2
    for cell in r["cells"]:
        assert cell["flown"] and set(cell["controllers"]) == {"backstepping", "indi"}
        d = df[df["cell"] == cell["cell"]]
        for c, s in cell["controllers"].items():
            runs = d[d["controller"] == c]
            assert s["runs"] == 5 and s["failed"] == int(runs["failed"].sum())
            (point,) = s["points"]
            good = runs[~runs["diverged"]]["rms_norm_error_deg"]
            if len(good):
                assert point["metric"] == pytest.approx(float(np.median(good)))
        own = cell["own_gains"]
        values = {c: o["value"] for c, o in own["controllers"].items() if not o["fails"]}
        if values:
            assert own["best"] == min(values, key=values.get)
        # One point per front: the reference's effort is the only level, and no other
        # controller's front reaches it (no extrapolation), so nothing is compared.
        assert [lv["kind"] for lv in cell["levels"]] == ["reference"]
        assert cell["comparisons"] == [] and cell["verdict"] == "no comparison"
    overall = r["overall"]
    assert sum(o["own_gains"]["cells_best"] for o in overall.values()) == sum(
        c["own_gains"]["best"] is not None for c in r["cells"]
    )
    md = (out / "league.md").read_text()
    assert "## Verdicts" in md and "## Failures" in md and "bank-to-bank" in md


def test_resumed_league_equals_uninterrupted(ref, tmp_path):
    spec, _, _, df = ref
    out = tmp_path / "resumed"

    def stop(k):
        if k == 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_league(spec, out, on_chunk=stop)
    assert json.loads((out / MANIFEST).read_text())["status"] == "interrupted"
    assert len(list((out / "chunks").glob("chunk-*.parquet"))) == 5
    res = run_league(spec, out, resume=True)
    assert res.chunks_reused == 5 and res.chunks_computed == 7
    pd.testing.assert_frame_equal(_metrics(out), df)
    assert _results(out) == _results(ref[1])


def test_chunking_and_threads_change_no_number(ref, tmp_path):
    spec, _, _, df = ref
    other = from_text(SMALL.replace("chunk_runs = 2", "chunk_runs = 5"), "small.toml")
    run_league(other, tmp_path / "one-chunk-per-cell", workers=2, figures=False)
    pd.testing.assert_frame_equal(_metrics(tmp_path / "one-chunk-per-cell"), df)


def test_dask_local_cluster_identical(ref, tmp_path):
    pytest.importorskip("dask.distributed")
    spec, _, _, df = ref
    run_league(spec, tmp_path / "dask", backend="dask", dask_local=1, dask_processes=False)
    pd.testing.assert_frame_equal(_metrics(tmp_path / "dask"), df)


def test_a_cell_is_the_campaign_of_its_scenario_and_condition(ref):
    """The paper at 500 ft/s and 10,000 ft (its own condition) flown by the campaign machinery
    alone, with the same seed, uncertainty and plant: the same numbers as the league's cell."""
    df = ref[3]
    camp = campaign_from_text(
        """
[campaign]
runs = 5
seed = 11
controllers = ["backstepping", "indi"]
chunk_runs = 5
[scenario]
source = "paper"
duration_s = 2.0
[plant]
actuators = true
"""
        + UNCERTAINTY,
        "camp.toml",
    )
    plan = campaign_plan.prepare(camp)
    cols = campaign_batch.compute_chunk(plan, 0, 1, campaign_batch.BatchCache())
    cdf = pd.DataFrame(cols)
    cell = df[(df["scenario"] == "paper") & (df["condition"] == "V500-h10000-cg0.35")]
    same = [c for c in (*PARAM_COLUMNS, *METRIC_COLUMNS) if c not in LYAPUNOV_COLUMNS]
    pd.testing.assert_frame_equal(
        cell[["sample", "controller", *same]].reset_index(drop=True),
        cdf[["sample", "controller", *same]].reset_index(drop=True),
        check_dtype=False,
    )


# ----------------------------------------------------------------------------- planning
def test_every_library_scenario_trims_on_the_default_grid():
    """Every library scenario is laid out at every default condition; the cells not flown are
    exactly the tasks no aircraft could fly, each with its reason (``tests/sim/
    test_feasibility.py`` derives them)."""
    spec = from_text(example_spec(), "default.toml").with_samples(1)
    # every library scenario in still air (the turbulent one flies in the fault-grid league)
    still = tuple(n for n in library_scenarios() if not scenario(n).environment)
    assert set(spec.scenarios) <= set(still)
    plan = league_plan.prepare(replace(spec, scenarios=still))
    bad = [
        f"{c.scenario} at {c.condition.label}: {c.reason}"
        for c in plan.cells
        if not c.ok and not c.infeasible
    ]
    assert not bad, "\n".join(bad)
    infeasible = {(c.scenario, c.condition.key): c.reason for c in plan.cells if c.infeasible}
    why = {
        ("paper", "V800-h5000-cg0.35"): "below -2 g",
        ("alpha-doublets", "V800-h5000-cg0.35"): "below -2 g",
        ("high-alpha-capture", "V800-h5000-cg0.35"): "above 9 g",
        ("bank-to-bank", "V350-h25000-cg0.35"): "altitude loop asks for more lift",
        ("heading-change", "V350-h25000-cg0.35"): "altitude loop asks for more lift",
        ("load-factor-pull", "V350-h25000-cg0.35"): "load_factor loop asks for more lift",
    }
    assert set(infeasible) == set(why)
    for key, text in why.items():
        assert infeasible[key].startswith("infeasible task: ") and text in infeasible[key]
    n = len(still) * 4  # the default grid's 4 conditions
    assert len(plan.cells) == n and len(plan.chunks) == n - len(why)


def test_cells_that_cannot_be_flown_are_reported(tmp_path):
    text = (
        SMALL.replace('controllers = ["backstepping", "indi"]', 'controllers = ["backstepping"]')
        .replace('scenarios = ["paper", "bank-to-bank"]', 'scenarios = ["paper"]')
        .replace("samples = 5", "samples = 2")
        .replace("speed_fps = [500.0]", "speed_fps = [500.0, 120.0]")
    )
    spec = from_text(text, "mixed.toml")
    res = run_league(spec, tmp_path / "mixed", figures=False)
    r = _results(tmp_path / "mixed")
    slow = [c for c in r["cells"] if c["speed_fps"] == 120.0]
    assert len(slow) == 2 and not any(c["flown"] for c in slow)
    assert all("does not trim" in c["reason"] for c in slow)
    listed = [f for f in r["failed_cells"] if f["controller"] == "all"]
    assert len(listed) == 2 and "not flown" in listed[0]["reasons"][0]
    assert res.cells_flown == 2 and len(_metrics(tmp_path / "mixed")) == 2 * 2
    # Nothing at all to fly: refused in one line before anything is written.
    none = from_text(text.replace("speed_fps = [500.0, 120.0]", "speed_fps = [120.0]"), "x.toml")
    with pytest.raises(ValueError, match="no cell of the league can be flown"):
        run_league(none, tmp_path / "none")
    assert not (tmp_path / "none").exists()


def test_alpha_relative_to_the_trim():
    spec = from_text(example_spec(), "default.toml").with_samples(1)
    cfg = spec.configs()["backstepping"]
    sc = scenario("alpha-doublets")
    cond = spec.conditions()[2]  # 800 ft/s, 5000 ft
    absolute = campaign_plan.cell_setup(cfg, sc, cond)
    shift = campaign_plan.file_trim_alpha(cfg, sc)
    rel = campaign_plan.cell_setup(cfg, sc, cond, alpha_shift_rad=shift)
    trim_here = float(absolute.trim_state[X.ALPHA])
    numeric = np.array([c.alpha_deg != "trim" for c in sc.commands])
    for c, on in zip(sc.commands, numeric, strict=True):
        k = int(round(c.time_s / cfg.dt_s))
        if on:
            assert rel.commands[0, k] == pytest.approx(
                math.radians(c.alpha_deg) + trim_here - shift
            )
            assert absolute.commands[0, k] == pytest.approx(math.radians(c.alpha_deg))
        else:
            assert rel.commands[0, k] == pytest.approx(trim_here, abs=1e-15)
            assert absolute.commands[0, k] == trim_here
    assert np.array_equal(rel.commands[1:], absolute.commands[1:])


def test_a_cell_at_another_cg_is_trimmed_there():
    text = SMALL.replace(
        "altitude_ft = [10000.0, 25000.0]", "altitude_ft = [10000.0]\nxcg = [0.30, 0.35]"
    )
    spec = from_text(text, "cg.toml")
    plan = league_plan.prepare(spec)
    fwd, nom = plan.cells[0].plan, plan.cells[1].plan
    assert fwd.nominal_plant[-1] == 0.30 and nom.nominal_plant[-1] == 0.35
    a_fwd = fwd.setups["backstepping"].trim_state[X.ALPHA]
    a_nom = nom.setups["backstepping"].trim_state[X.ALPHA]
    assert a_fwd != a_nom
    # The truth at xcg 0.30 trims at its own elevator: the cell's trim input is that trim's,
    # computed here by the trim of a plant built with that c.g. (not by the plan's code).
    from flightctl.analysis.trim import TrimCondition, trim
    from flightctl.model.dynamics import F16
    from flightctl.model.params import f16_params

    cfg = spec.configs()["backstepping"]
    fwd_params = replace(f16_params(inertia_constants="exact"), xcg=0.30)
    res = trim(
        F16(aero=cfg.plant_aero, atmosphere=cfg.atmosphere, params=fwd_params),
        TrimCondition(500.0, 10000.0),
    )
    assert res.converged
    assert not np.allclose(res.input, nom.setups["indi"].trim_input)  # the c.g. matters
    assert np.allclose(fwd.setups["indi"].trim_input, res.input)
    assert fwd.setups["indi"].params.throttle_trim == pytest.approx(res.input[0])
    assert replace(spec, xcgs=(0.35,)).conditions()[0].xcg == 0.35


def test_gain_files_and_labelled_entries(tmp_path):
    (tmp_path / "bs.toml").write_text('controller = "backstepping"\n[gains]\nk2 = 12.0\nk1 = 4.0\n')
    text = SMALL.replace(
        'controllers = ["backstepping", "indi"]', 'controllers = ["backstepping", "adaptive-R2"]'
    ) + (
        '\n[controller.backstepping]\ngains_file = "bs.toml"\ngains = { k1 = 5.0 }\n'
        '\n[controller.adaptive-R2]\ntype = "adaptive"\noptions = { form = "R2" }\n'
    )
    spec = from_text(text, "gains.toml", tmp_path)
    cfgs = spec.configs()
    assert cfgs["backstepping"].gains()["k2"] == 12.0  # from the file
    assert cfgs["backstepping"].gains()["k1"] == 5.0  # the spec's own over the file's
    assert cfgs["adaptive-R2"].controller.name == "adaptive"
    assert str(cfgs["adaptive-R2"].controller.form).endswith("R2")
    assert from_text(spec.to_toml(), "again.toml") == spec
    before = spec.fingerprint()
    (tmp_path / "bs.toml").write_text("[gains]\nk2 = 13.0\n")
    assert from_text(text, "gains.toml", tmp_path).fingerprint() != before
    (tmp_path / "bs.toml").write_text('controller = "indi"\n[gains]\nk2 = 13.0\n')
    with pytest.raises(ValueError, match="gains_file must be a gain file made for backstepping"):
        from_text(text, "gains.toml", tmp_path)


def test_an_entry_of_a_controller_that_needs_actuators_takes_its_gains():
    """INDI's entry gains are checked on a loop with actuators (the controller refuses one
    without): the spec's gains reach its config."""
    text = SMALL + "\n[controller.indi]\ngains = { k2 = 12.0, omega_f = 40.0 }\n"
    cfg = from_text(text, "indi-gains.toml").configs()["indi"]
    assert cfg.gains()["k2"] == 12.0 and cfg.gains()["omega_f"] == 40.0
