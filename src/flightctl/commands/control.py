"""``flightctl simulate`` and ``flightctl reproduce``: the paper's controllers flying the F-16."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

from flightctl.commands import UsageError, emit_json, write_atomic


def register(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="fly a scenario with one of the paper's controllers",
        description="Fly a scenario (default: the paper's Sec. V) with a "
        "controller; the defaults are the paper's.",
    )
    p.add_argument(
        "--controller",
        default="backstepping",
        choices=("backstepping", "adaptive", "two-timescale"),
    )
    p.add_argument(
        "--modeling-error",
        default="none",
        metavar="{none,paper,FILE.toml}",
        help="the controller's moment-model error (default: none)",
    )
    p.add_argument("--scenario", default="paper", metavar="paper|FILE.toml")
    p.add_argument(
        "--plant-aero",
        default="morelli",
        choices=("morelli", "tables"),
        help="the truth's aerodynamics (the controller always uses Morelli)",
    )
    p.add_argument(
        "--actuators",
        action="store_true",
        help="first-order actuators with position and rate limits",
    )
    p.add_argument(
        "--speed-mode",
        default="autothrottle",
        choices=("autothrottle", "fixed_throttle", "frozen_v"),
    )
    p.add_argument(
        "--control-mode",
        default="sampled",
        choices=("sampled", "continuous"),
        help="controller held over each step (default) or inside every RK4 stage",
    )
    p.add_argument(
        "--control-rate-hz",
        type=float,
        default=None,
        help="sampled mode: controller rate [Hz] (default: every step, 1/dt); "
        "1/dt must be a whole multiple of it",
    )
    p.add_argument(
        "--adaptive-form",
        default="R1",
        choices=("R1", "R2", "literal"),
        help="Theorem 2 as corrected (R1, default), R2, or as printed (literal)",
    )
    p.add_argument(
        "--nn-inputs",
        default="states",
        choices=("states", "states+u"),
        help="network inputs: alpha, beta, phi, p, q, r (+ previous deflections)",
    )
    p.add_argument("--hidden", type=int, default=10, help="hidden units N2 (default 10)")
    p.add_argument(
        "--include-vdot-term",
        action="store_true",
        help="add -(dx2d/dV) V_dot to A (the paper neglects it)",
    )
    p.add_argument("--dt-s", type=float, default=0.005, help="RK4 step [s] (default 0.005)")
    p.add_argument(
        "--duration-s", type=float, default=None, help="flight time [s] (default: the scenario's)"
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="write trajectory.csv, response.png and summary.json here",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(handler=_simulate)

    r = sub.add_parser(
        "reproduce",
        help="the paper's Sec. V: Figs. 3 and 4, Table 1, report",
        description="Reproduce Lee & Kim (2001) Sec. V in one go.",
    )
    r.add_argument(
        "--out",
        default="reproduce_out",
        metavar="DIR",
        help="output folder (default: reproduce_out)",
    )
    r.add_argument("--dt-s", type=float, default=0.005, help="RK4 step [s] (default 0.005)")
    r.add_argument("--json", action="store_true", help="print summary.json on stdout")
    r.set_defaults(handler=_reproduce)


def _positive(value, name: str) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise UsageError(f"{name} must be a positive number of seconds, got {value}")


def _control_period(args) -> int:
    if args.control_rate_hz is None:
        return 1
    rate = args.control_rate_hz
    if not (math.isfinite(rate) and rate > 0):
        raise UsageError(f"--control-rate-hz must be a positive number, got {rate}")
    if args.control_mode != "sampled":
        raise UsageError("--control-rate-hz needs --control-mode sampled")
    n = 1.0 / (rate * args.dt_s)
    if n < 1 - 1e-9 or abs(n - round(n)) > 1e-6:
        raise UsageError(
            f"--control-rate-hz {rate:g} must divide the step rate 1/dt = "
            f"{1 / args.dt_s:g} Hz by a whole number"
        )
    return int(round(n))


def _check_out(out) -> None:
    if out is not None and Path(out).exists() and not Path(out).is_dir():
        raise UsageError(f"--out {out} exists and is not a folder")


def _config_from_args(args):
    from flightctl.control.backstepping import BacksteppingGains
    from flightctl.control.neural import AdaptiveGains
    from flightctl.model.actuators import Actuators
    from flightctl.model.aero import aero_model
    from flightctl.sim.closed_loop import ClosedLoopConfig

    return ClosedLoopConfig(
        controller=args.controller,
        plant_aero=aero_model(args.plant_aero),
        adaptive=AdaptiveGains(form=args.adaptive_form, inputs=args.nn_inputs, hidden=args.hidden),
        gains=BacksteppingGains(include_vdot_term=args.include_vdot_term),
        actuators=Actuators() if args.actuators else None,
        speed_mode=args.speed_mode,
        dt_s=args.dt_s,
        control_mode=args.control_mode,
        control_period_steps=_control_period(args),
    )


def _simulate(args) -> int:
    from flightctl.metrics.tracking import summary
    from flightctl.sim.scenario import scenario
    from flightctl.sim.simulate import execute, setup_run, to_trajectory
    from flightctl.uncertainty.modeling_error import preset

    _positive(args.dt_s, "--dt-s")
    _positive(args.duration_s, "--duration-s")
    _check_out(args.out)
    error = preset(args.modeling_error)
    scen = scenario(args.scenario)
    cfg = _config_from_args(args)
    setup = setup_run(cfg, scen, error.as_array(), args.duration_s)
    zs, outs, wall = execute(cfg, setup)
    traj = to_trajectory(cfg, setup, zs, outs)
    s = summary(traj, wall)
    s.update(
        {
            "modeling_error": error.name,
            "scenario": scen.name,
            "plant_aero": args.plant_aero,
            "dt_s": args.dt_s,
            "alpha_trim_deg": setup.meta["alpha_trim_deg"],
        }
    )
    if args.out:
        from flightctl.plots.response import figure_png, plot_response

        out = Path(args.out)
        png = figure_png(
            plot_response(
                [(traj, args.controller, "-")],
                title=f"{args.controller}, modeling error {error.name}, scenario {scen.name}",
            )
        )
        write_atomic(out / "trajectory.csv", traj.to_csv())
        write_atomic(out / "response.png", png)
        write_atomic(out / "summary.json", json.dumps(s, indent=2) + "\n")
    if args.json:
        emit_json(s)
    else:
        _print_summary(s)
    if traj.diverged:
        print(f"flightctl simulate: {traj.reason}", file=sys.stderr)
        return 1
    return 0


def _print_summary(s: dict) -> None:
    e, r, d = s["max_abs_error_deg"], s["rms_error_deg"], s["max_abs_deflection_deg"]
    status = f"DIVERGED ({s['reason']})" if s["diverged"] else "ok"
    print(
        f"{s['controller']} | modeling error {s['modeling_error']} | scenario {s['scenario']}"
        f" | {s['steps']} steps of {s['dt_s'] * 1e3:g} ms | {status}"
    )
    print(f"  trim alpha            {s['alpha_trim_deg']:.4f} deg")
    print(
        f"  max |error| [deg]     alpha {e['alpha']:.3f}  beta {e['beta']:.3f}  phi {e['phi']:.3f}"
    )
    print(
        f"  rms error   [deg]     alpha {r['alpha']:.3f}  beta {r['beta']:.3f}  phi {r['phi']:.3f}"
    )
    print(
        f"  max |deflection| [deg] elevator {d['elevator']:.2f}  aileron {d['aileron']:.2f}"
        f"  rudder {d['rudder']:.2f}"
    )
    print(f"  wall time             {s['wall_time_s'] * 1e3:.1f} ms")


def _reproduce(args) -> int:
    from flightctl.report.reproduce import reproduce

    _positive(args.dt_s, "--dt-s")
    _check_out(args.out)
    out = Path(args.out)

    def progress(msg):
        if not args.json:
            print(f"  {msg}", file=sys.stderr)

    result = reproduce(out, dt_s=args.dt_s, progress=progress)
    if args.json:
        emit_json(result)
        return 0
    print(f"Lee & Kim (2001) Sec. V reproduced in {result['wall_time_s']:.1f} s -> {out}/")
    print(f"  trim alpha {result['alpha_trim_deg']:.4f} deg (paper 2.659)")
    for c in result["claims"]:
        print(f"  [{'ok' if c['holds'] else 'NO'}] {c['claim']}: {c['ours']}")
    print("  files: fig3.png fig4.png table1.json table1.md summary.json report.md")
    return 0 if all(c["holds"] for c in result["claims"]) else 1
