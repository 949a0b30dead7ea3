"""The DAVE-ML aerodynamics in the flat-Earth machinery: trim, linearisation, the affine split
and a controller work on it as on the built-in models."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightctl.analysis.affine import recompose, split_terms
from flightctl.analysis.linearize import linearize
from flightctl.analysis.trim import TrimCondition, trim
from flightctl.model.aero.daveml import DaveMLAero
from flightctl.model.aero.tables import TableAero
from flightctl.model.atmosphere import StevensLewisADC
from flightctl.model.dynamics import F16
from flightctl.model.params import f16_params
from flightctl.model.state import U, X
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import paper_scenario
from flightctl.sim.simulate import simulate

# Stevens & Lewis Table 3.6-3: the nominal trim at 502 ft/s, sea level, xcg 0.35
SL_ALPHA_RAD, SL_THROTTLE, SL_ELEVATOR_DEG = 0.03691, 0.1385, -0.7588
ABS_PRINTED = (5e-6, 5e-5, 5e-5)
"""half a unit of the last printed digit"""


def _plants():
    params = f16_params(0.35)
    return (
        F16(aero=DaveMLAero(), atmosphere=StevensLewisADC(), params=params),
        F16(aero=TableAero("eam"), atmosphere=StevensLewisADC(), params=params),
    )


def test_the_daveml_f16_trims_to_stevens_and_lewis_table_3_6_3():
    dml, _ = _plants()
    res = trim(dml, TrimCondition(speed_fps=502.0, altitude_ft=0.0))
    assert res.converged, res.message
    assert res.state[X.ALPHA] == pytest.approx(SL_ALPHA_RAD, abs=ABS_PRINTED[0])
    assert res.input[U.THROTTLE] == pytest.approx(SL_THROTTLE, abs=ABS_PRINTED[1])
    assert math.degrees(res.input[U.ELEVATOR]) == pytest.approx(SL_ELEVATOR_DEG, abs=ABS_PRINTED[2])


def test_linearisation_of_the_daveml_f16_equals_the_tables():
    """Inside the data, at zero sideslip (where the two CZ beta scales agree to first order),
    the XML tables and the JSON tables linearise alike."""
    dml, eam = _plants()
    res = trim(eam, TrimCondition(speed_fps=600.0, altitude_ft=10000.0))
    a = linearize(dml, res.state, res.input)
    b = linearize(eam, res.state, res.input)
    assert np.allclose(a.a, b.a, rtol=1e-9, atol=1e-12)
    assert np.allclose(a.b, b.b, rtol=1e-9, atol=1e-12)


def test_the_affine_split_recomposes_the_daveml_plant():
    dml, _ = _plants()
    rng = np.random.default_rng(4)
    for _ in range(5):
        x = np.array([rng.uniform(300, 800), rng.uniform(-0.1, 0.6), rng.uniform(-0.3, 0.3),
                      rng.uniform(-1, 1), rng.uniform(-0.6, 0.6), 0.3, *rng.uniform(-0.5, 0.5, 3),
                      0.0, 0.0, rng.uniform(1000, 30000), rng.uniform(10, 90)])  # fmt: skip
        u = np.array([0.5, 0.0, rng.uniform(-0.3, 0.3), rng.uniform(-0.4, 0.4)])
        thrust = float(dml.thrust(x))
        sp = split_terms(dml, x, thrust)
        x1_dot, x2_dot, _ = recompose(sp, x, u[1:])
        xdot = np.asarray(dml.derivative_function(x, u), dtype=float).ravel()
        assert np.asarray(x1_dot, dtype=float).ravel()[:2] == pytest.approx(
            xdot[[X.ALPHA, X.BETA]], rel=1e-9, abs=1e-12
        )
        assert np.asarray(x2_dot, dtype=float).ravel() == pytest.approx(
            xdot[[X.P, X.Q, X.R]], rel=1e-9, abs=1e-12
        )


def test_backstepping_flies_the_daveml_f16_with_its_own_model():
    cfg = ClosedLoopConfig(plant_aero=DaveMLAero(), model_aero=DaveMLAero())
    traj = simulate(cfg, paper_scenario(), duration_s=3.0, compiled=False)
    assert not traj.diverged, traj.reason
    assert np.degrees(np.abs(traj.tracking_error[-1])).max() < 0.3
