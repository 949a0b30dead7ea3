"""Why a run failed: it diverged, left the flight envelope, or missed its tracking bound.

The three kinds are reported apart (``FAILURE_KINDS``):

- **diverged**: the simulation stopped (``Trajectory.reason``: NaN, alpha or beta leaving the
  aerodynamic data, the airspeed, the pitch angle near 90 deg, g1 or g2 singular);
- **envelope**: the run left the flight envelope (``flightctl.metrics.envelope``);
- **tracking**: the tracking error of a channel (the plant's alpha, beta or phi minus the
  filtered reference the controller is asked to follow) exceeded the bound the spec states for
  that channel (``TrackingBounds``; none by default).

The **first** violation in time is the run's reason, whichever kind it is: ``failure`` says it
with the measured value, its sign and the time ("at t = 3.215 s: Nz = -2.31 g outside -2..9 g");
``failure_key`` is the same reason with the measured number left out but its side kept ("Nz
below -2 g", "alpha above 45 deg", "phi error below -15 deg"), so that like failures count
together without hiding which way they went. A divergence is found at the first bad sample, one
step after the trajectory's last (good) sample: a violation at or before that sample came first.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from flightctl.metrics.tracking import CHANNELS
from flightctl.sim.trajectory import Trajectory
from flightctl.units import DEG_PER_RAD as DEG

FAILURE_KINDS = ("diverged", "envelope", "tracking")
"""how a run can fail ("" in ``failure_kind``: it did not)"""


@dataclass(frozen=True)
class TrackingBounds:
    """The largest tracking error a run may have per channel (None: no bound on it)."""

    alpha_deg: float | None = None
    """bound on |alpha - alpha_ref| [deg]"""
    beta_deg: float | None = None
    """bound on |beta - beta_ref| [deg]"""
    phi_deg: float | None = None
    """bound on |phi - phi_ref| [deg]"""

    def given(self) -> dict[str, float]:
        """channel -> bound [deg], for the channels that have one"""
        return {c: getattr(self, f"{c}_deg") for c in CHANNELS if getattr(self, f"{c}_deg")}

    def to_dict(self) -> dict[str, float]:
        """The [failure] keys of the bounds given (``max_error_<channel>_deg``)."""
        return {f"max_error_{c}_deg": v for c, v in self.given().items()}


NO_BOUNDS = TrackingBounds()


@dataclass(frozen=True)
class Violation:
    """The first violation of one kind in a run."""

    kind: str
    """one of ``FAILURE_KINDS``"""
    time_s: float
    """when [s]"""
    text: str
    """what, with the measured value and its sign"""
    key: str
    """what, without the measured number (its side kept)"""


def tracking_violation(traj: Trajectory, bounds: TrackingBounds) -> Violation | None:
    """The first sample at which a channel's |tracking error| exceeds its bound (None: none)."""
    given = bounds.given()
    if not given or not len(traj.time_s):
        return None
    err = traj.tracking_error * DEG
    first, hit = None, None
    for j, c in enumerate(CHANNELS):
        if c not in given:
            continue
        idx = np.flatnonzero(np.abs(err[:, j]) > given[c])
        if idx.size and (first is None or idx[0] < first):
            first, hit = int(idx[0]), (j, c)
    if first is None:
        return None
    j, c = hit
    e, bound = float(err[first, j]), given[c]
    side = f"above +{bound:g}" if e > 0 else f"below -{bound:g}"
    t = float(traj.time_s[first])
    return Violation(
        "tracking",
        t,
        f"at t = {t:.3f} s: {c} error {e:+.2f} deg beyond the bound of {bound:g} deg",
        f"{c} error {side} deg",
    )


