"""Dryden turbulence against MIL-F-8785C: spectra (Welch), variances, correlations, levels.

The reference spectra and correlation functions below are written from the standard's formulas
(MIL-F-8785C 3.7.2), not taken from the module under test; the estimates' confidence bands
come from the chi-square distribution of Welch's averaged periodogram.
"""

import math

import numpy as np
import pytest
from scipy import signal, stats

from flightctl.data import load
from flightctl.model import turbulence as T
from flightctl.model.turbulence import Turbulence, TurbulenceField, draw_gusts, field_at

B_FT = 30.0
FIELD = TurbulenceField((9.4, 7.0, 5.0), (1750.0, 1200.0, 900.0), 500.0, B_FT)
"""unequal intensities and scale lengths, so that a swapped axis is seen"""


def dryden_psd(f: TurbulenceField, omega):
    """MIL-F-8785C Dryden spectra, one-sided over omega [rad/s] (integral = variance)."""
    v, b = f.speed_fps, f.wingspan_ft
    (su, sv, sw), (lu, lv, lw) = f.sigma_fps, f.length_ft
    w = np.asarray(omega, dtype=float)
    pu = su**2 * 2 * lu / (math.pi * v) / (1 + (lu * w / v) ** 2)
    pv = sv**2 * lv / (math.pi * v) * (1 + 3 * (lv * w / v) ** 2) / (1 + (lv * w / v) ** 2) ** 2
    pw = sw**2 * lw / (math.pi * v) * (1 + 3 * (lw * w / v) ** 2) / (1 + (lw * w / v) ** 2) ** 2
    pp = (
        sw**2
        / (v * lw)
        * 0.8
        * (math.pi * lw / (4 * b)) ** (1 / 3)
        / (1 + (4 * b * w / (math.pi * v)) ** 2)
    )
    pq = (w / v) ** 2 / (1 + (4 * b * w / (math.pi * v)) ** 2) * pw
    pr = (w / v) ** 2 / (1 + (3 * b * w / (math.pi * v)) ** 2) * pv
    return np.array([pu, pv, pw, pp, pq, pr])


def sampled_psd_hz(f: TurbulenceField, freq_hz, fs_hz, folds: int = 400):
    """The one-sided PSD per Hz of the process sampled at fs: the spectrum folded (aliased)."""
    total = np.zeros((6, len(freq_hz)))
    for k in range(-folds, folds + 1):
        total += dryden_psd(f, 2 * math.pi * np.abs(np.asarray(freq_hz) + k * fs_hz))
    return 2 * math.pi * total  # per Hz (d omega = 2 pi df), one-sided: both folds summed


def test_welch_spectrum_lies_in_the_chi_square_band_of_the_dryden_spectrum():
    dt, nperseg, segments = 0.02, 2048, 400
    g = draw_gusts(FIELD, dt, nperseg * segments, seed=11)
    f, pxx = signal.welch(
        g, fs=1 / dt, window="hann", nperseg=nperseg, noverlap=0, detrend=False, axis=1
    )
    # the lowest bin is left out: there the Hann window's leakage biases the rates' spectra,
    # which grow as omega^2 from zero (a factor 100 across the bin)
    keep = (f >= 2 * f[1]) & (f < 0.5 / dt)
    ratio = pxx[:, keep] / sampled_psd_hz(FIELD, f[keep], 1 / dt)
    # each bin: chi-square with 2K degrees of freedom over 2K; Bonferroni over bins and channels
    dof = 2 * segments
    alpha = 0.01 / ratio.size
    lo, hi = stats.chi2.ppf([alpha / 2, 1 - alpha / 2], dof) / dof
    for name, r in zip(T.GUST_CHANNELS, ratio):
        bad = np.flatnonzero((r < lo) | (r > hi))
        assert not bad.size, (
            f"{name}: {bad.size} bins outside [{lo:.3f}, {hi:.3f}], e.g. f = {f[keep][bad[0]]:.3f} Hz ratio {r[bad[0]]:.3f}"
        )
        # and no bias on average (the mean of many bins: within 3 % for a factor error)
        assert abs(np.mean(r) - 1) < 0.03, f"{name}: mean ratio {np.mean(r):.4f}"


