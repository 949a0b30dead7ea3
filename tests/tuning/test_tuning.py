"""Tuning from deliberately poor gains: the objective drops, the gains move back towards the
known better region, the effort bound holds, and a tuning repeats exactly."""

import math
from dataclasses import replace

import numpy as np
import pytest

from flightctl.sim.sensitivity import evaluate
from flightctl.tuning.objective import Objective
from flightctl.tuning.problem import TuningFile, make_problem, read_tuning_file
from flightctl.tuning.samples import check_spec_for_tuning, draw_samples, loop_config
from flightctl.tuning.solver import Evaluator, tune
from flightctl.tuning.validate import validate

PAPER_K2 = 8.0
TRAIN_SAMPLES = 4


@pytest.fixture(scope="module")
def setting(short_spec):
    cfg = loop_config(short_spec, "backstepping")
    train = draw_samples(short_spec, cfg, TRAIN_SAMPLES)
    # the paper's gains' effort on these samples: the bound of the "known better region"
    paper = make_problem(cfg)
    effort = Evaluator(paper, train).at(np.zeros(len(paper.tuned))).rms_rate_dps
    return cfg, train, effort


@pytest.mark.parametrize("objective", ["mean", "cvar:0.75", "max"])
def test_tuning_from_k2_halved_lowers_the_objective_and_raises_k2(setting, objective):
    cfg, train, effort = setting
    poor = cfg.with_gains({"k2": PAPER_K2 / 2})
    prob = make_problem(
        poor, objective=Objective.parse(objective), max_iter=20, max_rms_surface_rate_dps=effort
    )
    res = tune(prob, train)
    assert res.objective_final < 0.6 * res.objective_start, res.message
    # k2 goes back up (the paper's 8 or beyond, within the same effort as the paper's gains)
    assert res.gains["k2"] > 0.85 * PAPER_K2, res.gains
    assert res.effort_final_dps <= effort * (1 + 1e-4)
    # it stops at a KKT point: the gradient left once the active effort bound absorbs its part
    assert min(h["projected_grad_norm"] for h in res.history) < 0.02 * res.history[0]["grad_norm"]
    # the history starts at the start and records every iteration
    assert res.history[0]["gains"]["k2"] == PAPER_K2 / 2
    assert res.history[0]["objective"] == pytest.approx(res.objective_start)
    assert [h["iteration"] for h in res.history] == list(range(len(res.history)))
    # the objective it reports is the objective of the runs it returns
    tuned = res.config()
    s = evaluate(
        tuned,
        train.z0s,
        train.commands,
        train.params_with(tuned, tuned.gain_vector()),
        prob.weights,
    )
    assert prob.objective.value(s.values["cost"]) == pytest.approx(res.objective_final, rel=1e-12)


def test_the_effort_bound_binds(setting):
    """With less effort allowed than the start uses, the tuning ends at (not above) the bound."""
    cfg, train, effort = setting
    tight = 0.97 * effort
    prob = make_problem(cfg, max_iter=25, max_rms_surface_rate_dps=tight)
    res = tune(prob, train)
    assert res.effort_final_dps <= tight * (1 + 1e-4)
    assert res.effort_final_dps >= tight * 0.99  # tracking pushes it against the bound
    assert res.history[0]["feasible"] is False  # the start was above it


def test_a_tuning_repeats_exactly(setting):
    cfg, train, effort = setting
    prob = make_problem(cfg.with_gains({"k2": 4.0}), max_iter=6, max_rms_surface_rate_dps=effort)
    a, b = tune(prob, train), tune(prob, train)
    assert a.gains == b.gains
    assert [h["objective"] for h in a.history] == [h["objective"] for h in b.history]


def test_only_the_named_gains_move(setting, tmp_path):
    cfg, train, effort = setting
    path = tmp_path / "bounds.toml"
    path.write_text("[bounds]\nk2 = [2.0, 40.0]\n")
    prob = make_problem(
        cfg.with_gains({"k2": 4.0}),
        read_tuning_file(path),
        max_iter=10,
        max_rms_surface_rate_dps=effort,
    )
    assert prob.tuned == ("k2",)
    res = tune(prob, train)
    assert res.gains["k1"] == cfg.gains()["k1"]
    assert res.gains["k2"] > 4.0


def test_validation_flies_the_gains_it_is_given(setting, short_spec):
    cfg, _, _ = setting
    val = draw_samples(short_spec, cfg, 3, seed=short_spec.seed + 1)
    a = validate(cfg, val)
    b = validate(cfg.with_gains({"k2": 16.0}), val)
    assert a.indices == b.indices and a.seed == short_spec.seed + 1
    assert not a.diverged.any() and not b.diverged.any()
    assert np.all(b.metrics["max_abs_error_phi_deg"] < a.metrics["max_abs_error_phi_deg"])
    assert np.all(np.isfinite(a.metrics["cost"]))


def test_training_and_validation_samples_differ_by_their_seed(short_spec):
    cfg = loop_config(short_spec, "backstepping")
    t = draw_samples(short_spec, cfg, 3)
    v = draw_samples(short_spec, cfg, 3, seed=short_spec.seed + 1)
    again = draw_samples(short_spec, cfg, 3)
    np.testing.assert_array_equal(t.params, again.params)
    assert not np.allclose(t.params, v.params)
    assert t.steps == 600 and t.commands.shape == (3, 3 * 600)


@pytest.mark.parametrize(
    "bounds, message",
    [
        ({"k9": (1.0, 2.0)}, "unknown gain(s) k9"),
        ({"k2": (10.0, 20.0)}, "exclude the start value 8"),
        ({"k2": (20.0, 10.0)}, "0 < low < high"),
        ({"k2": (0.0, 10.0)}, "0 < low < high"),
        ({"k2": (1.0, math.inf)}, "must be finite"),
    ],
)
def test_bad_bounds_are_one_line_errors(setting, bounds, message):
    cfg, _, _ = setting
    with pytest.raises(ValueError) as exc:
        make_problem(cfg, TuningFile(bounds=bounds))
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_a_spec_without_uncertainty_is_refused(no_uncertainty_text):
    from flightctl.campaigns.spec import from_text

    with pytest.raises(ValueError, match="uncertainty must be at least one sampled quantity"):
        check_spec_for_tuning(from_text(no_uncertainty_text, "nominal.toml"))


def test_a_spec_with_sampled_gains_is_refused(short_spec):
    from flightctl.campaigns.distributions import Distribution

    spec = replace(short_spec, gains=(("k2", Distribution("uniform", low=5.0, high=9.0)),))
    with pytest.raises(ValueError, match="gains.k2 must be a fixed number"):
        check_spec_for_tuning(spec)


def test_the_old_name_of_the_effort_bound_still_works_with_a_deprecation():
    from flightctl.sim.closed_loop import ClosedLoopConfig

    with pytest.warns(DeprecationWarning, match="max_rms_surface_rate_dps"):
        prob = make_problem(ClosedLoopConfig(), max_rms_rate_dps=2.5)
    assert prob.max_rms_surface_rate_dps == 2.5
    with pytest.warns(DeprecationWarning, match="max_rms_surface_rate_dps"):
        assert prob.max_rms_rate_dps == 2.5
