"""Dryden (and von Karman) continuous turbulence after MIL-F-8785C and MIL-HDBK-1797:
intensities, scale lengths, forming filters and draws whose statistics do not depend on the time
step.

**Intensities and scale lengths** (``field_at``; the numbers in
``flightctl/data/mil_f_8785c.json``). Above 2000 ft the three intensities are equal, read at the
altitude from the curve of the level's probability of exceedance (MIL-F-8785C Fig. 7: light
1e-2, moderate 1e-3, severe 1e-5), and the scale lengths are 1750 ft. At 1000 ft and below, with
W20 the wind at 20 ft of the level (15, 30, 45 kt):

    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2,
    sigma_w = 0.1 W20,  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4,

and in between both are interpolated linearly. ``Turbulence.scale`` multiplies the intensities.
The von Karman form has the same intensities and low-altitude scale lengths, and 2500 ft above
2000 ft.

**Spectra** (one-sided, over the circular frequency omega [rad/s], frozen turbulence carried
past at the airspeed V, so that their integral over omega >= 0 is the variance):

    Phi_u = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u omega / V)^2)
    Phi_v = sigma_v^2 (L_v / (pi V)) (1 + 3 (L_v omega / V)^2) / (1 + (L_v omega / V)^2)^2
    Phi_w  (the same with w)
    Phi_p = sigma_w^2 / (V L_w) 0.8 (pi L_w / 4 b)^(1/3) / (1 + (4 b omega / (pi V))^2)
    Phi_q = (omega / V)^2 / (1 + (4 b omega / (pi V))^2) Phi_w
    Phi_r = (omega / V)^2 / (1 + (3 b omega / (pi V))^2) Phi_v

**Forming filters.** Four white noises of unit two-sided intensity drive four blocks: H_u =
sigma_u sqrt(2 T_u) / (1 + T_u s); [v, r] and [w, q] from one noise each, H_v = sigma_v sqrt(T_v)
(1 + sqrt(3) T_v s) / (1 + T_v s)^2 with r_g = (s / V) / (1 + 3 b s / (pi V)) v_g, and the same
for w with q_g = -(s / V) / (1 + 4 b s / (pi V)) w_g; H_p = K_p / (1 + 4 b s / (pi V)); T = L / V.
The signs of the rotary gusts are those of Etkin's definitions q_g = -dw_g/dx, r_g = dv_g/dx
(the aerodynamic rates are p - p_g, q - q_g, r - r_g), i.e. MIL-F-8785C's lower and upper
signs. The filters' gains are set so that |H|^2 / pi is the spectrum above.

**The von Karman form** (``form = "von-karman"``) has irrational spectra,

    Phi_u = sigma_u^2 (2 L_u / (pi V)) / (1 + (1.339 L_u omega / V)^2)^(5/6)
    Phi_v = sigma_v^2 (L_v / (pi V)) (1 + 8/3 (1.339 L_v omega / V)^2)
            / (1 + (1.339 L_v omega / V)^2)^(11/6)                       (and w),

flown through the rational approximations of MIL-HDBK-1797 (coefficients in
``flightctl/data/mil_f_8785c.json``; T = L / V):

    H_u = sigma_u sqrt(2 T) (1 + 0.25 T s) / (1 + 1.357 T s + 0.1987 T^2 s^2)
    H_v = sigma_v sqrt(T) (1 + 2.7478 T s + 0.3398 T^2 s^2)
          / (1 + 2.9958 T s + 1.9754 T^2 s^2 + 0.1539 T^3 s^3)              (and w),

within 0.25 dB of the exact spectra up to omega T = 10 and 2.6 dB beyond (their slopes are -2
against -5/3), with 97 % (u) and 96 % (v, w) of the variance (tested). The rotary gusts are
the same filters of the von Karman w and v (MIL-F-8785C gives p_g one spectrum for both forms).

**Draws independent of the step.** Each block is discretised exactly for a white-noise input
(Van Loan's method: the state moves by Phi = e^{A dt} plus a Gaussian increment whose covariance
is the integral of e^{A t} B B' e^{A' t} over the step), and starts from a draw of its stationary
covariance. So the sequence is the continuous process sampled at the step instants, for any
step: its variances, correlations and spectrum (up to the aliasing of sampling) are the
standard's. The standard normals come from (seed, sample) alone, step-major: the same on any
worker or backend, and step k's value does not depend on the length of the run.

**The recursion.** ``draw_gusts`` runs that state recursion itself, in the coordinates of an
orthogonal triangular (Schur) form of each block, where each state is a first-order recursion
(SciPy's ``lfilter``) driven by its normals and the states below it. At 300 to 900 ft/s it is
within 1.5e-13 of each channel's standard deviation of the step-by-step recursion at 5 ms,
6.4e-13 at 1 ms (tested below 1e-12), 4e-12 at 0.5 ms and 80 ft/s, where the poles come
closest to 1 (the rounding of a pole moves its gain by eps / (1 - pole)). Transfer functions
of the blocks run in direct form (an earlier draw) were off by 2e-8 sigma at 5 ms and up to
8e-4 sigma at 1 ms: the v and w blocks' double pole near 1 makes their denominators
ill-conditioned.

The gusts are along the body axes of the reference flight (MIL-F-8785C's medium/high-altitude
convention; the low-altitude model's wind axes are taken as body axes too).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from flightctl.data import load
from flightctl.units import FPS_PER_KT

LEVELS = ("light", "moderate", "severe")
"""the turbulence levels of MIL-F-8785C"""
FORMS = ("dryden", "von-karman")
"""the spectral forms of MIL-F-8785C (von Karman through a rational approximation)"""
TURBULENCE_STREAM = 0x7B0B
"""the stream key of the turbulence's white noise (beside the sensors' ``NOISE_STREAM``)"""
GUST_CHANNELS = ("u_fps", "v_fps", "w_fps", "p_rps", "q_rps", "r_rps")
"""the six gust components in the order of ``draw_gusts``"""
N_NOISES = 8
"""standard normals per step of the Dryden form: one per state of the four exactly discretised
blocks (the von Karman form's blocks have 11 states)"""


def _data() -> dict:
    return load("mil_f_8785c")


@dataclass(frozen=True)
class Turbulence:
    """What a flight asks of the turbulence: a MIL-F-8785C level and a factor on its
    intensities (numbers of the run, not of the compiled function)."""

    level: str = "moderate"
    """"light", "moderate" or "severe" """
    scale: float = 1.0
    """multiplier of the level's intensities [-] (0: no turbulence)"""
    form: str = "dryden"
    """"dryden" or "von-karman" (the spectra's form)"""

    def __post_init__(self) -> None:
        if self.level not in LEVELS:
            raise ValueError(
                f"turbulence.level must be one of {', '.join(LEVELS)}, got {self.level!r}"
            )
        if self.form not in FORMS:
            raise ValueError(
                f"turbulence.form must be one of {', '.join(FORMS)}, got {self.form!r}"
            )
        s = self.scale
        if isinstance(s, bool) or not isinstance(s, (int, float)) or not (math.isfinite(s)):
            raise ValueError(f"turbulence.scale must be a finite number, got {s!r}")
        if s < 0:
            raise ValueError(f"turbulence.scale = {s} must be >= 0")


@dataclass(frozen=True)
class TurbulenceField:
    """Intensities and scale lengths of the turbulence at one flight condition."""

    sigma_fps: tuple[float, float, float]
    """RMS gust velocities (u, v, w) [ft/s]"""
    length_ft: tuple[float, float, float]
    """scale lengths (L_u, L_v, L_w) [ft]"""
    speed_fps: float
    """airspeed carrying the frozen field past the aircraft [ft/s]"""
    wingspan_ft: float
    """span b of the rotary gusts' filters [ft]"""
    form: str = "dryden"
    """"dryden" or "von-karman" (``FORMS``)"""


def _low_altitude(level: str, h: float) -> tuple[np.ndarray, np.ndarray]:
    d = _data()
    low = d["low_altitude"]
    h = max(h, low["lowest_altitude_ft"])
    w20 = d["levels"][level]["wind_20ft_kt"] * FPS_PER_KT
    den = low["scale_denominator"]["constant"] + low["scale_denominator"]["per_ft"] * h
    sigma_w = low["sigma_w_per_wind_20ft"] * w20
    sigma_uv = sigma_w / den ** low["intensity_exponent"]
    length_uv = h / den ** low["scale_length_exponent"]
    return np.array([sigma_uv, sigma_uv, sigma_w]), np.array([length_uv, length_uv, h])


def _high_altitude(level: str, h: float, form: str) -> tuple[np.ndarray, np.ndarray]:
    d = _data()
    hi = d["high_altitude"]
    row = hi["probability_of_exceedance"].index(d["levels"][level]["probability_of_exceedance"])
    sigma = float(np.interp(h, hi["altitude_ft"], hi["sigma_fps"][row]))
    length = hi["scale_length_ft"][form.replace("-", "_")]
    return np.full(3, sigma), np.full(3, length)


def intensities(
    level: str, altitude_ft: float, form: str = "dryden"
) -> tuple[np.ndarray, np.ndarray]:
    """(sigma (u, v, w) [ft/s], L (u, v, w) [ft]) of a level at an altitude, for the scale
    lengths of ``form`` (module docstring)."""
    if level not in LEVELS:
        raise ValueError(f"turbulence level must be one of {', '.join(LEVELS)}, got {level!r}")
    if form not in FORMS:
        raise ValueError(f"turbulence form must be one of {', '.join(FORMS)}, got {form!r}")
    h = float(altitude_ft)
    top = _data()["low_altitude"]["upper_altitude_ft"]
    bottom = _data()["high_altitude"]["lower_altitude_ft"]
    if h <= top:
        return _low_altitude(level, h)
    if h >= bottom:
        return _high_altitude(level, h, form)
    f = (h - top) / (bottom - top)
    (s0, l0), (s1, l1) = _low_altitude(level, top), _high_altitude(level, bottom, form)
    return s0 + f * (s1 - s0), l0 + f * (l1 - l0)


@lru_cache(maxsize=256)
def _intensities_at(level: str, altitude_ft: float, form: str) -> tuple[tuple, tuple]:
    """``intensities`` as floats, kept: a campaign's runs ask for the same condition (the table
    lookups cost 15 us, a tenth of a 4000-step run's recursions)."""
    sigma, length = intensities(level, altitude_ft, form)
    return tuple(float(s) for s in sigma), tuple(float(v) for v in length)


def field_at(
    turbulence: Turbulence, altitude_ft: float, speed_fps: float, wingspan_ft: float
) -> TurbulenceField:
    """The turbulence of ``turbulence`` at a flight condition (MIL-F-8785C)."""
    if not (speed_fps > 0 and math.isfinite(speed_fps)):
        raise ValueError(f"turbulence needs a positive airspeed, got {speed_fps} ft/s")
    sigma, length = _intensities_at(turbulence.level, float(altitude_ft), turbulence.form)
    return TurbulenceField(
        sigma_fps=tuple(s * turbulence.scale for s in sigma),
        length_ft=length,
        speed_fps=float(speed_fps),
        wingspan_ft=float(wingspan_ft),
        form=turbulence.form,
    )


def _in_t(coefficients, t: float) -> np.ndarray:
    """The polynomial sum_k c_k (t s)^k, highest power first (``numpy.polymul``'s order)."""
    return np.array([c * t**k for k, c in enumerate(coefficients)][::-1])


def _velocity_shapes(form: str, t: float) -> tuple[tuple, tuple]:
    """(u's (numerator, denominator), v's and w's) of the form, without the gains."""
    if form == "dryden":
        r3 = math.sqrt(3.0)
        return ([1.0], [t, 1.0]), ([r3 * t, 1.0], np.polymul([t, 1.0], [t, 1.0]))
    rat = _data()["von_karman"]["rational"]
    return (
        (_in_t(rat["u_numerator"], t), _in_t(rat["u_denominator"], t)),
        (_in_t(rat["vw_numerator"], t), _in_t(rat["vw_denominator"], t)),
    )


def _transfer_functions(f: TurbulenceField):
    """The four blocks as (numerators (outputs x order+1), denominator, output indices)."""
    rot = _data()["rotary_gusts"]
    v = f.speed_fps
    b = f.wingspan_ft
    (su, sv, sw), (lu, lv, lw) = f.sigma_fps, f.length_ft
    tu, tv, tw = lu / v, lv / v, lw / v
    t4 = rot["q_span_factor"] * b / (math.pi * v)
    t3 = rot["r_span_factor"] * b / (math.pi * v)
    u_num, u_den = _velocity_shapes(f.form, tu)[0]
    u_num = su * math.sqrt(2.0 * tu) * np.asarray(u_num, dtype=float)
    blocks = [(np.pad(u_num, (len(u_den) - len(u_num), 0))[None, :], np.asarray(u_den), (0,))]
    for sigma, t, tr, sign, outs in ((sv, tv, t3, 1.0, (1, 5)), (sw, tw, t4, -1.0, (2, 4))):
        k = sigma * math.sqrt(t)
        shape_num, shape_den = _velocity_shapes(f.form, t)[1]
        den = np.polymul(shape_den, [tr, 1.0])
        vel = k * np.polymul(shape_num, [tr, 1.0])
        rate = sign * k * np.polymul([1.0 / v, 0.0], shape_num)
        num = np.vstack(
            [np.pad(vel, (len(den) - len(vel), 0)), np.pad(rate, (len(den) - len(rate), 0))]
        )
        blocks.append((num, den, outs))
    kp2 = math.pi / v * sw**2 / lw * rot["p_coefficient"] * (math.pi * lw / (4.0 * b)) ** (1 / 3)
    blocks.append((np.array([[0.0, math.sqrt(kp2)]]), np.array([t4, 1.0]), (3,)))
    return blocks


def _psd_sqrt(m: np.ndarray) -> np.ndarray:
    """A square root S of a symmetric positive semidefinite matrix, S S' = m."""
    w, v = np.linalg.eigh((m + m.T) / 2)
    return v * np.sqrt(np.clip(w, 0.0, None))


@dataclass(frozen=True)
class _Discrete:
    """One block, exactly discretised: x' = phi x + noise n, y = c x, x(0) = stationary n0."""

    phi: np.ndarray
    noise: np.ndarray
    """the increment's covariance square root (one column per standard normal)"""
    c: np.ndarray
    stationary: np.ndarray
    """square root of the stationary state covariance"""
    outputs: tuple[int, ...]
    """rows of ``GUST_CHANNELS`` the block's outputs are"""


@dataclass(frozen=True)
class _Recursion:
    """The blocks of one (unit field, step) in triangular coordinates z = Q' x (Q orthogonal),
    for ``draw_gusts``: z' = T z + Q' noise n with T upper triangular, so each state is a
    first-order recursion (one ``lfilter`` call) driven by its noise and the states below it."""

    noise: np.ndarray
    """(states, normals): Q' noise of every block, block-diagonal"""
    start: np.ndarray
    """(states, normals): Q' stationary of every block, block-diagonal"""
    output: np.ndarray
    """(6, states): c Q of every block, rows ``GUST_CHANNELS``"""
    order: tuple[tuple[int, np.ndarray, np.ndarray | None, int], ...]
    """(state i, ``lfilter``'s denominator [1, -T_ii], T_ij of the states j = i + 1..end - 1
    of its block that drive it (None for a block's last), end), each block's from its last up"""


def _quiet(fun, *args):
    with warnings.catch_warnings():
        # a strictly proper block's numerator starts with zeros: SciPy warns, rightly so
        warnings.simplefilter("ignore")
        return fun(*args)


_SIGMA_OF_ROW = np.array([0, 1, 2, 2, 2, 1])
"""each ``GUST_CHANNELS`` row -> the intensity its gain is proportional to: u_g to sigma_u,
v_g and r_g to sigma_v, w_g, q_g and p_g to sigma_w"""


@lru_cache(maxsize=64)
def _discretised(f: TurbulenceField, dt_s: float) -> tuple[_Discrete, ...]:
    from scipy.linalg import expm, solve_continuous_lyapunov
    from scipy.signal import tf2ss

    out = []
    for num, den, outputs in _transfer_functions(f):
        a, b, c, _ = _quiet(tf2ss, num, den)
        n = a.shape[0]
        qc = b @ b.T
        m = np.block([[-a, qc], [np.zeros((n, n)), a.T]]) * dt_s
        e = expm(m)
        phi = e[n:, n:].T
        noise = _psd_sqrt(phi @ e[:n, n:])
        stationary = _psd_sqrt(solve_continuous_lyapunov(a, -qc)) if np.any(num) else 0 * a
        out.append(_Discrete(phi, noise, c, stationary, outputs))
    return tuple(out)


_NEGLIGIBLE = 1e3 * np.finfo(float).eps
"""an entry of a Schur form below this times the form's norm is rounding (LAPACK's backward
error is a small multiple of eps times the norm; the forming filters' 2 x 2 blocks have their
smaller off-diagonal entry below 50 eps times it over 10 to 60,000 ft, 80 to 2,000 ft/s and
0.5 to 100 ms steps)"""


def _triangular(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(s, q), s upper triangular and q orthogonal with q s q' = m up to rounding, for a real
    matrix of real eigenvalues. Its real Schur form keeps a double eigenvalue that rounding
    made a complex pair of tiny imaginary part (the Dryden v and w blocks') as a 2 x 2 block
    one of whose off-diagonal entries is of the size of the form's rounding: that entry is
    dropped, the pair's two states swapped first if it lies above the diagonal."""
    from scipy.linalg import schur

    s, q = schur(m, output="real")
    n = s.shape[0]
    tol = _NEGLIGIBLE * np.linalg.norm(s)
    for k in range(n - 1):
        if s[k + 1, k] == 0.0:
            continue
        if abs(s[k, k + 1]) < abs(s[k + 1, k]):
            swap = np.arange(n)
            swap[[k, k + 1]] = k + 1, k
            s, q = s[swap][:, swap], q[:, swap]
        if abs(s[k + 1, k]) > tol:
            pair = np.linalg.eigvals(s[k : k + 2, k : k + 2])
            raise ValueError(
                f"the matrix has a complex eigenvalue pair {pair} (a forming filter with"
                " oscillating poles is not a MIL-F-8785C form)"
            )
        s[k + 1, k] = 0.0
    return s, q


@lru_cache(maxsize=64)
def _recursion(f: TurbulenceField, dt_s: float) -> _Recursion:
    """The blocks of ``_discretised(f, dt_s)`` in triangular coordinates (``_triangular`` of
    phi - I). The form is taken of phi - I, whose eigenvalues 1 - e^{-dt/T} are small: its
    rounding then moves the poles near 1 relatively little (a Schur form of phi itself moved the
    draw by up to 5e-12 sigma at dt = 1 ms against the plain recursion; this one, 5e-13)."""
    from scipy.linalg import block_diag

    blocks = _discretised(f, dt_s)
    qs, ts = [], []
    for blk in blocks:
        n = blk.phi.shape[0]
        s, q = _triangular(blk.phi - np.eye(n))
        ts.append(s + np.eye(n))
        qs.append(q)
    t, q = block_diag(*ts), block_diag(*qs)
    c = np.zeros((len(GUST_CHANNELS), t.shape[0]))
    order = []
    first = 0
    for blk, tb in zip(blocks, ts):
        end = first + tb.shape[0]
        c[list(blk.outputs), first:end] = blk.c
        order += [
            (i, np.array([1.0, -t[i, i]]), t[i, i + 1 : end] if i + 1 < end else None, end)
            for i in range(end - 1, first - 1, -1)
        ]
        first = end
    return _Recursion(
        noise=q.T @ block_diag(*(blk.noise for blk in blocks)),
        start=q.T @ block_diag(*(blk.stationary for blk in blocks)),
        output=c @ q,
        order=tuple(order),
    )


def draw_gusts(
    field: TurbulenceField, dt_s: float, steps: int, seed: int, sample: int = 0
) -> np.ndarray:
    """One draw of the six gusts at t_k = k dt, k = 0..steps-1: (6, steps), rows
    ``GUST_CHANNELS`` (u, v, w [ft/s] along the body axes; p, q, r [rad/s]).

    The blocks' state recursion x' = phi x + noise n, y = c x from the stationary x(0), run in
    triangular coordinates (``_recursion``): one first-order ``lfilter`` per state, in C."""
    from scipy.signal import lfilter

    if not (dt_s > 0 and math.isfinite(dt_s)):
        raise ValueError(f"dt_s = {dt_s} must be a positive number of seconds")
    steps = int(steps)
    if steps < 0:
        raise ValueError(f"steps = {steps} must be >= 0")
    # The filters are linear in their intensity: the blocks of a unit field, discretised once
    # per (scale lengths, airspeed, span, form, step), serve every level, scale and altitude
    # above 2000 ft; each output row is then multiplied by its sigma.
    rec = _recursion(replace(field, sigma_fps=(1.0, 1.0, 1.0)), float(dt_s))
    rng = np.random.default_rng([int(seed), int(sample), TURBULENCE_STREAM])
    start = rng.standard_normal(rec.noise.shape[1])
    # step-major normals (step k's do not depend on the run's length), used transposed in
    # place: the product reads them as they lie
    z = rec.noise @ rng.standard_normal((steps, rec.noise.shape[1])).T
    z0 = rec.start @ start
    # Row i holds state i's drive until it is replaced by the state, from each block's last
    # state up: the states below i are in place when i's drive takes their couplings.
    for i, den, coupling, end in rec.order:
        if coupling is not None:
            z[i] += coupling @ z[i + 1 : end]
        # z_i[0] = z0_i, z_i[k + 1] = T_ii z_i[k] + u[k]
        z[i] = lfilter(_DELAY, den, z[i], zi=z0[i : i + 1])[0]
    return (rec.output * np.asarray(field.sigma_fps)[_SIGMA_OF_ROW][:, None]) @ z


_DELAY = np.array([0.0, 1.0])
"""``lfilter``'s numerator of z[k + 1] = T_ii z[k] + u[k] (the input one step late)"""


__all__ = [
    "FORMS",
    "GUST_CHANNELS",
    "LEVELS",
    "N_NOISES",
    "TURBULENCE_STREAM",
    "Turbulence",
    "TurbulenceField",
    "draw_gusts",
    "field_at",
    "intensities",
]
