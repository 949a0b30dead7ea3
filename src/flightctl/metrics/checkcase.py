"""A check-case run against NASA's reference simulations: deviations and tolerances.

NASA's reference files (``Atmos_ID_sim_NN.csv``, one per simulation, a header row of column
names, one row every 0.1 s) are read as they are; each is interpolated onto the run's output
times (its own span only). For every channel that the run and at least one reference have:

* the deviation from reference i at its sample times t is |ours(t) - ref_i(t)| (angles that
  wrap, longitude and heading and roll, are differenced on the circle);
* the tolerance at t is the spread of the references there, max_i ref_i - min_i ref_i over
  [t - ``TIMING_S``, t + ``TIMING_S``] (the references do not agree on when a command step acts
  to better than this), plus the channel's absolute floor (``FLOORS``);
* the channel passes when every deviation is within its tolerance at every time.

The floors stand for what the spread cannot show: where the references agree better than any
two independent implementations can (identical initial conditions, a single reference), the
floor is the resolution that matters for the channel, a little above the differences that the
references' own initial conditions (printed to 9-10 digits, SIM 05 partly in single precision)
and one integration step of timing of a command step make. Aerodynamic moments are written but
not compared: SIM 02 reports them about the moment reference center, the others about the c.g.
"""

from __future__ import annotations

import csv
import gzip
import re
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FLOORS: dict[str, tuple[float, str]] = {
    "altitudeMsl_ft": (0.5, "ft"),
    "latitude_deg": (2e-6, "deg (0.7 ft)"),
    "longitude_deg": (2e-6, "deg (0.6 ft at 36 N)"),
    "eiPosition_ft_X": (1.0, "ft"),
    "eiPosition_ft_Y": (1.0, "ft"),
    "eiPosition_ft_Z": (1.0, "ft"),
    "gePosition_ft_X": (1.0, "ft"),
    "gePosition_ft_Y": (1.0, "ft"),
    "gePosition_ft_Z": (1.0, "ft"),
    "eiVelocity_ft_s_X": (0.05, "ft/s"),
    "eiVelocity_ft_s_Y": (0.05, "ft/s"),
    "eiVelocity_ft_s_Z": (0.05, "ft/s"),
    "feVelocity_ft_s_X": (0.05, "ft/s"),
    "feVelocity_ft_s_Y": (0.05, "ft/s"),
    "feVelocity_ft_s_Z": (0.05, "ft/s"),
    "altitudeRateWrtMsl_ft_min": (3.0, "ft/min (0.05 ft/s)"),
    "eulerAngle_deg_Yaw": (0.01, "deg"),
    "eulerAngle_deg_Pitch": (0.01, "deg"),
    "eulerAngle_deg_Roll": (0.01, "deg"),
    "bodyAngularRateWrtEi_deg_s_Roll": (0.01, "deg/s"),
    "bodyAngularRateWrtEi_deg_s_Pitch": (0.01, "deg/s"),
    "bodyAngularRateWrtEi_deg_s_Yaw": (0.01, "deg/s"),
    "localGravity_ft_s2": (1e-6, "ft/s^2"),
    "speedOfSound_ft_s": (0.005, "ft/s"),
    "airDensity_slug_ft3": (1e-8, "slug/ft^3 (6e-6 relative)"),
    "ambientPressure_lbf_ft2": (0.05, "lbf/ft^2"),
    "ambientTemperature_dgR": (0.01, "R"),
    "aero_bodyForce_lbf_X": (20.0, "lbf (0.1 % of the lift)"),
    "aero_bodyForce_lbf_Y": (20.0, "lbf (0.1 % of the lift)"),
    "aero_bodyForce_lbf_Z": (20.0, "lbf (0.1 % of the lift)"),
    "mach": (1e-4, "-"),
    "dynamicPressure_lbf_ft2": (0.1, "lbf/ft^2"),
    "trueAirspeed_nmi_h": (0.05, "kt"),
}
"""compared channel -> (absolute floor of its tolerance, its unit)"""
WRAPPED = ("longitude_deg", "eulerAngle_deg_Yaw", "eulerAngle_deg_Roll")
"""channels differenced on the circle [deg]"""
SAMPLE_MATCH_S = 1e-5
"""a run's output time and a reference's sample time closer than this are the same instant [s]"""
TIMING_S = 0.005
"""how far apart in time the references put the same event [s]: the spread at t is taken over
the references' values from t - TIMING_S to t + TIMING_S. In case 13.1 SIM 02 and SIM 05 reach
a pitch rate of 17.42 deg/s 0.1 s after the altitude step, SIM 04 16.63 deg/s, at a pitch
acceleration of about 180 deg/s^2: their steps act about 4.5 ms apart (SIM 04 and this run at
t = 5 s, as the case defines). In steady flight the allowance adds 2 TIMING_S times the rate of
change (6 ft of position at 565 ft/s); the deviations themselves are reported unwidened."""


