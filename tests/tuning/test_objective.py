"""The aggregates of the training costs: mean, CVaR (Rockafellar & Uryasev) and max."""

import numpy as np
import pytest

from flightctl.tuning.objective import Objective


def _cvar_by_definition(costs, alpha):
    """min_t t + sum (J_i - t)+ / ((1 - alpha) N), minimised over t on a fine grid of the costs'
    range plus the costs themselves (the minimiser is one of them)."""
    j = np.asarray(costs, float)
    ts = np.concatenate([j, np.linspace(j.min(), j.max(), 2001)])
    vals = ts + np.maximum(j[None, :] - ts[:, None], 0).sum(axis=1) / ((1 - alpha) * j.size)
    return vals.min()


@pytest.mark.parametrize("alpha", [0.5, 0.75, 0.9, 0.95])
@pytest.mark.parametrize("n", [4, 7, 20, 64])
def test_cvar_equals_the_rockafellar_uryasev_minimum(alpha, n):
    j = np.random.default_rng(n).gamma(2.0, 1.0, n)
    obj = Objective("cvar", alpha)
    assert obj.value(j) == pytest.approx(_cvar_by_definition(j, alpha), rel=1e-12)
    w = obj.weights(j)
    assert w.min() >= 0 and w.sum() == pytest.approx(1.0)


def test_mean_and_max_and_their_weights():
    j = np.array([1.0, 4.0, 2.0, 3.0])
    assert Objective.parse("mean").value(j) == 2.5
    assert Objective.parse("max").value(j) == 4.0
    np.testing.assert_array_equal(Objective.parse("max").weights(j), [0, 1, 0, 0])
    # cvar:0.5 of 4 costs = mean of the worst two
    assert Objective.parse("cvar:0.5").value(j) == 3.5
    # cvar with a tail smaller than one sample is the max
    assert Objective.parse("cvar:0.9").value(j) == 4.0


def test_the_weights_give_the_gradient_of_the_aggregate():
    """d/dx of the aggregate of J_i(x) = a_i + b_i x at a point without ties, by differences."""
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=10), rng.normal(size=10)
    for text in ("mean", "max", "cvar:0.8", "cvar:0.65"):
        obj = Objective.parse(text)
        h = 1e-7
        fd = (obj.value(a + b * h) - obj.value(a - b * h)) / (2 * h)
        assert obj.weights(a) @ b == pytest.approx(fd, rel=1e-6), text


@pytest.mark.parametrize(
    "text", ["median", "cvar", "cvar:1", "cvar:0", "cvar:x", "cvar:-0.5", "max:0.9", ""]
)
def test_bad_objectives_are_one_line_errors(text):
    with pytest.raises(ValueError, match="objective") as exc:
        Objective.parse(text)
    assert "\n" not in str(exc.value)


def test_objective_names_round_trip():
    for text in ("mean", "max", "cvar:0.9", "cvar:0.75"):
        assert str(Objective.parse(text)) == text
