"""Plant subcommands: ``trim``, ``derivative`` and ``linearize``.

Thin: parse the flags, validate them (one-line ``UsageError`` naming the flag and its accepted
range), call ``flightctl.analysis.trim`` / ``flightctl.model`` / ``flightctl.analysis.linearize``,
format the answer. Units at this edge are those of the flag names; state and input values are in
the package units (ft, ft/s, rad, rad/s, percent, throttle 0..1); text output shows angles in deg.
The checks the library makes itself (xcg, the ``--out`` suffix) are the library's: its
``ValueError`` becomes a ``UsageError`` naming the flag.

The library is imported inside the functions, and ``flightctl.analysis.trim`` (SciPy) only after
the flags are checked: the parser of a command is built on every start of ``flightctl`` that
runs it, and a one-line answer to bad input should not wait for SciPy.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from dataclasses import replace

from flightctl.commands import UsageError, check_out_file, emit_json

MAX_SPEED_FPS = 3000.0
"""largest --speed-fps accepted [ft/s] (about Mach 2.7 at sea level): beyond it the trim's
dynamic pressure is meaningless for the subsonic F-16 data (and overflows near 1e154)"""
_ANGLES = ("alpha", "beta", "phi", "theta", "psi")
_RATES = ("p", "q", "r")
_SURFACES = ("elevator", "aileron", "rudder")
_RATE_UNIT = {
    "ft/s": "ft/s^2",
    "rad": "rad/s",
    "rad/s": "rad/s^2",
    "ft": "ft/s",
    "percent": "percent/s",
}
# argparse (before 3.13) takes "-1e-3" or "-inf" for an option; accept every negative float.
_NEGATIVE_NUMBER = re.compile(
    r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|infinity|nan)$", re.IGNORECASE
)


# ----------------------------------------------------------------------------- argument parsing
def _number(accepted: str):
    """argparse type: a float; range checks come later, with the flag's accepted range."""

    def parse(text: str) -> float:
        try:
            return float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a number ({accepted}), got {text!r}"
            ) from None

    return parse


def _add_plant_flags(p: argparse.ArgumentParser) -> None:
    from flightctl.model.aero import AERO_MODELS
    from flightctl.model.atmosphere import ATMOSPHERES

    p._negative_number_matcher = _NEGATIVE_NUMBER  # see _NEGATIVE_NUMBER
    p.add_argument(
        "--aero",
        choices=AERO_MODELS,
        default="morelli",
        help="aerodynamic model: Morelli (1998) polynomials, S&L tables or the DAVE-ML F-16 of "
        "NASA's check cases (default: morelli)",
    )
    p.add_argument(
        "--xcg",
        type=_number("0 < xcg < 1"),
        default=0.35,
        help="c.g. position, fraction of the mean chord, in (0, 1) (default: 0.35)",
    )
    p.add_argument(
        "--atmosphere",
        choices=tuple(ATMOSPHERES),
        default="us76",
        help="US-1976 standard atmosphere or the S&L adc law (default: us76)",
    )
    p.add_argument("--json", action="store_true", help="machine-readable output on stdout")


def _add_trim_flags(p: argparse.ArgumentParser) -> None:
    _add_plant_flags(p)
    p.add_argument(
        "--speed-fps",
        type=_number("ft/s, > 0"),
        required=True,
        help=f"true airspeed [ft/s], in (0, {MAX_SPEED_FPS:g}]",
    )
    p.add_argument(
        "--altitude-ft",
        type=_number("ft"),
        required=True,
        help="altitude [ft], within the atmosphere model's range",
    )
    kind = p.add_mutually_exclusive_group()
    kind.add_argument(
        "--climb-deg", type=_number("deg, -90 to 90"), help="flight-path angle [deg], in (-90, 90)"
    )
    kind.add_argument(
        "--turn-rate-rps",
        type=_number("rad/s"),
        help="coordinated turn rate [rad/s], positive right",
    )
    kind.add_argument(
        "--pull-up-rate-rps", type=_number("rad/s"), help="pull-up pitch rate [rad/s]"
    )


def build(name: str, p: argparse.ArgumentParser) -> None:
    """Fill in the parser of ``trim``, ``derivative`` or ``linearize``."""
    {"trim": _build_trim, "derivative": _build_derivative, "linearize": _build_linearize}[name](p)


def _build_trim(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Trim the F-16 (Stevens & Lewis Sec. 3.6): level flight, a climb, a coordinated turn "
        "or a pull-up. Exit code 1 when it does not trim."
    )
    _add_trim_flags(p)
    p.set_defaults(handler=run_trim)