@dataclass(frozen=True)
class Reference:
    """One of NASA's reference simulations of a case."""

    label: str
    """"SIM 05" (from the file name)"""
    path: Path
    """its file"""
    columns: dict
    """column name -> values (the first of two columns of the same name)"""

    @property
    def time(self) -> np.ndarray:
        """its sample times [s]"""
        return self.columns["time"]


def read_reference(path: Path) -> Reference:
    """A reference CSV, or a gzipped one (``.csv.gz``): a header row of names; a repeated name
    keeps its first column."""
    path = Path(path)
    opener = gzip.open if path.suffix == ".gz" else open
    try:
        with opener(path, "rt", newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise ValueError(f"reference {path} cannot be read ({exc})") from None
    if len(rows) < 2:
        raise ValueError(f"reference {path}: no data rows")
    header = [h.strip() for h in rows[0]]
    if "time" not in header:
        raise ValueError(f"reference {path}: no 'time' column in its header")
    try:
        data = np.array([[float(v) for v in r] for r in rows[1:] if r], dtype=float)
    except ValueError as exc:
        raise ValueError(f"reference {path}: a value is not a number ({exc})") from None
    if data.shape[1] != len(header):
        raise ValueError(
            f"reference {path}: rows have {data.shape[1]} values, header {len(header)}"
        )
    cols = {}
    for i, name in enumerate(header):
        cols.setdefault(name, data[:, i])
    match = re.search(r"sim_(\w+)\.csv(\.gz)?$", path.name)
    return Reference(f"SIM {match.group(1)}" if match else path.stem, path, cols)


def find_references(folder: str | Path, prefix: str) -> list[Reference]:
    """Every ``{prefix}_sim_*.csv`` (or ``.csv.gz``) under ``folder`` (searched recursively),
    sorted by name."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"reference folder {folder} does not exist")
    files = [*folder.rglob(f"{prefix}_sim_*.csv"), *folder.rglob(f"{prefix}_sim_*.csv.gz")]
    files = sorted(files, key=lambda p: p.name)
    return [read_reference(p) for p in files]


@dataclass(frozen=True)
class ChannelResult:
    """One channel against one reference."""

    channel: str
    """NASA's column name"""
    reference: str
    """the reference's label"""
    max_deviation: float
    """largest |ours - reference| over the compared times [the channel's unit]"""
    at_s: float
    """when it happens [s]"""
    tolerance_there: float
    """the tolerance at that time: spread + floor"""
    worst_ratio: float
    """largest deviation / tolerance over time (<= 1: within tolerance)"""
    worst_ratio_s: float
    """when that ratio is largest [s]"""
    floor: float
    """the channel's floor"""

    @property
    def passed(self) -> bool:
        """within tolerance at every time"""
        return self.worst_ratio <= 1.0


@dataclass(frozen=True)
class Comparison:
    """A run against every reference of its case."""

    results: tuple[ChannelResult, ...]
    """channel x reference"""
    references: tuple[str, ...]
    """the references' labels"""
    span_s: float
    """the compared time span [s]"""

    @property
    def passed(self) -> bool:
        """every channel within tolerance against every reference"""
        return all(r.passed for r in self.results)

    def failures(self) -> list[ChannelResult]:
        """the channel results out of tolerance"""
        return [r for r in self.results if not r.passed]

    def largest(self) -> dict[str, ChannelResult]:
        """channel -> its largest deviation over the references (by ratio to tolerance)"""
        out: dict[str, ChannelResult] = {}
        for r in self.results:
            if r.channel not in out or r.worst_ratio > out[r.channel].worst_ratio:
                out[r.channel] = r
        return out


def wrapped_difference(a, b, channel: str):
    """a - b, on the circle (in (-180, 180] deg) for a channel that wraps."""
    d = np.asarray(a) - np.asarray(b)
    return (d + 180.0) % 360.0 - 180.0 if channel in WRAPPED else d


def reference_on(ref: Reference, channel: str, t, shift: float = 0.0) -> np.ndarray:
    """``ref``'s ``channel`` interpolated at ``t + shift`` (held at its ends), NaN at the times
    ``t`` past its span; angles that wrap are interpolated unwrapped and wrapped back."""
    t = np.asarray(t, dtype=float)
    rt, y = ref.time, ref.columns[channel]
    if channel in WRAPPED:
        y = np.degrees(np.unwrap(np.radians(y)))
    out = np.full(t.shape, np.nan)
    inside = t <= rt[-1] + 1e-6
    out[inside] = np.interp(np.clip(t[inside] + shift, rt[0], rt[-1]), rt, y)
    return wrapped_difference(out, 0.0, channel) if channel in WRAPPED else out


def sampled(ref: Reference, t) -> np.ndarray:
    """True at the times ``t`` where ``ref`` has a sample (within 10 us: SIM 05 writes its
    times in single precision)."""
    t = np.asarray(t, dtype=float)
    rt = ref.time
    k = np.clip(np.searchsorted(rt, t), 1, len(rt) - 1)
    near = np.minimum(np.abs(rt[k] - t), np.abs(rt[k - 1] - t))
    return near <= SAMPLE_MATCH_S


def band(t, references, channel: str, floor: float, timing_s: float = TIMING_S):
    """(labels, values of each reference at ``t``, tolerance at ``t``) of a channel: the
    values are NaN where a reference has no sample; the tolerance is the spread of every
    reference's values over [t - timing_s, t + timing_s] plus ``floor``; None when no
    reference has the channel."""
    refs = [r for r in references if channel in r.columns]
    if not refs:
        return None
    at_t = np.vstack([reference_on(r, channel, t) for r in refs])
    shifted = [reference_on(r, channel, t, s) for r in refs for s in (-timing_s, timing_s)]
    # differences from one reference that has a value there (angles that wrap stay continuous)
    first = np.argmax(np.isfinite(at_t), axis=0)
    base = at_t[first, np.arange(at_t.shape[1])]
    offsets = np.vstack([wrapped_difference(v, base, channel) for v in (*at_t, *shifted)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # times past every reference's span
        spread = np.nanmax(offsets, axis=0) - np.nanmin(offsets, axis=0)
    values = at_t.copy()
    for i, r in enumerate(refs):
        values[i, ~sampled(r, t)] = np.nan
    return tuple(r.label for r in refs), values, spread + floor


def compare(
    columns: dict,
    references: list[Reference],
    floors: dict | None = None,
    timing_s: float = TIMING_S,
) -> Comparison:
    """Compare a run's ``columns`` ("time" and NASA's names) with ``references``."""
    floors = FLOORS if floors is None else floors
    if not references:
        raise ValueError("no reference simulations to compare with")
    t = np.asarray(columns["time"], dtype=float)
    results = []
    for ch, (floor, _unit) in floors.items():
        if ch not in columns:
            continue
        found = band(t, references, ch, floor, timing_s)
        if found is None:
            continue
        labels, values, tol = found
        ours = np.asarray(columns[ch], dtype=float)
        for vals, label in zip(values, labels):
            ok = np.isfinite(vals)
            if not ok.any():
                continue
            dev = np.abs(wrapped_difference(ours[ok], vals[ok], ch))
            ratio = dev / tol[ok]
            k, j = int(np.argmax(dev)), int(np.argmax(ratio))
            tk = t[ok]
            results.append(
                ChannelResult(
                    channel=ch,
                    reference=label,
                    max_deviation=float(dev[k]),
                    at_s=float(tk[k]),
                    tolerance_there=float(tol[ok][k]),
                    worst_ratio=float(ratio[j]),
                    worst_ratio_s=float(tk[j]),
                    floor=floor,
                )
            )
    if not results:
        raise ValueError("the references share no channel with the run")
    return Comparison(tuple(results), tuple(r.label for r in references), float(t[-1]))


def tolerance_text() -> str:
    """The floors as a Markdown table (channel, floor, unit)."""
    lines = ["| channel | floor | unit |", "|---|---:|---|"]
    for ch, (floor, unit) in FLOORS.items():
        lines.append(f"| `{ch}` | {floor:g} | {unit} |")
    return "\n".join(lines)


__all__ = [
    "FLOORS",
    "TIMING_S",
    "WRAPPED",
    "band",
    "reference_on",
    "wrapped_difference",
    "ChannelResult",
    "Comparison",
    "Reference",
    "compare",
    "find_references",
    "read_reference",
    "tolerance_text",
]
