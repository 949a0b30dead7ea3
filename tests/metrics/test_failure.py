"""Why a run failed (``flightctl.metrics.failure``), on made-up runs: each kind apart
(divergence, envelope, tracking), the first in time is the reason, with its sign and number;
the key keeps the side ("Nz below -2 g"), not "alpha = # deg"."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from flightctl.metrics import failure as F
from flightctl.metrics import performance as P
from flightctl.model.state import X
from tests.metrics.test_performance import _states, _trajectory

RAD = np.pi / 180.0
T = np.arange(6) * 0.1
BOUNDS = F.TrackingBounds(alpha_deg=5.0, phi_deg=15.0)


def _run(phi_error_deg=None, at: int = 2, **kw):
    """Six samples of level flight; ``phi_error_deg`` from sample ``at`` on (the reference 0)."""
    traj = _trajectory(T, [0.0] * 6, [0.0] * 6, states=_states(6), **kw)
    if phi_error_deg is not None:
        x = np.array(traj.states, copy=True)
        x[at:, X.PHI] = phi_error_deg * RAD
        traj = replace(traj, states=x)
    return traj


@pytest.mark.parametrize(
    ("nz", "key", "text"),
    [
        (-2.31, "Nz below -2 g", "Nz = -2.31 g"),
        (9.40, "Nz above 9 g", "Nz = +9.40 g"),
    ],
)
def test_an_envelope_violation_keeps_its_sign(nz, key, text):
    nzs = np.ones(6)
    nzs[3] = nz
    m = P.performance(_run(), nzs)
    assert m["failed"] and m["failure_kind"] == "envelope"
    assert m["failure_key"] == key and text in m["failure"]
    assert m["failure"].startswith("left the flight envelope at t = 0.300 s")
    assert m["failure_s"] == pytest.approx(0.3) and m["tracking_ok"]


@pytest.mark.parametrize(
    ("index", "value", "key"),
    [
        (X.ALPHA, 47.0 * RAD, "alpha above 45 deg"),
        (X.ALPHA, -12.0 * RAD, "alpha below -10 deg"),
        (X.BETA, -31.0 * RAD, "|beta| above 30 deg"),
        (X.VT, 250.0, "airspeed below 300 ft/s"),
        (X.VT, 2600.0, "airspeed above 2500 ft/s"),
        (X.ALT, -5.0, "altitude at or below 0 ft"),
        (X.ALT, 46000.0, "altitude above 45000 ft"),
    ],
)
def test_every_envelope_limit_has_its_key(index, value, key):
    traj = _run()
    x = np.array(traj.states, copy=True)
    x[4, index] = value
    m = P.performance(replace(traj, states=x), np.ones(6))
    assert m["failure_kind"] == "envelope" and m["failure_key"] == key, m["failure"]


@pytest.mark.parametrize(("pdd_dps2", "key"), [(-620.0, "below -500"), (510.0, "above 500")])
def test_a_roll_acceleration_violation_keeps_its_sign(pdd_dps2, key):
    roll = np.zeros(6)
    roll[3] = pdd_dps2 * RAD
    m = P.performance(_run(), np.ones(6), roll_accel=roll)
    assert m["failure_kind"] == "envelope"
    assert m["failure_key"] == f"roll acceleration {key} deg/s^2", m["failure"]
    assert f"roll acceleration {pdd_dps2:+.0f} deg/s^2" in m["failure"]


@pytest.mark.parametrize(("error", "side"), [(-16.0, "below -15"), (17.5, "above +15")])
def test_a_tracking_failure_is_its_own_kind_with_its_sign(error, side):
    m = P.performance(_run(error), np.ones(6), tracking=BOUNDS)
    assert m["failed"] and m["failure_kind"] == "tracking" and not m["tracking_ok"]
    assert m["failure_key"] == f"phi error {side} deg"
    assert f"phi error {error:+.2f} deg beyond the bound of 15 deg" in m["failure"]
    assert m["envelope_ok"] and m["failure_s"] == pytest.approx(0.2)
    # without a bound it is no failure: the bounds are the spec's
    free = P.performance(_run(error), np.ones(6))
    assert not free["failed"] and free["tracking_ok"] and free["failure_kind"] == ""


def test_the_first_violation_in_time_is_the_reason():
    nzs = np.ones(6)
    nzs[4] = -3.0
    # tracking at 0.2 s, envelope at 0.4 s: tracking; both still recorded
    m = P.performance(_run(-16.0, at=2), nzs, tracking=BOUNDS)
    assert m["failure_kind"] == "tracking" and not m["envelope_ok"]
    assert m["envelope_violation"].startswith("at t = 0.400 s")
    # envelope at 0.4 s before tracking at 0.5 s: envelope
    m = P.performance(_run(-16.0, at=5), nzs, tracking=BOUNDS)
    assert m["failure_kind"] == "envelope" and m["failure_key"] == "Nz below -2 g"
    assert m["tracking_violation"].startswith("at t = 0.500 s")


def test_a_divergence_after_an_envelope_violation_is_not_the_reason():
    """Before: the league's failure_key preferred "diverged" to the first violation."""
    nzs = np.ones(6)
    nzs[2] = -2.5
    reason = "diverged at t = 0.600 s: alpha = 95.3 deg left the morelli envelope (-20 to 90 deg)"
    late = _run(diverged=True, diverged_at_s=0.6, reason=reason)
    m = P.performance(late, nzs)
    assert m["failure_kind"] == "envelope" and m["failure_key"] == "Nz below -2 g"
    # a divergence with nothing before it is the reason, its key with the side kept
    m = P.performance(late, np.ones(6))
    assert m["failure_kind"] == "diverged" and m["failure"] == reason
    assert m["failure_key"] == "alpha above the morelli envelope (-20 to 90 deg)"


@pytest.mark.parametrize(
    ("why", "key"),
    [
        (
            "alpha = -23.0 deg left the morelli envelope (-20 to 90 deg)",
            "alpha below the morelli envelope (-20 to 90 deg)",
        ),
        (
            "beta = 31.2 deg left the tables envelope (-30 to 30 deg)",
            "beta above the tables envelope (-30 to 30 deg)",
        ),
        ("airspeed fell to 140 ft/s (< 150)", "airspeed below 150 ft/s"),
        (
            "pitch angle -88.2 deg near +-90 deg (Assumption 4)",
            "pitch angle near -90 deg (Assumption 4)",
        ),
        (
            "g2 near-singular (ratio 1.23e-05, Assumption 6)",
            "g2 near-singular (ratio #, Assumption #)",
        ),
        ("NaN or Inf in the state or the control", "NaN or Inf in the state or the control"),
    ],
)
def test_divergence_keys_keep_the_side(why, key):
    assert F.divergence_key(f"diverged at t = 1.000 s: {why}") == key


def test_the_spec_states_the_bounds():
    from flightctl.campaigns.spec import from_text

    text = """
[campaign]
runs = 1
seed = 0
controllers = ["backstepping"]
[failure]
max_error_phi_deg = 12.5
"""
    spec = from_text(text, "c.toml")
    assert spec.tracking == F.TrackingBounds(phi_deg=12.5)
    assert from_text(spec.to_toml(), "again.toml") == spec
    with pytest.raises(ValueError, match="failure.max_error_phi_deg must be"):
        from_text(text.replace("12.5", "-1.0"), "c.toml")
    with pytest.raises(ValueError, match="failure must be a table with only the keys"):
        from_text(text + "max_error_q_deg = 1.0\n", "c.toml")