def von_karman_psd(f: TurbulenceField, omega):
    """MIL-F-8785C von Karman velocity spectra (u, v, w), one-sided over omega [rad/s]."""
    v = f.speed_fps
    w = np.asarray(omega, dtype=float)
    out = []
    for i, (sigma, length) in enumerate(zip(f.sigma_fps, f.length_ft)):
        x = (1.339 * length * w / v) ** 2
        if i == 0:
            out.append(sigma**2 * 2 * length / (math.pi * v) / (1 + x) ** (5 / 6))
        else:
            out.append(sigma**2 * length / (math.pi * v) * (1 + 8 / 3 * x) / (1 + x) ** (11 / 6))
    return np.array(out)


VK_FIELD = TurbulenceField(FIELD.sigma_fps, (2500.0, 1200.0, 900.0), 500.0, B_FT, "von-karman")


def _filters_psd(f: TurbulenceField, omega) -> np.ndarray:
    """|H(j omega)|^2 / pi of the module's forming filters, one row per gust channel."""
    out = np.zeros((6, len(omega)))
    for num, den, rows in T._transfer_functions(f):
        for row, n in zip(rows, num):
            _, h = signal.freqs(n, den, worN=omega)
            out[row] = np.abs(h) ** 2 / math.pi
    return out


def test_the_von_karman_filters_approximate_the_standards_spectra():
    """The rational approximation against the exact (irrational) von Karman spectra: within
    0.25 dB up to omega L / V = 10, and most of the variance."""
    v = VK_FIELD.speed_fps
    for row, length in enumerate(VK_FIELD.length_ft):
        omega = np.logspace(-3, 1, 400) * v / length
        db = 10 * np.log10(
            _filters_psd(VK_FIELD, omega)[row] / von_karman_psd(VK_FIELD, omega)[row]
        )
        assert np.max(np.abs(db)) < 0.25, (row, np.max(np.abs(db)))
        wide = np.linspace(0, 2000, 2_000_001) * v / length
        var = np.trapezoid(_filters_psd(VK_FIELD, wide)[row], wide)
        assert 0.95 < var / VK_FIELD.sigma_fps[row] ** 2 < 0.98, (row, var)
    # the rotary gusts are MIL-F-8785C's filters of the von Karman w and v; p_g is the same
    omega = np.logspace(-2, 2, 50)
    vk, dr = _filters_psd(VK_FIELD, omega), dryden_psd(VK_FIELD, omega)
    np.testing.assert_allclose(vk[3], dr[3], rtol=1e-12)
    rot = (omega / v) ** 2 / (1 + (np.array([[4.0], [3.0]]) * B_FT * omega / (math.pi * v)) ** 2)
    np.testing.assert_allclose(vk[4:], rot * vk[[2, 1]], rtol=1e-9)


def test_a_von_karman_draw_has_the_spectrum_of_its_filters():
    dt, nperseg, segments = 0.02, 2048, 300
    g = draw_gusts(VK_FIELD, dt, nperseg * segments, seed=12)
    f, pxx = signal.welch(
        g, fs=1 / dt, window="hann", nperseg=nperseg, noverlap=0, detrend=False, axis=1
    )
    keep = (f >= 2 * f[1]) & (f < 0.5 / dt)
    want = np.zeros((6, keep.sum()))
    for k in range(-400, 401):
        want += _filters_psd(VK_FIELD, 2 * math.pi * np.abs(f[keep] + k / dt))
    ratio = pxx[:, keep] / (2 * math.pi * want)
    dof = 2 * segments
    lo, hi = stats.chi2.ppf([0.005 / ratio.size, 1 - 0.005 / ratio.size], dof) / dof
    assert np.all((ratio > lo) & (ratio < hi)), [(r.min(), r.max()) for r in ratio]
    assert np.all(np.abs(ratio.mean(axis=1) - 1) < 0.03)
    # the standard's von Karman scale length above 2000 ft, and the draw's variance
    assert field_at(Turbulence(form="von-karman"), 10000.0, 500.0, B_FT).length_ft == (2500.0,) * 3
    assert field_at(Turbulence(form="dryden"), 10000.0, 500.0, B_FT).length_ft == (1750.0,) * 3


def _autocorr(x: np.ndarray, lags: np.ndarray) -> np.ndarray:
    x = x - x.mean()
    n = x.size
    spec = np.fft.rfft(x, 2 * n)
    acf = np.fft.irfft(spec * np.conj(spec))[:n] / np.arange(n, 0, -1)
    return acf[lags] / acf[0]