def envelope_key(limit: str, value: float, low: float | None, high: float | None, unit: str) -> str:
    """The key of an envelope violation: which limit, on which side ("Nz below -2 g")."""
    name = {"nz": "Nz", "beta": "|beta|", "roll_accel": "roll acceleration"}.get(limit, limit)
    if limit == "beta":
        return f"|beta| above {high:g} {unit}"
    if low is not None and value <= low:
        return f"{name} {'at or below' if limit == 'altitude' else 'below'} {low:g} {unit}"
    return f"{name} above {high:g} {unit}"


_ENVELOPE_EXIT = re.compile(
    r"^(alpha|beta) = ([-+]?\d+(?:\.\d+)?) deg left the (\S+) envelope \(([-+]?\d+) to ([-+]?\d+) "
    r"deg\)$"
)


def divergence_key(reason: str) -> str:
    """A divergence reason (``flightctl.sim.simulate``) without its measured numbers, the side
    kept: "alpha above the morelli envelope (-20 to 90 deg)", "airspeed below 150 ft/s"."""
    why = str(reason).split(": ", 1)[-1]
    m = _ENVELOPE_EXIT.match(why)
    if m:
        angle, value, model, lo, hi = m.groups()
        side = "below" if float(value) < float(lo) else "above"
        return f"{angle} {side} the {model} envelope ({lo} to {hi} deg)"
    m = re.match(r"^airspeed fell to [-+]?\d+(?:\.\d+)? ft/s \(< (\d+(?:\.\d+)?)\)$", why)
    if m:
        return f"airspeed below {m.group(1)} ft/s"
    m = re.match(r"^pitch angle ([-+]?\d+(?:\.\d+)?) deg near \+-90 deg(.*)$", why)
    if m:
        return f"pitch angle near {'-' if float(m.group(1)) < 0 else '+'}90 deg{m.group(2)}"
    # g1 or g2 near-singular and anything else: the measured numbers out, their sign kept
    return re.sub(
        r"(?<![\w.])([-+]?)\d+(?:\.\d+)?(?:e[-+]?\d+)?",
        lambda n: f"{n.group(1)}#",
        why,
    )


def first_failure(traj: Trajectory, violations) -> Violation | None:
    """The first in time of a run's divergence and ``violations`` (None: it did not fail). A
    divergence is found one step after the trajectory's last sample: anything at or before
    that sample came first."""
    found = [v for v in violations if v is not None]
    if traj.diverged:
        t = float(traj.diverged_at_s if traj.diverged_at_s is not None else math.inf)
        found.append(Violation("diverged", t, traj.reason, divergence_key(traj.reason)))
    if not found:
        return None
    order = {k: i for i, k in enumerate(("envelope", "tracking", "diverged"))}
    return min(found, key=lambda v: (v.time_s, order[v.kind]))


FAILURE_COLUMNS = (
    "tracking_ok",
    "tracking_violation",
    "tracking_violation_s",
    "failed",
    "failure_kind",
    "failure",
    "failure_key",
    "failure_s",
)
"""the columns ``failure_columns`` returns, in order"""


def failure_columns(
    traj: Trajectory, envelope: Violation | None, bounds: TrackingBounds = NO_BOUNDS
) -> dict:
    """The ``FAILURE_COLUMNS`` of a run whose first envelope violation is ``envelope``."""
    track = tracking_violation(traj, bounds)
    first = first_failure(traj, (envelope, track))
    return {
        "tracking_ok": track is None,
        "tracking_violation": "" if track is None else track.text,
        "tracking_violation_s": math.nan if track is None else track.time_s,
        "failed": first is not None,
        "failure_kind": "" if first is None else first.kind,
        "failure": "" if first is None else first.text,
        "failure_key": "" if first is None else first.key,
        "failure_s": math.nan if first is None else first.time_s,
    }


__all__ = [
    "FAILURE_COLUMNS",
    "FAILURE_KINDS",
    "NO_BOUNDS",
    "TrackingBounds",
    "Violation",
    "divergence_key",
    "envelope_key",
    "failure_columns",
    "first_failure",
    "tracking_violation",
]
