"""``flightctl league --tune``: every front point is ``tune``'s gains at the family point's
effort, on training samples disjoint from the evaluation samples; the tuned point meets its
budget and is no worse than the family point there (both checked by flying the gains again,
with the forward run and with the gradient's own evaluation); the evaluation runs fly the
tuned gains; a resumed tuned league equals an uninterrupted one and never mixes tuned and
family points; bad keys and flags are one line."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from flightctl.campaigns.batch import BatchCache, compute_chunk
from flightctl.campaigns.grid import cell_key
from flightctl.campaigns.spec import MAX_RUNS
from flightctl.cli import main
from flightctl.league.plan import prepare
from flightctl.league.runner import run_league
from flightctl.league.spec import from_text
from flightctl.sim.sensitivity import CostWeights, evaluate
from flightctl.tuning.fronts import RECORDS_FILE, TRAIN_START, TUNING_DIR, training_samples
from flightctl.tuning.fronts import tune_fronts as tuner
from flightctl.tuning.objective import Objective
from flightctl.validation import ParameterError

pytest.importorskip("pyarrow")

BASE = """
[league]
name = "tuned"
samples = 3
seed = 11
chunk_runs = 2
controllers = ["backstepping", "soft"]
scenarios = ["paper"]
duration_s = 3.0
points = [0.7071067811865476, 1.4142135623730951]
{tune}

[controller.soft]
type = "backstepping"
gains = {{ k2 = 6.0 }}
{entry}

[conditions]
speed_fps = [502.0]
altitude_ft = [15000.0]

[plant]
actuators = false

[uncertainty.moment_factors]
distribution = "table1"
scale = 1.0
signs = "random"
magnitude = "uniform"
"""
"""two entries of one structure (backstepping at its own gains and at a softer k2: the gradient
is compiled once), the paper's manoeuvre cut to 3 s (its 1-s bank step inside), one cell, two
points, 3 evaluation samples"""
TUNE = "tune = true\ntune_samples = 3\ntune_max_iter = 3"
SPEC = BASE.format(tune=TUNE, entry="tune_max_iter = 2")
FAMILY = BASE.format(tune="", entry="")
FEASIBILITY_TOL = 1e-4
"""tune's relative slack on its effort bound (``flightctl.tuning.solver.FEASIBILITY_TOL``)"""


def _records(out) -> dict:
    return json.loads((Path(out) / TUNING_DIR / RECORDS_FILE).read_text())


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    spec = from_text(SPEC, "tuned.toml")
    out = tmp_path_factory.mktemp("tuned") / "ref"
    res = run_league(spec, out, workers=1, figures=False, tuner=tuner)
    grid = prepare(spec)
    return spec, out, res, pd.read_parquet(out / "metrics.parquet"), _records(out), grid


def _fly(plan, label, s, gains, indices):
    """``label``'s runs of ``plan``'s cell at point ``s`` with ``gains`` (a dict; None: the
    family's) on samples ``indices``, by the forward compiled run (the league's engine)."""
    cfg = plan.configs[label]
    vector = None if gains is None else tuple(cfg.with_gains(gains).gain_vector())
    one = replace(
        plan,
        configs={label: cfg},
        setups={label: plan.setups[label]},
        chunks=((indices[0], indices[-1] + 1),),
        points=(s,),
        point_gains={label: (vector,)},
    )
    return compute_chunk(one, 0, 1, BatchCache(), lyapunov=False)


def _timeless(doc):
    """``doc`` without its wall times (the only numbers a repeat may change)."""
    if isinstance(doc, dict):
        return {k: _timeless(v) for k, v in doc.items() if k != "wall_s"}
    if isinstance(doc, list):
        return [_timeless(v) for v in doc]
    return doc


def _point(records, label, s):
    entry = next(e for e in records["entries"] if e["label"] == label)
    return next(p for p in entry["points"] if p["s"] == s)


