"""The compiled open-loop RK4 run (``flightctl.sim.open_loop``) against an independent integrator
(SciPy DOP853 at tight tolerance) and against the CasADi virtual machine."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flightctl.analysis.trim import TrimCondition, trim
from flightctl.model.dynamics import F16
from flightctl.model.state import STATE_NAMES, U, X
from flightctl.sim.open_loop import open_loop_run

DT = 0.01
T_END = 5.0
# RK4 at dt = 0.01 s: global error C dt^4. Measured against DOP853 (rtol 1e-11) the largest
# error relative to each channel's scale is ~4e-9 (p); 1e-6 leaves a factor of 200 and is far
# below any physical effect (0.5 mm in position, 5e-4 ft/s in speed).
RTOL_RK4 = 1e-6
# Channel scales for the relative error: speed, angles, rates, positions, power.
SCALES = np.array([500.0, 1, 1, 1, 1, 1, 1, 1, 1, 2500.0, 2500.0, 10000.0, 100.0])
# Compiled C vs the virtual machine: the same operations, round-off only.
RTOL_COMPILED_VM = 1e-10


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("FLIGHTCTL_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
        yield _case()


def _case():
    plant = F16()
    res = trim(plant, TrimCondition(500.0, 10000.0))
    assert res.converged, res.message
    x0 = res.state.copy()
    # Disturb the trim so that short period, phugoid, roll and Dutch roll are all excited.
    x0[X.ALPHA] += math.radians(2.0)
    x0[X.BETA] += math.radians(1.0)
    x0[X.P] += 0.1
    u = res.input.copy()
    u[U.AILERON] += math.radians(0.5)
    return plant, x0, u


def test_compiled_rk4_matches_dop853(case):
    plant, x0, u = case
    steps = round(T_END / DT)
    run = open_loop_run(plant, DT, steps)
    xs = run(x0, u)
    assert xs.shape == (steps + 1, 13)
    assert np.array_equal(xs[0], x0)
    f = plant.derivative_function
    ref = solve_ivp(
        lambda t, x: np.asarray(f(x, u)).ravel(),
        (0.0, T_END),
        x0,
        method="DOP853",
        rtol=1e-11,
        atol=1e-11,
        t_eval=run.times,
    )
    assert ref.success, ref.message
    err = np.abs(xs - ref.y.T) / SCALES
    worst = err.max(axis=0)
    print("worst relative RK4 error per channel:", np.array2string(worst, precision=2))
    bad = [f"{n}: {e:.2e}" for n, e in zip(STATE_NAMES, worst, strict=True) if e > RTOL_RK4]
    assert not bad, f"RK4 vs DOP853 (relative to channel scale): {', '.join(bad)}"
    # The run did move away from the trim (the comparison is not trivial).
    assert np.ptp(xs[:, X.PHI]) > 0.05 and np.ptp(xs[:, X.ALPHA]) > 0.01


def test_compiled_equals_vm_and_input_sequence(case):
    plant, x0, u = case
    steps = 50
    compiled = open_loop_run(plant, DT, steps)
    vm = open_loop_run(plant, DT, steps, compiled=False)
    useq = np.tile(u, (steps, 1))
    useq[steps // 2 :, U.ELEVATOR] -= math.radians(1.0)  # an elevator step half way
    a, b = compiled(x0, useq), vm(x0, useq)
    scale = np.maximum(1.0, np.abs(b))
    bad = np.abs(a - b) > RTOL_COMPILED_VM * scale
    assert not bad.any(), "compiled vs VM differ in " + ", ".join(
        sorted({STATE_NAMES[j] for j in np.nonzero(bad)[1]})
    )
    # Constant input given as one vector equals the same input repeated.
    np.testing.assert_array_equal(compiled(x0, u), compiled(x0, np.tile(u, (steps, 1))))
    with pytest.raises(ValueError, match="shape"):
        compiled(x0, np.zeros((steps + 1, 4)))
