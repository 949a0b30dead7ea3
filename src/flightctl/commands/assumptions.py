"""The ``check-assumptions`` subcommand: Lemma 1 and Assumptions 5-7 of Lee & Kim (2001).

Thin: parse and validate the flags (one-line ``UsageError`` naming the flag and its accepted
range), call ``flightctl.report.assumptions.check_assumptions``, print text or JSON.

Exit code: 0 whenever the checks were evaluated, whether or not every assumption holds. A
failed assumption is a result, not an error: it is reported in the ``holds`` flags (and
``all_hold``) of the JSON and as ``FAILS`` in the text. 2 for bad input.
"""

from __future__ import annotations

import argparse
import math

from flightctl.commands import UsageError, emit_json

THETA_MAX_LIMIT_DEG = 89.0
"""--theta-max-deg must stay below 90 deg (tan theta); accepted range (0, 89]"""


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def build(name: str, p) -> None:
    """Fill in the parser of ``check-assumptions``."""
    from flightctl.analysis.assumptions import EnvelopeGrid

    d = EnvelopeGrid()
    p.description = (
        "Evaluate Lemma 1 (g1 invertible), Assumption 5 (c_g1a c_g1^-1 < 1; the paper: < "
        "0.13), Assumption 6 (g2 invertible) and Assumption 7 (h1 u negligible) along the "
        "paper's manoeuvre (a backstepping run, exact model) and over an (alpha, beta, theta) "
        "envelope grid at the scenario's airspeed and altitude. Exit code 0 when evaluated "
        "(see the holds flags), 2 for bad input."
    )
    p.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    p.add_argument(
        "--scenario",
        default="paper",
        metavar="paper|FILE.toml",
        help="the manoeuvre to fly and the envelope's flight condition (default: paper)",
    )
    p.add_argument(
        "--alpha-range-deg",
        nargs=2,
        type=_number,
        metavar=("LO", "HI"),
        default=list(d.alpha_deg),
        help="envelope alpha range [deg], within the aero data "
        f"(default: {d.alpha_deg[0]:g} {d.alpha_deg[1]:g})",
    )
    p.add_argument(
        "--beta-range-deg",
        nargs=2,
        type=_number,
        metavar=("LO", "HI"),
        default=list(d.beta_deg),
        help="envelope beta range [deg], within the aero data "
        f"(default: {d.beta_deg[0]:g} {d.beta_deg[1]:g})",
    )
    p.add_argument(
        "--theta-max-deg",
        type=_number,
        default=d.theta_max_deg,
        metavar="T",
        help=f"envelope pitch range |theta| <= T [deg], 0 < T <= "
        f"{THETA_MAX_LIMIT_DEG:g} (default: {d.theta_max_deg:g})",
    )
    p.add_argument(
        "--grid-step-deg",
        type=_number,
        default=d.step_deg,
        metavar="S",
        help=f"largest grid spacing in alpha, beta, theta [deg], > 0 (default: {d.step_deg:g})",
    )
    p.set_defaults(handler=run_check_assumptions)


def _range(flag: str, pair, lo_rad: float, hi_rad: float) -> tuple[float, float]:
    # The data ranges are stored in rad, rounded (Morelli's -10 deg is -0.1745 rad): compare
    # at 0.01 deg, and quote the range to 0.1 deg.
    lo_ok, hi_ok = round(math.degrees(lo_rad), 1), round(math.degrees(hi_rad), 1)
    accepted = f"{lo_ok:g} <= LO < HI <= {hi_ok:g} deg (the aero model's data)"
    lo, hi = pair
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise UsageError(f"{flag} {lo:g} {hi:g} is not finite; accepted: {accepted}")
    tol = 0.01
    if not lo < hi:
        raise UsageError(f"{flag} {lo:g} {hi:g}: LO must be below HI; accepted: {accepted}")
    if not (lo_ok - tol <= lo and hi <= hi_ok + tol):
        raise UsageError(f"{flag} {lo:g} {hi:g} is outside the accepted range: {accepted}")
    return float(lo), float(hi)


def grid_from_args(args, aero):
    """The validated ``EnvelopeGrid`` of the flags (``aero``: the controller's model)."""
    from flightctl.analysis.assumptions import MAX_GRID_POINTS, MIN_GRID_STEP_DEG, EnvelopeGrid

    alpha = _range("--alpha-range-deg", args.alpha_range_deg, *aero.alpha_range_rad)
    beta = _range("--beta-range-deg", args.beta_range_deg, *aero.beta_range_rad)
    t = args.theta_max_deg
    if not (math.isfinite(t) and 0.0 < t <= THETA_MAX_LIMIT_DEG):
        raise UsageError(
            f"--theta-max-deg {t:g} is outside the accepted range: "
            f"0 < T <= {THETA_MAX_LIMIT_DEG:g} deg"
        )
    s = args.grid_step_deg
    if not (math.isfinite(s) and s >= MIN_GRID_STEP_DEG):
        raise UsageError(
            f"--grid-step-deg {s:g} is outside the accepted range: S >= {MIN_GRID_STEP_DEG:g} deg"
        )
    grid = EnvelopeGrid(alpha_deg=alpha, beta_deg=beta, theta_max_deg=float(t), step_deg=float(s))
    if grid.size() > MAX_GRID_POINTS:
        raise UsageError(
            f"--grid-step-deg {s:g} gives {grid.size():.3g} grid points, more than "
            f"{MAX_GRID_POINTS}: use a larger step"
        )
    return grid


def run_check_assumptions(args) -> int:
    # Imported here, not at the top: they pull in the controllers and the simulator, which the
    # parser (built on every start of ``flightctl``, for every subcommand) does not need.
    from flightctl.report.assumptions import check_assumptions
    from flightctl.sim.closed_loop import ClosedLoopConfig
    from flightctl.sim.scenario import scenario as load

    cfg = ClosedLoopConfig()
    grid = grid_from_args(args, cfg.model_aero)
    try:
        sc = load(args.scenario)
    except ValueError as exc:
        raise UsageError(f"--scenario: {exc}") from None
    report = check_assumptions(sc, grid, cfg, scenario_name=args.scenario)
    if args.json:
        emit_json(report.to_dict())
    else:
        print(report.to_text(), end="")
    return 0