def test_every_point_is_tuned_on_samples_disjoint_from_the_evaluation(ref):
    spec, out, res, df, records, grid = ref
    assert records["fingerprint"] == spec.fingerprint() and records["complete"]
    assert records["training_start"] == TRAIN_START == MAX_RUNS
    assert int(df["sample"].max()) < TRAIN_START  # an evaluation sample never has such an index
    for e in records["entries"]:
        assert e["training_samples"] == [TRAIN_START, TRAIN_START + 2]
        assert [p["s"] for p in e["points"]] == list(spec.points)
        for p in e["points"]:
            assert p["tuned"], p["reason"]
            budget = 2 if e["label"] == "soft" else spec.tune_max_iter  # its own, the league's
            assert p["max_iter"] == budget and 1 <= p["iterations"] <= budget
            assert (
                out / TUNING_DIR / "cell0" / e["label"] / f"s{p['s']:g}" / "gains.toml"
            ).exists()
    t = json.loads((out / "league.json").read_text())["tuning"]
    assert t["entries"]["soft"]["tuned"] == 2 and t["max_iter"] == 3
    assert t["entries"]["soft"]["iteration_budget"] == 4
    assert "## Tuned fronts" in (out / "league.md").read_text()


def test_the_evaluation_runs_fly_the_tuned_gains_not_the_family(ref):
    spec, out, res, df, records, grid = ref
    plan = grid.cells[0].plan
    for label in spec.controllers:
        cfg = plan.configs[label]
        for s in spec.points:
            p = _point(records, label, s)
            rows = df[(df["controller"] == label) & (df["point"] == s)]
            for g in ("k1", "k2"):
                assert (rows[f"gain_{g}"] == p["gains"][g]).all()
            family = cfg.controller.family_gains(cfg.gains(), s)
            assert p["start_gains"]["k2"] == pytest.approx(family["k2"], rel=1e-15)
            assert p["gains"]["k2"] != family["k2"]  # the tuning moved it


def test_a_tuned_point_meets_its_budget_on_its_training_samples(ref):
    """Flown again by the forward run (not the gradient's sweep that tuned it): the family
    point's RMS surface rate over the training samples is the budget, and the tuned point's is
    within it (tune's relative slack)."""
    spec, out, res, df, records, grid = ref
    plan = grid.cells[0].plan
    indices = range(TRAIN_START, TRAIN_START + spec.tune_samples)
    for label in spec.controllers:
        for s in spec.points:
            p = _point(records, label, s)
            family = _fly(plan, label, s, None, indices)
            tuned = _fly(plan, label, s, p["gains"], indices)
            assert list(tuned["sample"]) == list(indices)
            budget = math.sqrt(np.mean(np.square(family["rms_surface_rate_dps"])))
            effort = math.sqrt(np.mean(np.square(tuned["rms_surface_rate_dps"])))
            assert p["budget_dps"] == pytest.approx(budget, rel=1e-9)
            assert effort <= budget * (1 + FEASIBILITY_TOL)
            assert p["effort_final_dps"] == pytest.approx(effort, rel=1e-9)


def test_at_equal_budget_the_tuned_point_is_no_worse_than_the_family_point(ref):
    """tune's objective on the training samples, evaluated afresh at both gain sets."""
    spec, out, res, df, records, grid = ref
    plan = grid.cells[0].plan
    better = 0
    for label in spec.controllers:
        train = training_samples(plan, label, spec.tune_samples)
        cfg = plan.configs[label]
        for s in spec.points:
            p = _point(records, label, s)
            costs = []
            for gains in (p["start_gains"], p["gains"]):
                loop = cfg.with_gains(gains)
                params = train.params_with(loop, loop.gain_vector())
                sens = evaluate(loop, train.z0s, train.commands, params, CostWeights())
                costs.append(Objective().value(sens.values["cost"]))
            family, tuned = costs
            assert p["objective_start"] == pytest.approx(family, rel=1e-12)
            assert p["objective_final"] == pytest.approx(tuned, rel=1e-12)
            assert tuned <= family
            better += tuned < family * (1 - 1e-3)
    assert better >= 1  # the tuning did something


