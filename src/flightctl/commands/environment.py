"""``flightctl turbulence``: one draw of the Dryden turbulence an aircraft flies through.

The same draw as a flight's: ``simulate --turbulence FILE --turbulence-seed N`` at that
altitude, airspeed and step flies exactly these gusts (``flightctl.model.turbulence``).
"""

from __future__ import annotations

import argparse
import io
import math

from flightctl.commands import UsageError, check_out_file, emit_json, seed_int, write_atomic

MAX_DURATION_S = 36_000.0
"""longest draw [s] (10 h: 7.2 million rows at the default step)"""


def build(name: str, p) -> None:
    """Fill in the parser of ``turbulence``."""
    from flightctl.model.turbulence import FORMS, LEVELS

    p.description = (
        "Draw the Dryden (or von Karman) turbulence of MIL-F-8785C at a flight condition and "
        "write its gust velocities along the body axes of level flight and its angular rates, "
        "one row per "
        "step: the air a flight with that seed flies through (simulate --turbulence FILE "
        "--turbulence-seed N)."
    )
    p.add_argument("--level", choices=LEVELS, default="moderate", help="MIL-F-8785C level")
    p.add_argument(
        "--form",
        choices=FORMS,
        default="dryden",
        help="the spectra's form (default dryden; von-karman through MIL-HDBK-1797's rational "
        "approximation)",
    )
    p.add_argument("--scale", type=_number, default=1.0, help="factor on the level's intensities")
    p.add_argument("--altitude-ft", type=_number, required=True, help="altitude [ft]")
    p.add_argument("--speed-fps", type=_number, required=True, help="true airspeed [ft/s]")
    p.add_argument("--duration-s", type=_number, required=True, help="length of the draw [s]")
    p.add_argument("--dt-s", type=_number, default=0.005, help="step [s] (default 0.005)")
    p.add_argument("--seed", type=seed_int, default=0, help="the draw's seed (default 0)")
    p.add_argument(
        "--out",
        required=True,
        metavar="FILE.csv",
        help="the CSV: time_s, u_fps, v_fps, w_fps, p_rps, q_rps, r_rps",
    )
    p.add_argument("--json", action="store_true", help="print the draw's statistics as JSON")
    p.set_defaults(handler=_turbulence)


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _turbulence(args) -> int:
    import numpy as np

    from flightctl.model.params import f16_params
    from flightctl.model.turbulence import GUST_CHANNELS, Turbulence, draw_gusts, field_at
    from flightctl.sim.scenario import MAX_SPEED_FPS

    if not 0 <= args.altitude_ft <= 100_000:
        raise UsageError(f"--altitude-ft must be in [0, 100000]; got {args.altitude_ft:g}")
    if not 0 < args.speed_fps <= MAX_SPEED_FPS:
        raise UsageError(f"--speed-fps must be in (0, {MAX_SPEED_FPS:g}]; got {args.speed_fps:g}")
    if not 0 < args.dt_s <= 1.0:
        raise UsageError(f"--dt-s must be in (0, 1]; got {args.dt_s:g}")
    if not 0 < args.duration_s <= MAX_DURATION_S:
        raise UsageError(
            f"--duration-s must be in (0, {MAX_DURATION_S:g}]; got {args.duration_s:g}"
        )
    if not 0 <= args.scale <= 10:
        raise UsageError(f"--scale must be in [0, 10]; got {args.scale:g}")
    steps = int(round(args.duration_s / args.dt_s))
    if steps < 1:
        raise UsageError(f"--duration-s {args.duration_s:g} is shorter than one step")
    out = check_out_file(args.out)
    if not str(out).endswith(".csv"):
        raise UsageError(f"--out {args.out!r} must name a .csv file (e.g. --out gusts.csv)")
    span = f16_params(inertia_constants="exact").b_ft
    field = field_at(
        Turbulence(args.level, args.scale, args.form), args.altitude_ft, args.speed_fps, span
    )
    gusts = draw_gusts(field, args.dt_s, steps, args.seed)
    time_s = np.arange(steps) * args.dt_s
    buf = io.StringIO()
    header = ",".join(("time_s", *GUST_CHANNELS))
    table = np.column_stack([time_s, gusts.T])
    np.savetxt(buf, table, delimiter=",", header=header, comments="", fmt="%.10g")
    write_atomic(out, buf.getvalue())
    stats = {
        "out": str(out),
        "level": args.level,
        "form": args.form,
        "scale": args.scale,
        "altitude_ft": args.altitude_ft,
        "speed_fps": args.speed_fps,
        "dt_s": args.dt_s,
        "steps": steps,
        "seed": args.seed,
        "sigma_fps": dict(zip(("u", "v", "w"), field.sigma_fps)),
        "scale_length_ft": dict(zip(("u", "v", "w"), field.length_ft)),
        "rms": {c: float(np.sqrt(np.mean(g**2))) for c, g in zip(GUST_CHANNELS, gusts)},
    }
    if args.json:
        emit_json(stats)
        return 0
    print(
        f"{args.level} {args.form} turbulence at {args.altitude_ft:g} ft, "
        f"{args.speed_fps:g} ft/s: sigma "
        f"u, v, w = {', '.join(f'{s:.2f}' for s in field.sigma_fps)} ft/s, scale lengths "
        f"{', '.join(f'{v:.0f}' for v in field.length_ft)} ft; {steps} rows -> {out}"
    )
    rms = ", ".join(f"{k} {v:.4g}" for k, v in stats["rms"].items())
    print(f"  rms of the draw: {rms}")
    return 0
