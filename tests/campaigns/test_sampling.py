"""Samples follow from (seed, index) alone, and each distribution gives what it says."""

from __future__ import annotations

import numpy as np

from flightctl.campaigns import sampling
from flightctl.campaigns.spec import from_text
from flightctl.data import load
from flightctl.sim.closed_loop import nominal_plant_params
from flightctl.uncertainty.modeling_error import check_factor

NOMINAL = nominal_plant_params()


def test_a_sample_does_not_depend_on_the_batch(small_spec):
    whole = sampling.draw(small_spec, range(20), NOMINAL)
    part = sampling.draw(small_spec, [13, 4], NOMINAL)
    for name, values in part.items():
        np.testing.assert_array_equal(values, whole[name][[13, 4]], err_msg=name)


def test_adding_a_quantity_leaves_the_others_alone(small_text):
    a = from_text(small_text)
    b = from_text(
        small_text.replace(
            "[uncertainty]\n",
            '[uncertainty]\nq0_dps = { distribution = "uniform", low = -1.0, high = 1.0 }\n',
        )
    )
    da, db = sampling.draw(a, range(10), NOMINAL), sampling.draw(b, range(10), NOMINAL)
    assert np.ptp(db["q0_dps"]) > 0 and np.all(da["q0_dps"] == 0)
    for name in da:
        if name != "q0_dps":
            np.testing.assert_array_equal(da[name], db[name], err_msg=name)


def test_seed_changes_samples(small_text):
    a = from_text(small_text)
    b = from_text(small_text.replace("seed = 7", "seed = 8"))
    assert not np.array_equal(
        sampling.draw(a, range(5), NOMINAL)["factor_Cm"],
        sampling.draw(b, range(5), NOMINAL)["factor_Cm"],
    )


def test_factors_admissible_and_in_range(small_spec):
    cols = sampling.draw(small_spec, range(300), NOMINAL)
    for name in ("Cl", "Cm", "Cmde", "Cndr", "Cnda"):
        v = cols[f"factor_{name}"]
        for x in v:
            check_factor(name, float(x))
        # |e_j| <= scale * Table 1 value, the value read from the paper's data file.
        table1 = load("lee_kim_2001_table1")["average_error_percent"][name] / 100.0
        mag = small_spec.factors.default.scale * table1
        assert np.all(np.abs(v) <= mag + 1e-15)
    assert np.any(cols["factor_Cl"] < 0)  # random sign where admissible
    assert np.all(cols["factor_Cm"] >= 0)  # -0.8 * 2.07 would flip Cm: sign kept +1


def test_truncated_normal_stays_within_clip(small_spec):
    cols = sampling.draw(small_spec, range(500), NOMINAL)
    rel = cols["mass_slug"] / NOMINAL[0] - 1
    assert np.all(np.abs(rel) <= 3 * 0.03 + 1e-12)
    assert 0.02 < np.std(rel) < 0.04
    loss = 1 - cols["elevator_effectiveness"]
    assert loss.min() >= 0 and loss.max() <= 0.3


def test_uniforms_are_default_rng_of_seed_and_index():
    u = sampling.uniforms(11, [3])
    np.testing.assert_array_equal(u[0], np.random.default_rng([11, 3]).random(sampling.N_SLOTS))