def test_the_fingerprint_holds_the_tuned_gains(ref):
    spec, out, res, df, records, grid = ref
    family = from_text(FAMILY, "family.toml")
    assert family.fingerprint() != spec.fingerprint()  # tune is in the spec's
    exp = spec.experiment()
    key = cell_key("paper", "nominal", grid.cells[0].condition)
    gains = ((("k1", 1.0), ("k2", 2.0)), None)
    a = replace(exp, tuned=(((key, "backstepping"), gains),))
    b = replace(exp, tuned=(((key, "backstepping"), ((("k1", 1.0), ("k2", 2.5)), None)),))
    assert len({exp.fingerprint(), a.fingerprint(), b.fingerprint()}) == 3
    meta = json.loads((out / "league.json").read_text())["league"]
    assert meta["fingerprint"] not in (spec.fingerprint(), family.fingerprint())


def test_a_resumed_tuned_league_equals_an_uninterrupted_one(ref, tmp_path):
    spec, out, res, df, records, grid = ref
    run = tmp_path / "resumed"

    def stop(k):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_league(spec, run, workers=1, figures=False, tuner=tuner, on_chunk=stop)
    notes = []
    again = run_league(spec, run, workers=1, resume=True, figures=False, tuner=tuner,
                       notice=notes.append)  # fmt: skip
    assert again.chunks_reused == 1 and again.chunks_computed == res.chunks_total - 1
    assert any("reusing 2 tuned entries" in n for n in notes)
    pd.testing.assert_frame_equal(pd.read_parquet(run / "metrics.parquet"), df)
    assert _timeless(_records(run)) == _timeless(records)
    # a tuned folder is never resumed as a family league, nor the other way round
    family = from_text(FAMILY, "family.toml")
    with pytest.raises(ValueError, match="tune"):
        run_league(family, run, workers=1, resume=True, figures=False)


def test_an_interrupted_tuning_resumes_from_its_records(ref, tmp_path):
    """Stopped after the first entry's tuning: the resume tunes the second only."""
    spec, out, res, df, records, grid = ref
    run = tmp_path / "mid"
    calls = []

    def stopping(grid_, out_, workers, notice):
        def progress(done, total):
            calls.append(done)
            if done == 1:
                raise KeyboardInterrupt

        return tuner(grid_, out_, workers, notice, progress=progress)

    with pytest.raises(KeyboardInterrupt):
        run_league(spec, run, workers=1, figures=False, tuner=stopping)
    assert len(_records(run)["entries"]) == 1 and not _records(run)["complete"]
    notes = []
    run_league(spec, run, workers=1, resume=True, figures=False, tuner=tuner,
               notice=notes.append)  # fmt: skip
    assert any("reusing 1 tuned entries" in n for n in notes)
    pd.testing.assert_frame_equal(pd.read_parquet(run / "metrics.parquet"), df)


@pytest.mark.parametrize(
    "tune, message",
    [
        ("tune = 1", "league.tune must be"),
        ("tune_samples = 4", "league.tune_samples must be given only with league.tune = true"),
        ("tune = true\ntune_max_iter = 0", "league.tune_max_iter must be"),
        ("tune = true\ntune_samples = 1001", "league.tune_samples must be"),
    ],
)
def test_bad_tuning_keys_are_one_line(tune, message):
    with pytest.raises(ValueError, match=message) as err:
        from_text(BASE.format(tune=tune, entry=""), "bad.toml")
    assert "\n" not in str(err.value)


def test_an_entry_budget_needs_a_tuned_league():
    with pytest.raises(ValueError, match="controller.soft.tune_max_iter must be given only with"):
        from_text(BASE.format(tune="", entry="tune_max_iter = 2"), "bad.toml")


def test_tuning_refuses_sampled_gains():
    sampled = '\n[gains]\nk1 = { distribution = "uniform", low = 3.0, high = 4.0 }\n'
    with pytest.raises(ValueError, match=r"gains\.k1 must be a fixed number in a league with"):
        from_text(SPEC + sampled, "bad.toml")
    plain = from_text(FAMILY + sampled, "ok.toml")
    with pytest.raises(ParameterError, match=r"gains\.k1 must be a fixed number"):
        plain.with_tuning(True)


def test_run_league_needs_the_tuner():
    with pytest.raises(ValueError, match="pass tuner=flightctl.tuning.fronts.tune_fronts"):
        run_league(from_text(SPEC, "tuned.toml"), "/nonexistent/never-written")


