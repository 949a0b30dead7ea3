"""Figures of a check case: our run over NASA's reference runs, and the differences.

Each figure shows one group of channels (geodetic position, Euler angles, body rates, ...), one
row per channel: the values on the left (the references in colour, our run dashed black), on
the right our run minus each reference with the tolerance band (spread of the references plus
the floor) shaded. Like ``plots.response``, figures live on their own Agg canvas.
"""

from __future__ import annotations

import numpy as np

from flightctl.metrics.checkcase import FLOORS, WRAPPED, band, wrapped_difference

GROUPS = {
    "geodetic": (
        ("longitude_deg", "longitude [deg]"),
        ("latitude_deg", "latitude [deg]"),
        ("altitudeMsl_ft", "altitude [ft]"),
    ),
    "euler": (
        ("eulerAngle_deg_Yaw", r"$\psi$ [deg]"),
        ("eulerAngle_deg_Pitch", r"$\theta$ [deg]"),
        ("eulerAngle_deg_Roll", r"$\phi$ [deg]"),
    ),
    "body_rates": (
        ("bodyAngularRateWrtEi_deg_s_Roll", "p [deg/s]"),
        ("bodyAngularRateWrtEi_deg_s_Pitch", "q [deg/s]"),
        ("bodyAngularRateWrtEi_deg_s_Yaw", "r [deg/s]"),
    ),
    "velocity_ned": (
        ("feVelocity_ft_s_X", "V north [ft/s]"),
        ("feVelocity_ft_s_Y", "V east [ft/s]"),
        ("feVelocity_ft_s_Z", "V down [ft/s]"),
    ),
    "position_eci": (
        ("eiPosition_ft_X", "ECI x [ft]"),
        ("eiPosition_ft_Y", "ECI y [ft]"),
        ("eiPosition_ft_Z", "ECI z [ft]"),
    ),
    "air_data": (
        ("mach", "Mach"),
        ("trueAirspeed_nmi_h", "true airspeed [kt]"),
        ("aero_bodyForce_lbf_Z", "aero Z force [lbf]"),
    ),
}
"""figure name -> (channel, axis label) rows"""
COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown")


def _shown(ch, values):
    """Angles that wrap are drawn unwrapped (a date-line crossing is not a jump)."""
    if ch in WRAPPED:
        return np.degrees(np.unwrap(np.radians(values)))
    return values


def plot_group(columns: dict, references, group: str, title: str = ""):
    """The figure of ``group`` (``GROUPS``) for a run's ``columns`` and ``references``; returns
    the figure (an Agg ``Figure``)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = [r for r in GROUPS[group] if r[0] in columns]
    with_refs = bool(references)
    fig = Figure(figsize=(11 if with_refs else 7, 2.6 * len(rows) + 0.6))
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(rows), 2 if with_refs else 1, sharex=True, squeeze=False)
    t = np.asarray(columns["time"], dtype=float)
    for i, (ch, label) in enumerate(rows):
        ax = axes[i, 0]
        ours = np.asarray(columns[ch], dtype=float)
        found = band(t, references, ch, FLOORS.get(ch, (0.0, ""))[0])
        labels, values, tol = found if found is not None else ((), (), None)
        refs = [r for r in references if ch in r.columns]
        for k, ref in enumerate(refs):
            ax.plot(ref.time, _shown(ch, ref.columns[ch]), color=COLOURS[k % len(COLOURS)],
                    lw=1.2, label=f"NASA {ref.label}")  # fmt: skip
        ax.plot(t, _shown(ch, ours), "k--", lw=1.2, label="flightctl")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        if not with_refs:
            continue
        dax = axes[i, 1]
        if tol is not None:
            dax.fill_between(t, -tol, tol, color="0.85", label="tolerance")
            for k, (name, vals) in enumerate(zip(labels, values)):
                ok = np.isfinite(vals)
                diff = wrapped_difference(ours[ok], vals[ok], ch)
                colour = COLOURS[k % len(COLOURS)]
                dax.plot(t[ok], diff, color=colour, lw=1.2, label=f"flightctl - {name}")
        dax.set_ylabel(r"$\Delta$ " + label)
        dax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(loc="best", fontsize=7)
    if with_refs:
        axes[0, 1].legend(loc="best", fontsize=7)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_ground_track(columns: dict, references, title: str = ""):
    """Latitude against longitude (unwrapped across the date line) of the run and the
    references; near a pole, the track in a polar plane (x, y = (90 - lat) cos, sin lon)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 6.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    lat = np.asarray(columns["latitude_deg"], dtype=float)
    polar = float(np.min(np.abs(90.0 - np.abs(lat)))) < 1.0

    def xy(lat_, lon_):
        if polar:
            r = 90.0 - np.abs(lat_)
            return r * np.cos(np.radians(lon_)), r * np.sin(np.radians(lon_))
        return np.degrees(np.unwrap(np.radians(lon_))), lat_

    for k, ref in enumerate(references):
        if "latitude_deg" in ref.columns and "longitude_deg" in ref.columns:
            x, y = xy(ref.columns["latitude_deg"], ref.columns["longitude_deg"])
            ax.plot(x, y, color=COLOURS[k % len(COLOURS)], lw=1.2, label=f"NASA {ref.label}")
    x, y = xy(lat, np.asarray(columns["longitude_deg"], dtype=float))
    ax.plot(x, y, "k--", lw=1.2, label="flightctl")
    ax.plot(x[:1], y[:1], "ko", mfc="none", label="start")
    if polar:
        ax.plot(0.0, 0.0, "k+", ms=12, label="pole")
        ax.set_xlabel("(90 - |lat|) cos(lon) [deg]")
        ax.set_ylabel("(90 - |lat|) sin(lon) [deg]")
    else:
        ax.set_xlabel("longitude [deg] (unwrapped)")
        ax.set_ylabel("latitude [deg]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig


def figure_bytes(fig) -> bytes:
    """A figure as PNG bytes (for atomic writing)."""
    import io

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    return buf.getvalue()
