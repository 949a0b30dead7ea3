"""Sensor noise given as a spectral density: the step does not change the noise.

The expected spectrum is the definition's (white noise of density N has the one-sided power
spectral density 2 N^2 at every frequency); the measured one is SciPy's Welch estimate of the
noise the sensor model adds, drawn as the runs draw it (``draw_noise``) and passed through the
library's ``measure``.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.signal import welch

from flightctl.campaigns.sensor_spec import LEVELS, parse_sensors, sensor_levels
from flightctl.model.state import X
from flightctl.sim.sensors import (
    N_MEASURED,
    SensorLevels,
    Sensors,
    draw_noise,
    measure,
    sigma_of_density,
)
from flightctl.validation import ParameterError

DURATION_S = 200.0
"""length of the draw [s]"""
SEGMENT_S = 1.0
"""Welch segment [s]: 1-Hz bins at either step"""
BAND_HZ = (2.0, 90.0)
"""below the Nyquist frequency of both steps (100 and 500 Hz)"""


def _added_noise(levels: SensorLevels, dt: float, seed: int = 3) -> np.ndarray:
    """The noise ``measure`` adds to a zero truth over ``DURATION_S`` at step ``dt`` (16 x n):
    its gain per channel from the library's expression (linear in the standard normals, checked
    on a few samples), times the run's draw."""
    n = int(round(DURATION_S / dt))
    noise = ca.SX.sym("n", N_MEASURED)
    y, _ = measure(Sensors(), ca.DM(levels.vector()), dt, ca.DM.zeros(N_MEASURED), noise,
                   ca.SX(0, 1))  # fmt: skip
    fn = ca.Function("y", [noise], [y])
    bias = np.asarray(fn(np.zeros(N_MEASURED)), float).ravel()
    gain = np.asarray(fn(np.ones(N_MEASURED)), float).ravel() - bias
    draw = draw_noise(seed, n)
    for k in (0, n // 2, n - 1):
        y = np.asarray(fn(draw[:, k]), float).ravel() - bias
        np.testing.assert_allclose(y, gain * draw[:, k], rtol=1e-12, atol=1e-18)
    return gain[:, None] * draw


def _band_psd(signal: np.ndarray, dt: float) -> tuple[float, float]:
    """(mean one-sided PSD over ``BAND_HZ``, its relative standard error) by Welch's method."""
    nper = int(round(SEGMENT_S / dt))
    f, p = welch(signal, fs=1.0 / dt, nperseg=nper, noverlap=nper // 2, detrend=False)
    band = (f >= BAND_HZ[0]) & (f <= BAND_HZ[1])
    # a Hann-windowed, half-overlapped segment average has about 0.9 K independent estimates
    # per bin (K segments); adjacent bins of a Hann window share about half their information
    k_eff = 0.9 * (2 * signal.size // nper - 1)
    bins_eff = band.sum() / 2
    return float(np.mean(p[band])), 1.0 / math.sqrt(k_eff * bins_eff)


@pytest.mark.parametrize("channel", [X.P, X.ALPHA, X.VT], ids=["rates", "air-angles", "airspeed"])
def test_the_noise_psd_does_not_depend_on_the_step(channel):
    levels = SensorLevels()
    density = {X.P: levels.noise_rates, X.ALPHA: levels.noise_air_angles,
               X.VT: levels.noise_airspeed}[channel]  # fmt: skip
    expected = 2.0 * density**2  # one-sided PSD of white noise of (two-sided) density N
    for dt in (0.005, 0.001):
        psd, rel_se = _band_psd(_added_noise(levels, dt)[channel], dt)
        assert abs(psd / expected - 1.0) <= 4.0 * rel_se, (dt, psd / expected, rel_se)
        assert rel_se < 0.02  # the band is narrow enough to mean something


def test_a_fixed_per_sample_sigma_would_fail_the_same_check():
    """The test has the power to see the earlier convention: one sigma per sample puts 5 times
    the PSD into the band at 5 ms as at 1 ms."""
    sigma = math.radians(0.1)
    psd = []
    for dt in (0.005, 0.001):
        n = draw_noise(3, int(round(DURATION_S / dt)))[X.P]
        psd.append(_band_psd(sigma * n, dt)[0])
    assert psd[0] / psd[1] == pytest.approx(5.0, rel=0.05)


def test_at_the_5_ms_step_the_default_densities_are_the_typical_sigmas():
    """The league's typical levels were one-sigma samples at 5 ms; as densities they give those
    sigmas again at 5 ms, so the league's 5-ms runs fly the noise they flew before."""
    levels = SensorLevels()
    typical = {"rates": math.radians(0.1), "attitude": math.radians(0.05),
               "air_angles": math.radians(0.15), "airspeed": 1.0,
               "surfaces": math.radians(0.05)}  # fmt: skip
    for group, sigma in typical.items():
        got = sigma_of_density(getattr(levels, f"noise_{group}"), 0.005)
        assert got == pytest.approx(sigma, rel=1e-15), group
    # the spec's defaults are the same numbers
    spec = parse_sensors({}, "sampled")
    from_spec = sensor_levels({name: d.value for name, d in spec.levels})
    np.testing.assert_allclose(from_spec.vector(), levels.vector(), rtol=1e-15, atol=0)


@pytest.mark.parametrize(
    "old,new",
    [
        ("std_rates_dps", "noise_rates_dps_rthz"),
        ("std_air_angles_deg", "noise_air_angles_deg_rthz"),
    ],
)
def test_a_per_sample_sigma_key_is_refused_with_the_density_to_give(old, new):
    assert new in LEVELS
    with pytest.raises(ParameterError) as err:
        parse_sensors({old: 0.1}, "sampled", 0.002)
    text = str(err.value)
    assert "\n" not in text and text.startswith(f"sensors.{old} must be given as sensors.{new}")
    assert f"{new} = {0.1 * math.sqrt(0.002):.6g}" in text  # 0.1 per 2-ms sample
    with pytest.raises(ParameterError, match=r"times sqrt\(dt_s\)"):
        parse_sensors({old: {"distribution": "uniform", "low": 0.1, "high": 0.2}}, "sampled")