def test_the_flag_equals_the_key_end_to_end(ref, tmp_path, capsys):
    spec, out, res, df, records, grid = ref
    path = tmp_path / "family.toml"
    path.write_text(FAMILY)
    cli_out = tmp_path / "cli"
    args = ["league", "--spec", str(path), "--out", str(cli_out), "--workers", "1"]
    assert (
        main([*args, "--tune", "--tune-samples", "3", "--tune-max-iter", "3", "--no-figures"]) == 0
    )
    assert "tuned fronts: 4 of 4 points tuned" in capsys.readouterr().out
    got = pd.read_parquet(cli_out / "metrics.parquet")
    # backstepping has the league's budget in both (soft, its own of 2 in the fixture's spec)
    mine = (got["controller"] == "backstepping").to_numpy()
    pd.testing.assert_frame_equal(
        got[mine].reset_index(drop=True),
        df[(df["controller"] == "backstepping").to_numpy()].reset_index(drop=True),
    )
    assert not got[~mine]["gain_k1"].isin(df[~mine]["gain_k1"]).any()
    # soft flew the flag's budget: 3 iterations at each of its 2 points
    tuning = json.loads((cli_out / "league.json").read_text())["tuning"]
    assert tuning["max_iter"] == 3 and tuning["entries"]["soft"]["iteration_budget"] == 6
    assert (cli_out / TUNING_DIR / "cell0" / "soft" / "s1.41421" / "gains.toml").exists()


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--tune-samples", "3"], "--tune-samples must be given only with league.tune = true"),
        (["--tune", "--tune-max-iter", "0"], "--tune-max-iter"),
    ],
)
def test_bad_tuning_flags_are_one_line(tmp_path, capsys, flags, message):
    path = tmp_path / "family.toml"
    path.write_text(FAMILY)
    out = tmp_path / "never"
    try:
        code = main(["league", "--spec", str(path), "--out", str(out), *flags])
    except SystemExit as exc:  # argparse's own refusal of a flag's value
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not out.exists()


def test_a_point_tune_cannot_improve_keeps_its_family_gains(ref, tmp_path, monkeypatch):
    """A family point that blows up on a training sample has no budget to tune at, and one
    whose best iterate within tune's deflection bound is worse than the family point is not
    taken: both fly their family's gains, and league.md names them with the reasons."""
    spec, out, res, df, records, grid = ref
    import flightctl.tuning.fronts as fronts

    real = fronts.tune

    def tune(problem, train):
        if problem.cfg.gains()["k1"] < 2.5:  # the point at s = 0.707 (k1 = 3 at s = 1)
            raise RuntimeError("the start gains give a non-finite cost on the training samples")
        got = real(problem, train)  # at s = 1.414: as if its best were worse than the start
        return replace(got, objective_final=got.objective_start * (1 + 1e-9))

    monkeypatch.setattr(fronts, "tune", tune)
    run = tmp_path / "fallback"
    run_league(spec, run, workers=1, figures=False, tuner=fronts.tune_fronts)
    recs = _records(run)
    plan = grid.cells[0].plan
    got = pd.read_parquet(run / "metrics.parquet")
    for label in spec.controllers:
        cfg = plan.configs[label]
        for s, why in zip(spec.points, ("non-finite", "above the family point's"), strict=True):
            p = _point(recs, label, s)
            assert not p["tuned"] and p["gains"] is None and why in p["reason"]
            family = cfg.controller.family_gains(cfg.gains(), s)
            rows = got[(got["controller"] == label) & (got["point"] == s)]
            assert (rows["gain_k2"] == family["k2"]).all()
            assert not (run / TUNING_DIR / "cell0" / label / f"s{s:g}").exists()
        assert (
            _point(recs, label, spec.points[1])["rejected_gains"]
            == _point(records, label, spec.points[1])["gains"]
        )
    md = (run / "league.md").read_text()
    assert "Points that kept the family's gains" in md and "s = 0.707107: the start gains" in md
    assert "s = 1.41421: the best iterate within the deflection bound" in md
