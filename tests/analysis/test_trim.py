"""Tests of the steady-flight trim (``flightctl.analysis.trim``): the paper's trim, S&L Table 3.6-3,
residuals and physics of every kind of trim, and honest failures."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from flightctl.analysis.trim import RESIDUAL_TOL, TrimCondition, trim
from flightctl.model.aero.morelli import component
from flightctl.model.aero.tables import TableAero
from flightctl.model.atmosphere import StevensLewisADC
from flightctl.model.dynamics import F16
from flightctl.model.params import f16_params
from flightctl.model.state import STATE_NAMES, U, X

_CASES = json.loads(
    (Path(__file__).resolve().parents[1] / "data" / "verification_cases.json").read_text(
        encoding="utf-8"
    )
)
NOMINAL = _CASES["b_published_trim_nominal"]["case"]

# The paper quotes alpha_trim = 2.659 deg; the issue asks for agreement within 0.002 deg.
PAPER_ALPHA_DEG = 2.659
TOL_PAPER_ALPHA_DEG = 0.002
# theory.md Sec. 7: "de = -1.71 to -1.72 deg".
PAPER_ELEVATOR_RANGE_DEG = (-1.72, -1.71)
# theory.md Sec. 7 quotes T ~ 1459 lbf without a source or derivation. This plant needs
# 1475.8 lbf (+1.15 %), a value fixed by the Morelli drag alone (thrust required = m g sin(theta)
# - qbar S Cx, checked exactly below). The 2 % bound records that discrepancy; it is not a
# claim that 1459 is reproduced.
THEORY_THRUST_LBF = 1459.0
REL_THEORY_THRUST = 0.02
# Thrust balance computed from Morelli's polynomials directly: the same arithmetic in another
# order, so agreement to round-off of O(1e-12) relative (plus the trim residual, < 1e-8).
REL_BALANCE = 1e-9
# Table 3.6-3 prints alpha, theta to 4 significant digits (0.03691 rad), throttle 0.1385 and
# elevator -0.7588 deg: half a unit in the last printed digit.
ABS_NOMINAL_RAD = 5e-6
ABS_NOMINAL_THROTTLE = 5e-5
ABS_NOMINAL_ELEVATOR_DEG = 5e-5
# The book prints beta, aileron, rudder as solver noise (-4e-9 rad, -1.2e-7 deg, 6.2e-7 deg):
# they are zero by symmetry; anything below 1e-6 matches the print.
ABS_NOMINAL_ZERO = 1e-6
# Kinematic identities at a trim hold to the residual tolerance.
ABS_KINEMATIC = 1e-10

TRIMMED_EQUATIONS = (X.VT, X.ALPHA, X.BETA, X.P, X.Q, X.R)


@pytest.fixture(scope="module")
def paper():
    plant = F16()  # Morelli aero, US-1976, xcg 0.35: the paper's configuration
    return plant, trim(plant, TrimCondition(speed_fps=500.0, altitude_ft=10000.0))


def test_paper_trim_alpha(paper):
    _, res = paper
    assert res.converged, res.message
    alpha_deg = math.degrees(res.state[X.ALPHA])
    assert alpha_deg == pytest.approx(PAPER_ALPHA_DEG, abs=TOL_PAPER_ALPHA_DEG), "alpha"
    # Level flight: theta = alpha.
    assert res.state[X.THETA] == pytest.approx(res.state[X.ALPHA], abs=ABS_KINEMATIC), "theta"


def test_paper_trim_elevator(paper):
    _, res = paper
    de = math.degrees(res.input[U.ELEVATOR])
    lo, hi = PAPER_ELEVATOR_RANGE_DEG
    assert lo <= de <= hi, f"elevator {de:.4f} deg outside {PAPER_ELEVATOR_RANGE_DEG}"


def test_paper_trim_thrust(paper):
    plant, res = paper
    thrust = float(plant.thrust(res.state))
    # Independent balance along body x in level, non-rotating flight: T = m g sin(theta) - qS Cx.
    p = plant.params
    alpha, de = res.state[X.ALPHA], res.input[U.ELEVATOR]
    cx = component("Cx0", alpha=alpha, de=de)
    qbar = float(plant.air_data(res.state[X.VT], res.state[X.ALT]).qbar)
    required = p.mass_slug * p.g_ft_s2 * math.sin(res.state[X.THETA]) - qbar * p.s_ft2 * cx
    assert thrust == pytest.approx(required, rel=REL_BALANCE), "thrust vs x-force balance"
    assert thrust == pytest.approx(THEORY_THRUST_LBF, rel=REL_THEORY_THRUST), "thrust vs theory"


def test_table_3_6_3_nominal_trim():
    plant = F16(aero=TableAero(), atmosphere=StevensLewisADC(), params=f16_params(NOMINAL["xcg"]))
    res = trim(plant, TrimCondition(speed_fps=502.0, altitude_ft=0.0))
    assert res.converged, res.message
    got = {
        "alpha_rad": res.state[X.ALPHA],
        "theta_rad": res.state[X.THETA],
        "beta_rad": res.state[X.BETA],
        "throttle": res.input[U.THROTTLE],
        "elevator_deg": math.degrees(res.input[U.ELEVATOR]),
        "aileron_deg": math.degrees(res.input[U.AILERON]),
        "rudder_deg": math.degrees(res.input[U.RUDDER]),
    }
    tol = {
        "alpha_rad": ABS_NOMINAL_RAD,
        "theta_rad": ABS_NOMINAL_RAD,
        "throttle": ABS_NOMINAL_THROTTLE,
        "elevator_deg": ABS_NOMINAL_ELEVATOR_DEG,
        "beta_rad": ABS_NOMINAL_ZERO,
        "aileron_deg": ABS_NOMINAL_ZERO,
        "rudder_deg": ABS_NOMINAL_ZERO,
    }
    bad = [
        f"{k}: got {got[k]:.7g}, Table 3.6-3 {NOMINAL[k]:.7g}"
        for k in tol
        if abs(got[k] - NOMINAL[k]) > tol[k]
    ]
    assert not bad, "; ".join(bad)


CONDITIONS = {
    "level": TrimCondition(500.0, 10000.0),
    "climb": TrimCondition(500.0, 10000.0, climb_rad=math.radians(5.0)),
    "turn": TrimCondition(500.0, 10000.0, turn_rate_rps=0.1),
    "pull-up": TrimCondition(500.0, 10000.0, pull_up_rate_rps=0.1),
    "tables-turn": TrimCondition(502.0, 0.0, turn_rate_rps=0.3),
}


def _plant(name: str) -> F16:
    return F16(aero=TableAero()) if name.startswith("tables") else F16()


@pytest.fixture(scope="module")
def trims():
    return {name: (_plant(name), trim(_plant(name), cond)) for name, cond in CONDITIONS.items()}


@pytest.mark.parametrize("name", sorted(CONDITIONS))
def test_residual_below_tolerance(trims, name):
    _, res = trims[name]
    assert res.converged, f"{name}: {res.message}"
    assert res.residual < 1e-8, f"{name}: residual {res.residual:.3g}"
    assert res.residual == max(abs(v) for v in res.residuals.values())
    assert res.message == "" and res.at_bounds == ()


@pytest.mark.parametrize("name", sorted(CONDITIONS))
def test_derivative_at_trim_is_zero(trims, name):
    """Re-evaluate the plant at the returned trim: the trimmed rates are zero (physics)."""
    plant, res = trims[name]
    xdot = plant.derivative(res.state, res.input)
    bad = [
        f"{STATE_NAMES[i]}_dot = {xdot[i]:.3g}" for i in TRIMMED_EQUATIONS if abs(xdot[i]) > 1e-8
    ]
    assert not bad, f"{name}: not in equilibrium: {', '.join(bad)}"
    cond = CONDITIONS[name]
    climb_rate = cond.speed_fps * math.sin(cond.climb_rad)
    assert xdot[X.ALT] == pytest.approx(climb_rate, abs=1e-6), f"{name}: alt_dot"
    # Power settles where the throttle commands it.
    assert xdot[X.POWER] == pytest.approx(0.0, abs=1e-9), f"{name}: power_dot"


@pytest.mark.parametrize("name", ["turn", "tables-turn"])
def test_turn_kinematics(trims, name):
    plant, res = trims[name]
    xdot = plant.derivative(res.state, res.input)
    w = CONDITIONS[name].turn_rate_rps
    assert xdot[X.PSI] == pytest.approx(w, abs=ABS_KINEMATIC), f"{name}: psi_dot"
    assert xdot[X.PHI] == pytest.approx(0.0, abs=ABS_KINEMATIC), f"{name}: phi_dot"
    assert xdot[X.THETA] == pytest.approx(0.0, abs=ABS_KINEMATIC), f"{name}: theta_dot"
    # Banked to the right for a right turn, roughly at the coordinated angle atan(w V / g).
    phi_coord = math.atan(w * CONDITIONS[name].speed_fps / plant.params.g_ft_s2)
    assert res.state[X.PHI] == pytest.approx(phi_coord, abs=math.radians(3.0)), f"{name}: phi"


def test_pull_up_kinematics(trims):
    plant, res = trims["pull-up"]
    xdot = plant.derivative(res.state, res.input)
    q = CONDITIONS["pull-up"].pull_up_rate_rps
    assert xdot[X.THETA] == pytest.approx(q, abs=ABS_KINEMATIC), "theta_dot"
    assert xdot[X.PHI] == pytest.approx(0.0, abs=ABS_KINEMATIC), "phi_dot"
    assert xdot[X.PSI] == pytest.approx(0.0, abs=ABS_KINEMATIC), "psi_dot"


def test_climb_attitude(trims):
    _, res = trims["climb"]
    # Wings level, no sideslip: theta = alpha + gamma.
    gamma = CONDITIONS["climb"].climb_rad
    assert res.state[X.THETA] == pytest.approx(res.state[X.ALPHA] + gamma, abs=ABS_KINEMATIC)


@pytest.mark.parametrize(
    "cond",
    [TrimCondition(120.0, 10000.0), TrimCondition(500.0, 10000.0, turn_rate_rps=1.0)],
    ids=["too-slow", "turn-too-tight"],
)
def test_impossible_trim_fails_honestly(cond):
    res = trim(F16(), cond)
    assert not res.converged, "an impossible trim claims convergence"
    assert res.residual >= RESIDUAL_TOL
    assert res.message.startswith("trim failed: equations not satisfied:"), res.message
    named = [n for n in res.residuals if n in res.message]
    assert named, f"the message names no equation: {res.message}"
    for n in named:
        assert abs(res.residuals[n]) >= RESIDUAL_TOL, f"{n} named but satisfied"
    for n in res.at_bounds:
        assert n in res.message


def test_invalid_conditions_raise():
    with pytest.raises(ValueError, match="speed"):
        TrimCondition(-1.0, 0.0)
    with pytest.raises(ValueError, match="at most one"):
        TrimCondition(500.0, 0.0, climb_rad=0.1, turn_rate_rps=0.1)
    with pytest.raises(ValueError, match="altitude"):
        trim(F16(), TrimCondition(500.0, -10.0))