def _build_derivative(p: argparse.ArgumentParser) -> None:
    p.description = (
        "Time derivative of the 13 states (alt rate positive up) at --state and --input, "
        "in the package units."
    )
    _add_plant_flags(p)
    p.add_argument(
        "--state",
        nargs="+",
        required=True,
        metavar="X",
        help="13 numbers: vt [ft/s], alpha, beta, phi, theta, psi [rad], "
        "p, q, r [rad/s], north, east, alt [ft], power [percent] "
        "(space or comma separated)",
    )
    p.add_argument(
        "--input",
        nargs="+",
        required=True,
        metavar="U",
        help="4 numbers: throttle [0..1], elevator, aileron, rudder [rad]",
    )
    p.set_defaults(handler=run_derivative)


def _build_linearize(p: argparse.ArgumentParser) -> None:
    p.description = "Trim, then linearise exactly (CasADi Jacobians): A, B, C, D and the modes."
    _add_trim_flags(p)
    p.add_argument(
        "--out", metavar="FILE", help="write A, B, C, D, names and units to FILE (.npz or .json)"
    )
    p.add_argument(
        "--outputs",
        default="nz",
        metavar="NAMES",
        help="comma-separated outputs for C, D: state names and/or nz, ny (default: nz)",
    )
    p.set_defaults(handler=run_linearize)


# ----------------------------------------------------------------------------- validation
def _finite(name: str, value: float, accepted: str) -> float:
    if not math.isfinite(value):
        raise UsageError(f"{name} = {value} is not finite; accepted: {accepted}")
    return value


def _flag_error(exc: ValueError, field: str, flag: str) -> UsageError:
    """The library's one-line error about ``field``, with the field's name (bare or dotted, as in
    ``params.xcg``) replaced by the flag's, or the flag put in front when the message does not
    name the field."""
    text = str(exc)
    named = re.sub(rf"(?<![-\w.])(?:\w+\.)*{re.escape(field)}(?!\w)", flag, text, count=1)
    return UsageError(named if named != text else f"{flag}: {text}")


def _plant(args):
    """The F16 plant named by --aero, --atmosphere, --xcg (validated by the library)."""
    from flightctl.model.aero import aero_model
    from flightctl.model.atmosphere import ATMOSPHERES
    from flightctl.model.dynamics import F16
    from flightctl.model.params import f16_params

    try:
        params = f16_params(xcg=args.xcg)
    except ValueError as exc:
        raise _flag_error(exc, "xcg", "--xcg") from None
    return F16(aero=aero_model(args.aero), atmosphere=ATMOSPHERES[args.atmosphere], params=params)


def _condition(args, plant):
    """The TrimCondition of the trim flags (validated before the slow imports)."""
    speed = _finite("--speed-fps", args.speed_fps, "a positive speed in ft/s")
    if speed <= 0.0:
        raise UsageError(f"--speed-fps = {speed:g} must be a positive speed in ft/s")
    if speed > MAX_SPEED_FPS:
        raise UsageError(
            f"--speed-fps = {speed:g} is too fast for the F-16 model: accepted 0 < speed <= "
            f"{MAX_SPEED_FPS:g} ft/s"
        )
    alt = _finite("--altitude-ft", args.altitude_ft, "an altitude in ft")
    lo, hi = plant.atmosphere.altitude_range_ft
    if not lo <= alt <= hi:
        raise UsageError(
            f"--altitude-ft = {alt:g} is outside the {plant.atmosphere.name} "
            f"atmosphere: accepted {lo:g} to {hi:.0f} ft"
        )
    climb = 0.0
    if args.climb_deg is not None:
        climb = _finite("--climb-deg", args.climb_deg, "-90 < climb < 90 deg")
        if not -90.0 < climb < 90.0:
            raise UsageError(f"--climb-deg = {climb:g} must lie strictly between -90 and 90 deg")
    turn = 0.0
    if args.turn_rate_rps is not None:
        turn = _finite("--turn-rate-rps", args.turn_rate_rps, "a finite rate in rad/s")
    pull = 0.0
    if args.pull_up_rate_rps is not None:
        pull = _finite("--pull-up-rate-rps", args.pull_up_rate_rps, "a finite rate in rad/s")
    from flightctl.analysis.trim import TrimCondition  # imports SciPy: after validation

    return TrimCondition(
        speed_fps=speed,
        altitude_ft=alt,
        climb_rad=math.radians(climb),
        turn_rate_rps=turn,
        pull_up_rate_rps=pull,
    )


def _vector(flag: str, tokens: list[str], names: tuple[str, ...]) -> list[float]:
    """Numbers of --state / --input, given space- or comma-separated; exactly len(names)."""
    parts = [t for tok in tokens for t in tok.replace(",", " ").split()]
    if len(parts) != len(names):
        raise UsageError(
            f"{flag} takes exactly {len(names)} numbers ({', '.join(names)}), got {len(parts)}"
        )
    values = []
    for name, text in zip(names, parts, strict=True):
        try:
            v = float(text)
        except ValueError:
            raise UsageError(f"{flag}: {name} = {text!r} is not a number") from None
        if not math.isfinite(v):
            raise UsageError(f"{flag}: {name} = {text} is not finite; accepted: a finite number")
        values.append(v)
    return values


