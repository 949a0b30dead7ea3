"""The third-order command filter against its closed-form step response (docs/theory/derivations.md, the command filter)."""

import numpy as np
import pytest

from flightctl.control.command_filter import CommandFilter

ROUNDING = 1e-12  # exact discretisation: only floating-point rounding separates the two


def _simulate(filt: CommandFilter, dt: float, r: np.ndarray, x0: float) -> np.ndarray:
    phi, gam = filt.discretize(dt)
    x = np.array([x0, 0.0, 0.0])
    out = [x.copy()]
    for rk in r[:-1]:
        x = phi @ x + gam[:, 0] * rk
        out.append(x.copy())
    return np.array(out)


@pytest.mark.parametrize("omega", [1.0, 3.0, 7.5])
@pytest.mark.parametrize("dt", [0.005, 0.02])
def test_step_response_matches_closed_form(omega, dt):
    filt = CommandFilter(omega_rps=omega)
    t = np.arange(0, 6.0 + dt / 2, dt)
    r = np.where(t >= 1.0 - 1e-12, 10.0, 2.0)
    x = _simulate(filt, dt, r, 2.0)
    tau = np.maximum(t - 1.0, 0.0)
    wt = omega * tau
    expected = 2.0 + 8.0 * (1.0 - np.exp(-wt) * (1.0 + wt + wt**2 / 2.0))
    # Derivatives of the closed form, written out independently of the module.
    expected_dot = 8.0 * omega * np.exp(-wt) * wt**2 / 2.0
    expected_ddot = 8.0 * omega**2 * np.exp(-wt) * (wt - wt**2 / 2.0)
    np.testing.assert_allclose(x[:, 0], expected, atol=ROUNDING * 10, err_msg="x1d")
    np.testing.assert_allclose(x[:, 1], expected_dot, atol=ROUNDING * 100, err_msg="x1d_dot")
    np.testing.assert_allclose(x[:, 2], expected_ddot, atol=ROUNDING * 1000, err_msg="x1d_ddot")
    np.testing.assert_allclose(filt.step_response(t, 2.0, 10.0, 1.0), expected, atol=1e-14)


def test_no_overshoot_and_peak_rates_of_the_paper_steps():
    # Theory note: phi 0 -> 50 deg with w = 3 gives peak phi_d_dot 40.6 deg/s, phi_d_ddot 104.
    filt = CommandFilter()
    dt = 0.001
    t = np.arange(0, 5, dt)
    x = _simulate(filt, dt, np.full(t.size, 50.0), 0.0)
    assert x[:, 0].max() <= 50.0 + 1e-9
    assert x[:, 1].max() == pytest.approx(40.6, abs=0.05)
    assert x[:, 2].max() == pytest.approx(104.0, abs=0.5)


def test_bad_parameters():
    with pytest.raises(ValueError, match="omega"):
        CommandFilter(omega_rps=0.0)
    with pytest.raises(ValueError, match="zeta"):
        CommandFilter(zeta=-1.0)