@pytest.mark.parametrize("dt", [0.005, 0.04])
def test_variances_and_correlations_are_the_standards_at_any_step(dt):
    """Exact sampling: the same variance and correlation function whatever the step."""
    n = int(round(4000.0 / dt))
    g = draw_gusts(FIELD, dt, n, seed=5)
    v = FIELD.speed_fps
    (su, sv, sw), (lu, lv, lw) = FIELD.sigma_fps, FIELD.length_ft
    # the correlation functions of the Dryden forms (MIL-F-8785C; frozen field at V)
    tau = np.array([0.5, 1.0, 2.0, 4.0])
    lags = np.round(tau / dt).astype(int)
    want = {
        "u_fps": np.exp(-v * tau / lu),
        "v_fps": (1 - v * tau / (2 * lv)) * np.exp(-v * tau / lv),
        "w_fps": (1 - v * tau / (2 * lw)) * np.exp(-v * tau / lw),
    }
    for row, (name, sigma, length) in enumerate(zip(want, (su, sv, sw), (lu, lv, lw))):
        x = g[row]
        # the standard error of a variance estimate of a correlated Gaussian sequence
        rho = np.exp(-v * dt * np.arange(int(20 * length / (v * dt))) / length)
        se_var = sigma**2 * math.sqrt(2 * (2 * np.sum(rho**2) - 1) / n)
        assert abs(x.var() - sigma**2) < 5 * se_var, f"{name}: var {x.var():.3f} vs {sigma**2:.3f}"
        got = _autocorr(x, lags)
        # Bartlett: the standard error of a correlation estimate is about sqrt(2 T_int / T)
        se_rho = math.sqrt(2 * (length / v) / (n * dt)) * 2
        assert np.all(np.abs(got - want[name]) < 5 * se_rho), f"{name}: {got} vs {want[name]}"


def test_correlation_lengths_are_the_scale_lengths():
    """L fitted to the estimated correlation functions of a long draw (20,000 s)."""
    from scipy.optimize import curve_fit

    dt = 0.05
    g = draw_gusts(FIELD, dt, int(20000 / dt), seed=21)
    v = FIELD.speed_fps
    forms = {
        0: lambda tau, length: np.exp(-v * tau / length),
        1: lambda tau, length: (1 - v * tau / (2 * length)) * np.exp(-v * tau / length),
        2: lambda tau, length: (1 - v * tau / (2 * length)) * np.exp(-v * tau / length),
    }
    for row, form in forms.items():
        want = FIELD.length_ft[row]
        lags = np.arange(int(2 * want / (v * dt)))
        (got,), _ = curve_fit(form, lags * dt, _autocorr(g[row], lags), p0=[1000.0])
        assert abs(got / want - 1) < 0.1, (
            f"{T.GUST_CHANNELS[row]}: L = {got:.0f} ft, want {want:.0f}"
        )


def test_the_draw_is_stationary_from_its_first_sample():
    """The filters start from their stationary distribution: at t = 0 the variance is sigma^2."""
    first = np.array([draw_gusts(FIELD, 0.01, 1, seed=7, sample=i)[:, 0] for i in range(3000)])
    var = first.var(axis=0)
    want = np.trapezoid(
        dryden_psd(FIELD, np.linspace(0, 2000, 400001)), np.linspace(0, 2000, 400001), axis=1
    )
    assert np.all(np.abs(var / want - 1) < 4 * math.sqrt(2 / 3000)), (var, want)


def test_the_fast_filters_equal_the_state_recursion():
    """``lfilter`` over the discretised blocks equals x' = Phi x + S n, y = C x, step by step."""
    rng = np.random.default_rng([3, 0, T.TURBULENCE_STREAM])
    start, noise = rng.standard_normal(T.N_NOISES), rng.standard_normal((500, T.N_NOISES)).T
    want = np.zeros((6, 500))
    col = 0
    for blk in T._discretised(FIELD, 0.005):
        n = blk.phi.shape[0]
        x = blk.stationary @ start[col : col + n]
        for k in range(500):
            want[list(blk.outputs), k] = blk.c @ x
            x = blk.phi @ x + blk.noise @ noise[col : col + n, k]
        col += n
    got = draw_gusts(FIELD, 0.005, 500, seed=3)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9 * np.abs(want).max())