# ----------------------------------------------------------------------------- formatting
def _fmt_state(name: str, value: float, unit: str) -> str:
    if name in _ANGLES:
        return f"  {name:<9s}{math.degrees(value):14.6f} deg    ({value:.8g} rad)"
    if name in _RATES:
        return f"  {name:<9s}{math.degrees(value):14.6f} deg/s  ({value:.8g} rad/s)"
    return f"  {name:<9s}{value:14.6f} {unit}"


def _fmt_input(name: str, value: float) -> str:
    if name in _SURFACES:
        return f"  {name:<9s}{math.degrees(value):14.6f} deg    ({value:.8g} rad)"
    return f"  {name:<9s}{value:14.6f} (0..1)"


def _condition_text(cond, args) -> str:
    what = {
        "level": "level flight",
        "climb": f"climb at {math.degrees(cond.climb_rad):g} deg",
        "turn": f"coordinated turn at {cond.turn_rate_rps:g} rad/s",
        "pull-up": f"pull-up at {cond.pull_up_rate_rps:g} rad/s",
    }[cond.kind]
    return (
        f"{what}, {cond.speed_fps:g} ft/s, {cond.altitude_ft:g} ft "
        f"(aero {args.aero}, atmosphere {args.atmosphere}, xcg {args.xcg:g})"
    )


def _condition_json(cond, args) -> dict:
    return {
        "kind": cond.kind,
        "speed_fps": cond.speed_fps,
        "altitude_ft": cond.altitude_ft,
        "climb_deg": math.degrees(cond.climb_rad),
        "turn_rate_rps": cond.turn_rate_rps,
        "pull_up_rate_rps": cond.pull_up_rate_rps,
        "aero": args.aero,
        "atmosphere": args.atmosphere,
        "xcg": args.xcg,
    }


def _trim_json(result, plant, args) -> dict:
    from flightctl.model.state import INPUT_UNITS, STATE_UNITS

    out = {
        "converged": bool(result.converged),
        "residual": float(result.residual),
        "state": result.state_dict() if result.converged else None,
        "input": result.input_dict() if result.converged else None,
        "message": result.message,
        "at_bounds": list(result.at_bounds),
        "warnings": list(result.warnings) if result.converged else [],
        "residuals": dict(result.residuals),
        "condition": _condition_json(result.condition, args),
        "units": {
            "state": dict(zip(result.state_dict(), STATE_UNITS, strict=True)),
            "input": dict(zip(result.input_dict(), INPUT_UNITS, strict=True)),
        },
    }
    if result.converged:
        out["thrust_lbf"] = float(plant.thrust(result.state))
    else:
        # Not a trim: the closest point the solver reached, for diagnosis only.
        out["closest"] = {
            "state": result.state_dict(),
            "input": result.input_dict(),
            "warnings": list(result.warnings),
        }
    return out


def _print_trim(result, plant, args) -> None:
    from flightctl.model.state import STATE_UNITS

    print(f"trim: {_condition_text(result.condition, args)}")
    print(f"converged: yes (max |residual| {result.residual:.2e})")
    print("state:")
    for (name, value), unit in zip(result.state_dict().items(), STATE_UNITS, strict=True):
        print(_fmt_state(name, value, unit))
    print("input:")
    for name, value in result.input_dict().items():
        print(_fmt_input(name, value))
    print(f"thrust: {float(plant.thrust(result.state)):.2f} lbf")


def _solve_trim(args):
    """(plant, condition, TrimResult) for the trim flags."""
    plant = _plant(args)
    cond = _condition(args, plant)
    from flightctl.analysis.trim import trim

    try:
        return plant, cond, trim(plant, cond)
    except ValueError as exc:  # the solver's own complaints name no flag
        raise UsageError(
            f"--speed-fps {cond.speed_fps:g}, --altitude-ft {cond.altitude_ft:g}: cannot "
            f"trim there ({exc})"
        ) from None


def _warn(notes) -> None:
    for note in notes:
        print(f"warning: {note}", file=sys.stderr)


# ----------------------------------------------------------------------------- handlers
def run_trim(args) -> int:
    plant, _, result = _solve_trim(args)
    if args.json:
        emit_json(_trim_json(result, plant, args))
    elif result.converged:
        _print_trim(result, plant, args)
    if not result.converged:
        print(f"flightctl trim: {result.message}", file=sys.stderr)
        return 1
    _warn(result.warnings)
    return 0


