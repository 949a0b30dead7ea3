"""The league's failures axis: failure cases as cells, flown on one compiled loop per
controller (the union of the cells' structures, the rest idle), with the same numbers as a
dedicated loop; the spec's checks; which controllers survive which failures in league.md."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from flightctl.campaigns.columns import LYAPUNOV_COLUMNS, METRIC_COLUMNS
from flightctl.cli import main
from flightctl.league import plan as league_plan
from flightctl.league.runner import run_league
from flightctl.league.spec import NO_FAILURE, from_text, library_failure_cases
from flightctl.metrics.performance import PERFORMANCE_COLUMNS

pytest.importorskip("pyarrow")

GRID = """
[league]
name = "faults"
samples = 2
seed = 5
chunk_runs = 2
controllers = ["backstepping"]
scenarios = ["paper"]
duration_s = 4.0
failures = ["nominal", "elevator-50", "rudder-lost", "half-rudder"]

[conditions]
speed_fps = [500.0]
altitude_ft = [10000.0]

[uncertainty]
mass_rel = { distribution = "normal", std = 0.03 }

[failure_cases.half-rudder.r]
surface = "rudder"
kind = "loss"
time_s = { distribution = "uniform", low = 1.5, high = 2.5 }
loss_rel = 0.5
"""
SAME = [c for c in (*METRIC_COLUMNS, *PERFORMANCE_COLUMNS) if c not in LYAPUNOV_COLUMNS]


def _metrics(out) -> pd.DataFrame:
    return pd.read_parquet(Path(out) / "metrics.parquet")


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    spec = from_text(GRID, "faults.toml")
    out = tmp_path_factory.mktemp("faults") / "grid"
    run_league(spec, out, workers=1, figures=False)
    return spec, out, _metrics(out)


def test_the_cases_are_cells_flown_on_one_loop(grid):
    spec, _, df = grid
    plan = league_plan.prepare(spec)
    assert [c.failure_case for c in plan.cells] == list(spec.failures)
    assert [c.label for c in plan.cells][:2] == ["paper", "paper [elevator-50]"]
    cfg = plan.configs["backstepping"]
    kinds = sorted((f.surface, f.kind) for _, f in cfg.failures.surfaces)
    assert kinds == [("elevator", "loss"), ("rudder", "loss")]  # the two rudder cases share one
    assert all(c.plan.configs["backstepping"] is cfg for c in plan.cells)
    assert set(df["failure_case"]) == set(spec.failures)
    nominal = df[df["failure_case"] == NO_FAILURE]
    assert nominal[["failure_elevator_time_s", "failure_r_time_s"]].isna().all().all()
    half = df[df["failure_case"] == "half-rudder"]
    assert (
        half["failure_r_time_s"].between(1.5, 2.5).all() and half["failure_r_time_s"].nunique() == 2
    )


def test_a_cell_flies_as_on_its_own_loop(grid, tmp_path):
    """The nominal cell is the league without failures and the elevator-50 cell the league
    with that [failures] table for every cell, number for number: an idle failure changes
    nothing."""
    _, _, df = grid
    plain = GRID.replace('failures = ["nominal", "elevator-50", "rudder-lost", "half-rudder"]', "")
    plain = plain.split("[failure_cases")[0]
    run_league(from_text(plain, "plain.toml"), tmp_path / "plain", figures=False)
    table = library_failure_cases()["elevator-50"]
    lines = [
        f"[failures.{n}]\n" + "".join(f"{k} = {v!r}\n".replace("'", '"') for k, v in t.items())
        for n, t in table.items()
    ]
    run_league(from_text(plain + "\n".join(lines), "e50.toml"), tmp_path / "e50", figures=False)
    for out, case in (("plain", NO_FAILURE), ("e50", "elevator-50")):
        mine = df[df["failure_case"] == case].reset_index(drop=True)
        theirs = _metrics(tmp_path / out)
        pd.testing.assert_frame_equal(mine[SAME], theirs[SAME], check_dtype=False)
    assert (
        df[df["failure_case"] == "elevator-50"]["rms_norm_error_deg"].to_numpy()
        != df[df["failure_case"] == NO_FAILURE]["rms_norm_error_deg"].to_numpy()
    ).all()


def test_league_md_says_who_survives_which_failure(grid):
    _, out, df = grid
    results = json.loads((Path(out) / "league.json").read_text())
    by = results["by_failure"]
    assert list(by) == list(from_text(GRID, "faults.toml").failures)
    for case, row in by.items():
        mine = df[df["failure_case"] == case]
        assert row["backstepping"]["runs"] == len(mine)
        assert row["backstepping"]["runs_failed"] == int(mine["failed"].sum())
    md = (Path(out) / "league.md").read_text()
    assert "## Failure cases: failed runs / runs (cells failed)" in md
    assert "| elevator-50 | " in md


def test_the_spec_round_trips_and_the_cases_enter_the_fingerprint():
    spec = from_text(GRID, "faults.toml")
    assert from_text(spec.to_toml(), "again.toml") == spec
    assert (
        from_text(GRID.replace("loss_rel = 0.5", "loss_rel = 0.6"), "b.toml").fingerprint()
        != spec.fingerprint()
    )
    shipped = library_failure_cases()
    assert set(shipped) == {"elevator-50", "elevator-25", "aileron-stuck", "rudder-lost"}
    assert shipped["elevator-25"]["elevator"]["loss_rel"] == 0.75  # 25 % of the tail remains


def test_the_failures_and_the_robustness_axes_make_every_combination():
    """A failure case in a robustness case: the cell's template has both, its loops the
    case's sensor delay on the failures' union (trimmed here, not flown)."""
    text = GRID.replace(', "half-rudder"]', "]").split("[failure_cases")[0] + (
        "\n[sensors]\ndelay_steps = 1\n"
        "\n[robustness.nominal]\n[robustness.ghat2-minus30]\nghat2_rel = -0.3\n"
        "[robustness.delay-4]\ndelay_steps = 4\n"
    )
    spec = from_text(text, "both.toml")
    assert from_text(spec.to_toml(), "again.toml") == spec
    plan = league_plan.prepare(spec)
    got = [(c.failure_case, c.condition.case) for c in plan.cells]
    assert got == [
        (f, r) for f in spec.failures for r in ("nominal", "ghat2-minus30", "delay-4")
    ]  # failure-major within the scenario, then the conditions with their cases
    for cell in plan.cells:
        cfg = cell.plan.configs["backstepping"]
        assert cfg.sensors.delay_steps == (4 if cell.condition.case == "delay-4" else 1)
        kinds = sorted((f.surface, f.kind) for _, f in cfg.failures.surfaces)
        assert kinds == [("elevator", "loss"), ("rudder", "loss")]
        failures = cell.plan.spec.environment.failures
        assert [t.name for t in failures] == (
            []
            if cell.failure_case == NO_FAILURE
            else list(library_failure_cases()[cell.failure_case])
        )
        ghat2 = dict(cell.plan.spec.factors.overrides).get("Cmde")
        if cell.condition.case == "ghat2-minus30":
            assert ghat2.value == -0.3
        else:
            assert ghat2 is None


@pytest.mark.parametrize(
    "change, message",
    [
        (('"rudder-lost"', '"rudder-gone"'), "league.failures must be"),
        (
            ("[failure_cases.half-rudder.r]", "[failures.r]"),
            'league.failures must be ["nominal"] when the spec has a [failures] table',
        ),
        ((', "half-rudder"]', "]"), "failure_cases must be cases named in league.failures"),
        (
            ("loss_rel = 0.5", "loss_rel = 1.5"),
            "failure_cases.half-rudder: failures.r.loss_rel must be a number in [0, 1]; got 1.5",
        ),
    ],
)
def test_bad_failure_cases_are_refused_in_one_line(tmp_path, capsys, change, message):
    with pytest.raises(ValueError) as info:
        from_text(GRID.replace(*change), "bad.toml")
    assert message in str(info.value) and "\n" not in str(info.value), str(info.value)
    path = tmp_path / "bad.toml"
    path.write_text(GRID.replace(*change))
    assert main(["league", "--spec", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert not (tmp_path / "out").exists()