def test_the_same_seed_draws_the_same_air_and_a_longer_run_only_extends_it():
    a = draw_gusts(FIELD, 0.005, 300, seed=9, sample=4)
    np.testing.assert_array_equal(a, draw_gusts(FIELD, 0.005, 300, seed=9, sample=4))
    np.testing.assert_array_equal(a, draw_gusts(FIELD, 0.005, 900, seed=9, sample=4)[:, :300])
    assert np.max(np.abs(a - draw_gusts(FIELD, 0.005, 300, seed=9, sample=5))) > 0


def test_intensities_and_scale_lengths_follow_mil_f_8785c():
    # medium/high altitude: the Fig. 7 curve of the level's probability of exceedance
    sigma, length = T.intensities("moderate", 7500.0)  # 1e-3 at 7500 ft: 10.1 ft/s
    np.testing.assert_allclose(sigma, 10.1)
    np.testing.assert_allclose(length, 1750.0)
    assert T.intensities("light", 25000.0)[0][0] == pytest.approx(2.7)  # 1e-2
    assert T.intensities("severe", 15000.0)[0][0] == pytest.approx(22.1)  # 1e-5
    # low altitude: the formulas with W20 of the level (30 kt moderate)
    h = 500.0
    w20 = 30.0 * 1852.0 / 0.3048 / 3600.0
    sigma, length = T.intensities("moderate", h)
    assert sigma[2] == pytest.approx(0.1 * w20)
    assert sigma[0] == sigma[1] == pytest.approx(0.1 * w20 / (0.177 + 0.000823 * h) ** 0.4)
    assert length[2] == h and length[0] == pytest.approx(h / (0.177 + 0.000823 * h) ** 1.2)
    # between 1000 and 2000 ft: linear in altitude
    mid = T.intensities("moderate", 1500.0)
    lo, hi = T.intensities("moderate", 1000.0), T.intensities("moderate", 2000.0)
    np.testing.assert_allclose(mid[0], (lo[0] + hi[0]) / 2)
    np.testing.assert_allclose(mid[1], (lo[1] + hi[1]) / 2)
    # the levels' data as published
    levels = load("mil_f_8785c")["levels"]
    assert [levels[k]["probability_of_exceedance"] for k in T.LEVELS] == [1e-2, 1e-3, 1e-5]


def test_scale_zero_and_a_calm_altitude_draw_no_gusts():
    calm = field_at(Turbulence("light", 1.0), 60000.0, 800.0, B_FT)  # 1e-2 is 0 ft/s there
    assert calm.sigma_fps == (0.0, 0.0, 0.0)
    assert not np.any(draw_gusts(calm, 0.01, 50, seed=1))
    zero = field_at(Turbulence("severe", 0.0), 10000.0, 500.0, B_FT)
    assert not np.any(draw_gusts(zero, 0.01, 50, seed=1))


def test_bad_turbulence_is_refused_in_one_line():
    with pytest.raises(ValueError, match="turbulence.level must be one of light, moderate, severe"):
        Turbulence("strong")
    with pytest.raises(ValueError, match="scale = -1 must be >= 0"):
        Turbulence("light", -1)
    with pytest.raises(ValueError, match="turbulence.form must be one of dryden, von-karman"):
        Turbulence(form="kolmogorov")
    with pytest.raises(ValueError, match="positive airspeed"):
        field_at(Turbulence(), 1000.0, 0.0, B_FT)


def test_rotary_gusts_have_the_signs_of_the_velocity_gradients():
    """q_g = -dw_g/dx and r_g = dv_g/dx along the frozen field (x = V t): the aerodynamic rates
    are then p - p_g, q - q_g, r - r_g (Etkin's definitions)."""
    dt = 0.005
    g = draw_gusts(FIELD, dt, 200_000, seed=2)
    v = FIELD.speed_fps
    # compared below 1 Hz (a 1-s moving average), where the lags of the rotary filters
    # (4 b / (pi V) = 0.08 s) and the sampled differences' noise do not matter
    box = np.ones(200) / 200

    def smooth(x):
        return np.convolve(x, box, mode="valid")

    dw_dx = smooth(np.diff(g[2]) / (v * dt))
    dv_dx = smooth(np.diff(g[1]) / (v * dt))
    q, r = smooth(g[4, :-1]), smooth(g[5, :-1])
    assert np.corrcoef(q, -dw_dx)[0, 1] > 0.8
    assert np.corrcoef(r, dv_dx)[0, 1] > 0.8
