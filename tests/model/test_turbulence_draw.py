"""The fast draw of the gusts (``draw_gusts``: first-order recursions in triangular coordinates)
against the definition of the draw written out here as the plain state recursion.

The draw is defined by the exactly discretised blocks of the unit-intensity field (``phi``,
``noise``, ``c``, ``stationary`` of ``_discretised``: their statistics are tested against
MIL-F-8785C in test_turbulence.py), the standard normals of (seed, sample,
``TURBULENCE_STREAM``), the stationary start first and then step-major, and each output row
times its intensity. The reference below runs x_{k+1} = phi x_k + noise n_k, y_k = c x_k step by
step, and each channel's scale is its stationary standard deviation from the discrete Lyapunov
equation (SciPy), so that a channel's error is measured against its own size (the rates are
a thousandth of the velocities).
"""

from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import block_diag, solve_discrete_lyapunov

from flightctl.model import turbulence as T
from flightctl.model.turbulence import Turbulence, TurbulenceField, draw_gusts, field_at

B_FT = 30.0
TOL = 1e-12
"""largest error of the draw, relative to each channel's standard deviation"""

# u_g ~ sigma_u; v_g and r_g ~ sigma_v; w_g, q_g and p_g ~ sigma_w (MIL-F-8785C's filters)
SIGMA_INDEX = {"u_fps": 0, "v_fps": 1, "w_fps": 2, "p_rps": 2, "q_rps": 2, "r_rps": 1}


def plain_draw(field: TurbulenceField, dt: float, steps: int, seed: int, sample: int = 0):
    """(gusts (6, steps), each channel's stationary standard deviation (6,))."""
    blocks = T._discretised(replace(field, sigma_fps=(1.0, 1.0, 1.0)), dt)
    phi = block_diag(*(b.phi for b in blocks))
    noise = block_diag(*(b.noise for b in blocks))
    stationary = block_diag(*(b.stationary for b in blocks))
    c = np.zeros((6, phi.shape[0]))
    first = 0
    for b in blocks:
        n = b.phi.shape[0]
        c[list(b.outputs), first : first + n] = b.c
        first += n
    rng = np.random.default_rng([seed, sample, T.TURBULENCE_STREAM])
    start = rng.standard_normal(phi.shape[0])
    normals = rng.standard_normal((steps, phi.shape[0]))
    x = stationary @ start
    states = np.empty((steps, phi.shape[0]))
    for k in range(steps):
        states[k] = x
        x = phi @ x + noise @ normals[k]
    sigma = np.array([field.sigma_fps[SIGMA_INDEX[name]] for name in T.GUST_CHANNELS])
    cov = solve_discrete_lyapunov(phi, noise @ noise.T)
    return sigma[:, None] * (c @ states.T), sigma * np.sqrt(np.diag(c @ cov @ c.T))


CASES = [
    # (turbulence, altitude [ft], airspeed [ft/s], step [s], steps, seed, sample)
    # above 2000 ft: equal scale lengths, the u, v and w poles one (the v and w blocks'
    # double pole is split by rounding into a complex pair the triangular form must undo)
    (Turbulence("moderate"), 10000.0, 500.0, 0.005, 12000, 1, 0),
    (Turbulence("severe", 0.7), 20000.0, 900.0, 0.001, 30000, 7, 3),
    # low altitude: unequal scale lengths and intensities
    (Turbulence("light"), 300.0, 300.0, 0.005, 12000, 2, 5),
    (Turbulence("moderate"), 1500.0, 400.0, 0.02, 6000, 11, 1),
    # slow flight at 1000 ft: the split pair's large entry lies below the diagonal (swapped)
    (Turbulence("moderate"), 1000.0, 100.0, 0.01, 6000, 8, 4),
    (Turbulence("moderate", form="von-karman"), 10000.0, 500.0, 0.005, 12000, 3, 0),
    (Turbulence("severe", form="von-karman"), 800.0, 350.0, 0.001, 30000, 4, 2),
    (Turbulence("light", form="von-karman"), 1500.0, 700.0, 0.04, 4000, 5, 9),
]


@pytest.mark.parametrize("turbulence, altitude, speed, dt, steps, seed, sample", CASES)
def test_the_draw_is_the_state_recursion_of_its_stream(
    turbulence, altitude, speed, dt, steps, seed, sample
):
    field = field_at(turbulence, altitude, speed, B_FT)
    want, std = plain_draw(field, dt, steps, seed, sample)
    got = draw_gusts(field, dt, steps, seed, sample)
    assert got.shape == (6, steps) and got.dtype == np.float64
    err = np.max(np.abs(got - want), axis=1) / std
    assert np.all(err < TOL), dict(zip(T.GUST_CHANNELS, err))


def test_the_first_samples_of_a_draw_are_those_of_a_longer_one_within_rounding():
    field = field_at(Turbulence("moderate"), 10000.0, 500.0, B_FT)
    want, std = plain_draw(field, 0.005, 3, seed=6, sample=2)
    for steps in (1, 2, 3):
        got = draw_gusts(field, 0.005, steps, seed=6, sample=2)
        assert np.all(np.abs(got - want[:, :steps]).max(axis=1) < TOL * std)
    assert draw_gusts(field, 0.005, 0, seed=6).shape == (6, 0)
    with pytest.raises(ValueError, match="steps = -1 must be >= 0"):
        draw_gusts(field, 0.005, -1, seed=6)


def test_the_triangular_form_undoes_a_double_pole_split_by_rounding():
    """A double eigenvalue (a Jordan block, rotated) comes out of the real Schur form as a
    2 x 2 block; the form drops its rounding-sized entry and stays similar to the matrix."""
    rot = np.linalg.qr(np.random.default_rng(0).standard_normal((3, 3)))[0]
    m = rot @ np.array([[-1e-3, 1e-2, 3e-3], [0.0, -1e-3, 2e-3], [0.0, 0.0, -0.08]]) @ rot.T
    s, q = T._triangular(m)
    assert not np.any(np.tril(s, -1))
    np.testing.assert_allclose(q @ q.T, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(q @ s @ q.T, m, rtol=0, atol=1e-16)
    np.testing.assert_allclose(np.sort(np.diag(s)), [-0.08, -1e-3, -1e-3], rtol=1e-6)
    # an oscillating pair is no forming filter's: refused, not made triangular by force
    with pytest.raises(ValueError, match="complex eigenvalue pair"):
        T._triangular(np.array([[0.0, 1.0], [-1.0, 0.0]]))