def run_derivative(args) -> int:
    import numpy as np

    from flightctl.model.dynamics import state_derivative
    from flightctl.model.state import INPUT_NAMES, STATE_NAMES, STATE_UNITS, X

    x = np.array(_vector("--state", args.state, STATE_NAMES))
    u = np.array(_vector("--input", args.input, INPUT_NAMES))
    if x[X.VT] <= 0.0:
        raise UsageError(
            f"--state: vt = {x[X.VT]:g} must be a positive speed in ft/s "
            "(the equations divide by it)"
        )
    plant = _plant(args)
    from flightctl.analysis.trim import envelope_warnings  # imports SciPy: after validation

    notes = envelope_warnings(plant, x, u)
    xdot = state_derivative(x, u, plant)
    if not np.all(np.isfinite(xdot)):
        bad = [n for n, v in zip(STATE_NAMES, xdot, strict=True) if not math.isfinite(v)]
        raise UsageError(
            f"--state/--input: the derivative is not finite ({', '.join(bad)}); "
            "check the state (theta = +-90 deg is singular)"
        )
    deriv = {n: float(v) for n, v in zip(STATE_NAMES, xdot, strict=True)}
    if args.json:
        units = {n: _RATE_UNIT[u_] for n, u_ in zip(STATE_NAMES, STATE_UNITS, strict=True)}
        emit_json({"derivative": deriv, "warnings": notes, "units": units})
    else:
        print(
            f"state derivative (aero {args.aero}, atmosphere {args.atmosphere}, xcg {args.xcg:g}):"
        )
        for (name, value), unit in zip(deriv.items(), STATE_UNITS, strict=True):
            if name in _ANGLES:
                print(
                    f"  {name + '_dot':<11s}{value:16.8g} rad/s    "
                    f"({math.degrees(value):.6g} deg/s)"
                )
            elif name in _RATES:
                print(
                    f"  {name + '_dot':<11s}{value:16.8g} rad/s^2  "
                    f"({math.degrees(value):.6g} deg/s^2)"
                )
            else:
                print(f"  {name + '_dot':<11s}{value:16.8g} {_RATE_UNIT[unit]}")
    _warn(notes)
    return 0


def run_linearize(args) -> int:
    from flightctl.analysis.linearize import check_outputs, file_format, linearize

    out = check_out_file(args.out, "--out")  # before the trim: a bad place fails at once
    if out is not None:
        try:
            file_format(out)
        except ValueError as exc:
            raise UsageError(f"--out {exc}") from None
    try:
        names = check_outputs(n.strip() for n in args.outputs.split(",") if n.strip())
    except ValueError as exc:
        raise UsageError(f"--outputs: {exc}") from None
    plant, _, result = _solve_trim(args)
    if not result.converged:
        if args.json:
            emit_json(_trim_json(result, plant, args))
        print(f"flightctl linearize: {result.message}", file=sys.stderr)
        return 1
    lin = linearize(plant, result.state, result.input, output_names=names)
    lin = replace(lin, meta={"trim": _trim_json(result, plant, args)})
    if out is not None:
        lin.save(out)
    if args.json:
        record = lin.to_dict()
        if out is not None:
            record["out"] = str(out)
        emit_json(record)
    else:
        _print_linear(lin, result, args, out)
    _warn(result.warnings)
    return 0


def _print_linear(lin, result, args, out) -> None:
    import numpy as np

    from flightctl.model.state import U, X

    x, u = result.state, result.input
    print(f"linearised about the trim: {_condition_text(result.condition, args)}")
    print(
        f"  alpha {math.degrees(x[X.ALPHA]):.4f} deg, theta "
        f"{math.degrees(x[X.THETA]):.4f} deg, throttle {u[U.THROTTLE]:.4f}, elevator "
        f"{math.degrees(u[U.ELEVATOR]):.4f} deg (max |residual| {result.residual:.1e})"
    )
    for label, names, units in (
        ("states: ", lin.state_names, lin.state_units),
        ("inputs: ", lin.input_names, lin.input_units),
        ("outputs:", lin.output_names, lin.output_units),
    ):
        if names:
            pairs = zip(names, units, strict=True)
            print(f"{label} " + ", ".join(f"{n} [{u}]" for n, u in pairs))
    eig = np.linalg.eigvals(lin.a)
    eig = eig[np.argsort(eig.real)]
    print("eigenvalues of A:")
    for e in eig:
        print(f"  {e.real:12.6f} {'+' if e.imag >= 0 else '-'} {abs(e.imag):.6f}j")
    if out is not None:
        print(
            f"A {lin.a.shape}, B {lin.b.shape}, C {lin.c.shape}, D {lin.d.shape} written to {out}"
        )
    else:
        with np.printoptions(precision=4, suppress=False, linewidth=160):
            print("A =")
            print(lin.a)
            print("B =")
            print(lin.b)
            if lin.output_names:
                print("C =")
                print(lin.c)
                print("D =")
                print(lin.d)
