"""``flightctl simulate`` and ``flightctl reproduce``: the paper's controllers flying the F-16."""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

from flightctl.commands import (
    EXIT_DIVERGED,
    UsageError,
    check_out_folder,
    emit_json,
    parse_options,
    same_option,
    seed_int,
    short,
)

# CLI flag -> controller option (a flag given for a controller without that option is an error).
OPTION_FLAGS = {
    "adaptive_form": ("--adaptive-form", "form"),
    "nn_inputs": ("--nn-inputs", "inputs"),
    "hidden": ("--hidden", "hidden"),
    "include_vdot_term": ("--include-vdot-term", "include_vdot_term"),
}


def build(name: str, p) -> None:
    """Fill in the parser of ``simulate``, ``reproduce`` or ``controllers``."""
    {"simulate": _build_simulate, "reproduce": _build_reproduce, "controllers": _build_controllers}[
        name
    ](p)


def _build_simulate(p) -> None:
    from flightctl.control.registry import names
    from flightctl.model.aero import AERO_MODELS
    from flightctl.sim.modes import ControlMode, SpeedMode

    p.description = (
        "Fly a scenario (default: the paper's Sec. V) with a registered controller; the "
        "defaults are the paper's controller, gains and condition. Exit code 0 when the "
        "flight completes, 1 when it diverges (the summary says when and why), 2 for bad input."
    )
    p.add_argument(
        "--controller",
        default=None,
        choices=names(),
        help="the controller (default: the scenario's loop, else backstepping; "
        "'flightctl controllers' lists them)",
    )
    p.add_argument(
        "--gains",
        default=None,
        metavar="FILE.toml",
        help="gains of the run ([gains] table; any subset of the loop's gains, the rest keep "
        "their defaults; 'flightctl controllers' lists them)",
    )
    p.add_argument(
        "--option",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a structural option of the controller (repeatable), e.g. --option hidden=20",
    )
    p.add_argument(
        "--modeling-error",
        default="none",
        metavar="{none,paper,FILE.toml}",
        help="the controller's moment-model error (default: none)",
    )
    p.add_argument(
        "--scenario",
        default="paper",
        metavar="NAME|FILE.toml",
        help="the commands and flight condition: a library scenario ('flightctl scenarios' "
        "lists them) or a scenario file (default: paper, the paper's Sec. V)",
    )
    p.add_argument(
        "--speed-fps",
        type=float,
        default=None,
        help="fly the scenario at this airspeed [ft/s] (trimmed there; default: the scenario's)",
    )
    p.add_argument(
        "--altitude-ft",
        type=float,
        default=None,
        help="fly the scenario at this altitude [ft] (default: the scenario's)",
    )
    p.add_argument(
        "--xcg",
        type=float,
        default=None,
        help="the truth's c.g. [fraction of cbar, 0 < xcg < 1], trimmed there; the "
        "controller's model keeps the nominal 0.35 (default: 0.35)",
    )
    p.add_argument(
        "--plant-aero",
        default=None,
        choices=AERO_MODELS,
        help="the truth's aerodynamics (default: the scenario's loop, else morelli; the "
        "controller uses Morelli unless the scenario's loop says otherwise)",
    )
    p.add_argument(
        "--plant",
        default="flat",
        choices=("flat", "round-earth", "nesc"),
        help="the truth's equations and vehicle: the paper's flat-Earth F-16 (default), the "
        "same F-16 over the rotating WGS-84 Earth, or NASA's DAVE-ML F-16 of the check cases "
        "over it (starting above First Flight airport on a 45 deg course)",
    )
    p.add_argument(
        "--actuators",
        action="store_const",
        const=True,
        default=None,
        help="first-order actuators with position and rate limits",
    )
    p.add_argument(
        "--sensors",
        default=None,
        metavar="FILE.toml",
        help="the controller reads measured states: a [sensors] table as in a campaign spec "
        "(delay_steps, filtered, tau_s, noise_*_rthz densities and bias_* levels; fixed values "
        "only), with sampled control",
    )
    p.add_argument(
        "--noise-seed",
        type=seed_int,
        default=None,
        help="seed of the sensors' noise (default 0; a campaign row's sensor_noise_seed "
        "flies that row's noise)",
    )
    for flag, what in (
        ("--wind", "[wind] table: a steady wind, optionally sheared"),
        ("--turbulence", "[turbulence] table: Dryden turbulence (MIL-F-8785C level and scale)"),
        ("--gusts", "[gusts.NAME] tables: discrete 1-cosine gusts"),
        ("--failures", "[failures.NAME] tables: surface and sensor failures at a time"),
    ):
        p.add_argument(
            flag,
            default=None,
            metavar="FILE.toml",
            help=f"a file holding one {what}, numbers only, as in a campaign spec; over the "
            "scenario's own (see docs/howto/wind-turbulence-failures.md)",
        )
    p.add_argument(
        "--turbulence-seed",
        type=seed_int,
        default=None,
        help="seed of the turbulence (default 0; a campaign row's turbulence_seed flies that "
        "row's air; 'flightctl turbulence --seed' writes the same draw)",
    )
    p.add_argument(
        "--speed-mode",
        default=None,
        choices=SpeedMode.names(),
        help="airspeed held by a PI autothrottle (default), throttle fixed at trim, "
        "V_dot frozen at 0, or the controller's own throttle (a controller that commands it)",
    )
    p.add_argument(
        "--control-mode",
        default=None,
        choices=ControlMode.names(),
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
        default=None,
        choices=("R1", "R2", "literal"),
        help="adaptive: Theorem 2 as corrected (R1, default), R2, or as printed (literal)",
    )
    p.add_argument(
        "--nn-inputs",
        default=None,
        choices=("states", "states+u"),
        help="adaptive: network inputs alpha, beta, phi, p, q, r (+ previous deflections)",
    )
    p.add_argument("--hidden", type=int, default=None, help="adaptive: hidden units N2 (10)")
    p.add_argument(
        "--include-vdot-term",
        action="store_const",
        const=True,
        default=None,
        help="add -(dx2d/dV) V_dot to A (the paper neglects it)",
    )
    p.add_argument(
        "--dt-s",
        type=float,
        default=None,
        help="RK4 step [s] (default: the scenario's loop, else 0.005)",
    )
    p.add_argument(
        "--duration-s", type=float, default=None, help="flight time [s] (default: the scenario's)"
    )
    p.add_argument(
        "--out",
        default=None,
        metavar="DIR",
        help="write trajectory.csv, response.png and summary.json here",
    )
    p.add_argument(
        "--acmi",
        default=None,
        metavar="FILE.acmi",
        help="also write the flight as a Tacview ACMI 2.2 replay (3-D; frames every 0.05 s, "
        "placed around Edwards AFB; see docs/howto/replay-3d.md)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(handler=_simulate)


def _build_reproduce(r) -> None:
    r.description = (
        "Reproduce Lee & Kim (2001) Sec. V in one go: the trim, the runs of Figs. 3 and 4, "
        "Table 1, the ablations and a report of each claim (exit code 0 when it ran; a claim "
        "that does not hold is a finding, listed in report.md)."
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


def _build_controllers(c) -> None:
    c.description = (
        "The controllers flightctl knows (the registry), each with its gains (default, unit, "
        "admissible interval), structural options and bandwidth family (the gains that scale "
        "with the aggressiveness s of the league's equal-effort fronts); the loop's own gains "
        "(command filter, autothrottle) follow."
    )
    c.add_argument("--json", action="store_true", help="print the list as JSON")
    c.set_defaults(handler=_controllers)


def _positive(value, name: str) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise UsageError(f"{name} must be a positive number of seconds, got {value}")


def _at_condition(scen, args):
    """The scenario at ``--speed-fps`` and ``--altitude-ft`` (its alpha commands stay relative
    to the new trim); one-line errors for values out of range."""
    if args.speed_fps is None and args.altitude_ft is None:
        return scen
    from flightctl.sim.scenario import MAX_SPEED_FPS

    v, h = args.speed_fps, args.altitude_ft
    if v is not None and not (math.isfinite(v) and 0 < v <= MAX_SPEED_FPS):
        raise UsageError(f"--speed-fps must be in (0, {MAX_SPEED_FPS:g}] ft/s, got {v}")
    if h is not None and not math.isfinite(h):
        raise UsageError(f"--altitude-ft must be a number of feet, got {h}")
    if scen.initial_state is not None:
        raise UsageError(
            f"scenario {scen.name} starts from its own initial state: --speed-fps and "
            "--altitude-ft apply to a scenario trimmed at its condition"
        )
    return replace(
        scen,
        speed_fps=scen.speed_fps if v is None else v,
        altitude_ft=scen.altitude_ft if h is None else h,
    )


def _at_xcg(cfg, scen, setup, xcg):
    """``setup`` with the truth at c.g. ``xcg`` (trimmed there), as a league condition."""
    if xcg is None:
        return setup
    from flightctl.sim.closed_loop import PLANT_PARAM_NAMES, nominal_plant_params
    from flightctl.sim.simulate import at_cg

    if not (math.isfinite(xcg) and 0 < xcg < 1):
        raise UsageError(f"--xcg must be a fraction of the chord, 0 < xcg < 1, got {xcg}")
    if scen.initial_state is not None:
        raise UsageError(f"scenario {scen.name} starts from its own initial state: no --xcg")
    try:
        setup = at_cg(cfg, scen, setup, xcg)
    except ValueError as exc:
        raise UsageError(f"--xcg {xcg:g}: the truth {exc}") from None
    plant = list(nominal_plant_params(cfg.plant))
    plant[PLANT_PARAM_NAMES.index("xcg")] = float(xcg)
    return replace(setup, params=replace(setup.params, plant_params=tuple(plant)))


def _truth_xcg(cfg, setup) -> float:
    from flightctl.sim.closed_loop import PLANT_PARAM_NAMES, nominal_plant_params

    plant = setup.params.plant_params or nominal_plant_params(cfg.plant)
    return float(plant[PLANT_PARAM_NAMES.index("xcg")])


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


def _check_out(out, command: str) -> None:
    """--out: a folder ``command`` may write (new, empty, or its own earlier run, replaced)."""
    check_out_folder(out, "--out", command=command, replace=True)


def _check_acmi(path) -> None:
    from flightctl.commands import check_out_file

    if path is not None and not str(path).endswith(".acmi"):
        raise UsageError(f"--acmi {path!r} must name a .acmi file (e.g. --acmi flight.acmi)")
    check_out_file(path, "--acmi", command="simulate")


def _controller_options(args) -> dict:
    from flightctl.control.registry import controller_class

    known = controller_class(args.controller).option_names()
    options, given = {}, {}
    for attr, (flag, option) in OPTION_FLAGS.items():
        value = getattr(args, attr)
        if value is None:
            continue
        if option not in known:
            raise UsageError(
                f"{flag} does not apply to controller {args.controller} "
                f"(its options: {', '.join(known) or 'none'})"
            )
        options[option], given[option] = value, f"{flag} {value}"
    for name, value in parse_options(args.option, args.controller, known).items():
        if name in options and not same_option(args.controller, name, options[name], value):
            # two answers to one question: refuse rather than pick one
            raise UsageError(
                f"{given[name]} and --option {name}={short(value)} disagree: give the option once"
            )
        options[name] = value
    return options


def _sensors(args):
    """(Sensors, SensorLevels) of ``--sensors FILE.toml``, or (None, None)."""
    if args.sensors is None:
        if args.noise_seed is not None:
            raise UsageError(
                "--noise-seed needs --sensors FILE.toml (without sensors there is no noise)"
            )
        return None, None
    from flightctl.campaigns.sensor_spec import parse_sensors, sensor_levels
    from flightctl.io import read_toml
    from flightctl.validation import ParameterError

    doc = read_toml(args.sensors, "the sensors file")
    if set(doc) != {"sensors"} or not isinstance(doc["sensors"], dict):
        raise UsageError(
            f"--sensors {args.sensors}: the file must hold one [sensors] table "
            f"(found: {', '.join(sorted(doc)) or 'nothing'})"
        )
    try:
        spec = parse_sensors(doc["sensors"], args.control_mode, args.dt_s)
    except ParameterError as exc:
        if exc.field == "plant.control_mode":
            raise UsageError(str(exc.renamed("--control-mode"))) from None
        raise UsageError(f"--sensors {args.sensors}: {exc}") from None
    sampled = [name for name, d in spec.levels if d.kind != "fixed"]
    if sampled:
        raise UsageError(
            f"--sensors {args.sensors}: {', '.join(sampled)} must be numbers for one flight "
            "(distributions belong in a campaign spec)"
        )
    return spec.structure(), sensor_levels({name: d.value for name, d in spec.levels})


ENVIRONMENT_FLAGS = {
    "wind": "--wind",
    "turbulence": "--turbulence",
    "gusts": "--gusts",
    "failures": "--failures",
}
"""table of a simulate flag's file -> the flag"""


def _environment(args):
    """The ``Environment`` of the --wind, --turbulence, --gusts and --failures files."""
    from flightctl.io import read_toml
    from flightctl.sim.environment import environment, parse_environment
    from flightctl.validation import ParameterError

    doc = {}
    for table, flag in ENVIRONMENT_FLAGS.items():
        path = getattr(args, table)
        if path is None:
            continue
        got = read_toml(path, f"the {table} file")
        if set(got) != {table}:
            raise UsageError(
                f"{flag} {path}: the file must hold the [{table}] table only "
                f"(found: {', '.join(sorted(got)) or 'nothing'})"
            )
        try:
            parse_environment({table: got[table]})
        except ParameterError as exc:
            raise UsageError(f"{flag} {path}: {exc}") from None
        doc[table] = got[table]
    try:
        return environment(parse_environment(doc))
    except ValueError as exc:
        raise UsageError(str(exc)) from None


LOOP_DEFAULTS = {
    "controller": "backstepping",
    "plant_aero": "morelli",
    "actuators": False,
    "speed_mode": "autothrottle",
    "control_mode": "sampled",
    "dt_s": 0.005,
}
"""simulate's loop flags without a value: the scenario's [scenario.loop] value if it has one,
else these"""


def _resolve_loop(args, loop):
    """The loop to fly (a ``LoopSpec``): simulate's loop flags, each left out taken from the
    scenario's loop ``loop`` (None: ``LOOP_DEFAULTS``); that loop's controller options and
    gains apply when the controller is the scenario's."""
    from flightctl.sim.scenario import LoopSpec

    for name, default in LOOP_DEFAULTS.items():
        if getattr(args, name) is None:
            setattr(args, name, getattr(loop, name) if loop is not None else default)
    same = loop is not None and args.controller == loop.controller
    return LoopSpec(
        controller=args.controller,
        options=loop.options if same else (),
        gains=loop.gains if same else (),
        plant_aero=args.plant_aero,
        model_aero=loop.model_aero if loop is not None else "morelli",
        atmosphere=loop.atmosphere if loop is not None else "us76",
        actuators=bool(args.actuators),
        speed_mode=args.speed_mode,
        control_mode=args.control_mode,
        dt_s=args.dt_s,
    )


def _config_from_args(args, loop, scen=None):
    """The closed loop of the flags over ``loop`` (with the outer loops of scenario ``scen``,
    whose gains a ``--gains`` file may then set)."""
    from dataclasses import replace

    from flightctl.control.gain_file import read_gains
    from flightctl.sim.environment import with_environment
    from flightctl.sim.simulate import for_scenario, loop_config

    sensors, levels = _sensors(args)
    options = {**dict(loop.options), **_controller_options(args)}
    cfg = replace(
        loop_config(replace(loop, options=tuple(options.items()))),
        plant=args.plant,
        control_period_steps=_control_period(args),
        sensors=sensors,
        **({"sensor_levels": levels} if levels is not None else {}),
    )
    try:
        cfg = with_environment(cfg, _environment(args))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if scen is not None:
        cfg = for_scenario(cfg, scen)
    if args.gains is None:
        return cfg
    file = read_gains(args.gains)
    if file.controller is not None and file.controller != args.controller:
        raise UsageError(
            f"--gains {args.gains} is for controller {file.controller}, not {args.controller}"
        )
    try:
        return cfg.with_gains(file.gains)
    except ValueError as exc:
        raise UsageError(f"--gains {args.gains}: {exc}") from None


def _monitors(cfg, traj, setup, scen, full) -> dict:
    """The envelope monitor, the scenario's requirement (judged on the uncut run ``full``)
    and, for a hybrid controller, its mode changes (JSON-ready)."""
    from flightctl.metrics.envelope import run_envelope
    from flightctl.metrics.modes import mode_changes
    from flightctl.metrics.requirements import robustness, violated

    env = run_envelope(cfg, traj, setup.params)
    req = None
    if scen.requirement is not None:
        rho = robustness(scen.requirement, cfg, full, setup.params)
        req = {**scen.requirement.to_dict(), "robustness": rho, "violated": violated(rho)}
    return {
        "requirement": req,
        "envelope": {
            "passed": env.passed,
            "violation": env.violation,
            "limits_violated": list(env.limits_violated),
            "robustness": env.robustness,
            "margins": env.margins,
        },
        "mode_changes": [c._asdict() for c in mode_changes(traj, cfg.controller)],
    }


def _simulate(args) -> int:
    from flightctl.io import json_text, non_finite_paths
    from flightctl.metrics.tracking import summary
    from flightctl.sim.scenario import scenario
    from flightctl.sim.simulate import (
        check_memory,
        execute,
        setup_run,
        to_trajectory,
        with_scenario_environment,
    )
    from flightctl.uncertainty.modeling_error import preset

    _positive(args.dt_s, "--dt-s")
    _positive(args.duration_s, "--duration-s")
    _check_out(args.out, "simulate")
    _check_acmi(args.acmi)
    error = preset(args.modeling_error)
    scen = _at_condition(scenario(args.scenario), args)
    loop = _resolve_loop(args, scen.loop)
    cfg = with_scenario_environment(_config_from_args(args, loop, scen), scen)
    if args.turbulence_seed is not None and cfg.turbulence is None:
        raise UsageError(
            "--turbulence-seed needs turbulence (--turbulence FILE.toml, or a scenario with a "
            "[turbulence] table)"
        )
    seed = args.turbulence_seed or 0
    setup = setup_run(cfg, scen, error, args.duration_s, args.noise_seed or 0, seed)
    setup = _at_xcg(cfg, scen, setup, args.xcg)
    # Before anything is built: a run too long or a network too large for the memory.
    check_memory(
        cfg,
        setup.steps,
        files=args.out is not None,
        fix="use a shorter --duration-s, a larger --dt-s or a smaller network (--hidden)",
    )
    zs, outs, wall = execute(cfg, setup)
    traj = to_trajectory(cfg, setup, zs, outs)
    full = to_trajectory(cfg, setup, zs, outs, cut=False) if scen.requirement else traj
    s = summary(traj, wall)
    s.update(
        {
            "gains": cfg.gains(),
            "options": {k: str(getattr(cfg.controller, k)) for k in cfg.controller.option_names()},
            "modeling_error": error.name,
            "scenario": scen.name,
            "speed_fps": scen.speed_fps,
            "altitude_ft": scen.altitude_ft,
            "xcg": _truth_xcg(cfg, setup),
            "plant_aero": args.plant_aero,
            "dt_s": args.dt_s,
            "alpha_trim_deg": setup.meta["alpha_trim_deg"],
            "sensors": None
            if cfg.sensors is None
            else {
                "delay_steps": cfg.sensors.delay_steps,
                "filtered": cfg.sensors.filtered,
                "noise_seed": args.noise_seed or 0,
            },
            "environment": _environment_summary(cfg, seed),
            "lyapunov": _lyapunov(cfg, traj, error) if cfg.controller.tracks_commands else {},
            "tracks_commands": cfg.controller.tracks_commands,
            **_monitors(cfg, traj, setup, scen, full),
        }
    )
    # JSON has no NaN: a non-finite number is null, and the document says which and why.
    s["non_finite"] = non_finite_paths(s)
    s["status"] = "diverged" if traj.diverged else "completed"
    if args.out:
        from flightctl.io import OutputFolder
        from flightctl.plots.response import figure_png, plot_response

        png = figure_png(
            plot_response(
                [(traj, args.controller, "-")],
                title=f"{args.controller}, modeling error {error.name}, scenario {scen.name}",
            )
        )
        # Locked and checked again (another run may have taken the folder meanwhile).
        with OutputFolder(args.out, "simulate", replace=True) as folder:
            folder.write("trajectory.csv", traj.to_csv())
            folder.write("response.png", png)
            folder.write("summary.json", json_text(s))
    if args.acmi:
        from flightctl.report.acmi import write_acmi

        write_acmi(
            args.acmi,
            [(traj, args.controller)],
            title=f"{args.controller}, modeling error {error.name}, scenario {scen.name}",
        )
    if args.json:
        emit_json(s)
    else:
        _print_summary(s)
    if traj.diverged:
        print(f"flightctl simulate: {traj.reason}", file=sys.stderr)
        return EXIT_DIVERGED
    return 0


def _f(value, spec: str) -> str:
    """``value`` formatted by ``spec``; "-" for a number the run did not produce."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return format(value, spec)


def _environment_summary(cfg, turbulence_seed: int) -> dict:
    """The wind, turbulence, gusts and failures flown (SI numbers, angles in deg)."""
    import dataclasses
    import math

    def plain(record):
        out = {}
        for k, v in dataclasses.asdict(record).items():
            if k.endswith("_rad") and v is not None:
                k, v = k[: -len("_rad")] + "_deg", math.degrees(v)
            if isinstance(v, float) and not math.isfinite(v):
                v = None  # a dropout to the end of the flight
            out[k] = str(v) if not isinstance(v, (int, float, str, type(None))) else v
        return out

    out: dict = {}
    if cfg.wind is not None:
        out["wind"] = plain(cfg.wind)
    if cfg.turbulence is not None:
        out["turbulence"] = {**plain(cfg.turbulence), "seed": turbulence_seed}
    if cfg.gusts:
        out["gusts"] = [plain(g) for g in cfg.gusts]
    if cfg.failures is not None:
        out["failures"] = {n: plain(f) for n, f in (*cfg.failures.surfaces, *cfg.failures.sensors)}
    return out


def _print_summary(s: dict) -> None:
    e, r, d = s["max_abs_error_deg"], s["rms_error_deg"], s["max_abs_deflection_deg"]
    status = f"DIVERGED ({s['reason']})" if s["diverged"] else "ok"
    print(
        f"{s['controller']} | modeling error {s['modeling_error']} | scenario {s['scenario']}"
        f" | {s['steps']} steps of {s['dt_s'] * 1e3:g} ms | {status}"
    )
    print(f"  trim alpha            {s['alpha_trim_deg']:.4f} deg")
    if s["tracks_commands"]:
        print(
            f"  max |error| [deg]     alpha {_f(e['alpha'], '.3f')}  beta {_f(e['beta'], '.3f')}  "
            f"phi {_f(e['phi'], '.3f')}"
        )
        print(
            f"  rms error   [deg]     alpha {_f(r['alpha'], '.3f')}  beta {_f(r['beta'], '.3f')}  "
            f"phi {_f(r['phi'], '.3f')}"
        )
    print(
        f"  max |deflection| [deg] elevator {_f(d['elevator'], '.2f')}  aileron "
        f"{_f(d['aileron'], '.2f')}  rudder {_f(d['rudder'], '.2f')}"
    )
    if s["min_altitude_ft"] is not None:
        print(
            f"  lowest altitude       {s['min_altitude_ft']:.2f} ft at {s['min_altitude_s']:.3f} s"
        )
    for c in s["mode_changes"]:
        print(f"  mode                  {c['before']} -> {c['after']} at {c['time_s']:.3f} s")
    req = s["requirement"]
    if req is not None:
        what = f"altitude > {req['floor_ft']:g} ft" if req["kind"] == "altitude" else "envelope"
        status = "VIOLATED" if req["violated"] else "holds"
        print(f"  requirement           {what}: {status}, robustness {req['robustness']!r}")
    env = s["envelope"]
    verdict = "inside" if env["passed"] else f"LEFT {env['violation']}"
    print(f"  envelope (AeroBench)  {verdict}; robustness {env['robustness']:+.4f}")
    ly = s["lyapunov"]
    if "contraction_rho_max" in ly:
        line = (
            f"  Lyapunov              c1 {_f(ly['c1'], '.3f')}  rho max "
            f"{_f(ly['contraction_rho_max'], '.3f')}"
        )
        if "d1" in ly:
            d1 = ly["d1"]
            inside = d1["fraction_inside"]
            line += (
                f"  V1 max {_f(d1['v1_max'], '.2e')}  in D1 "
                f"{_f(None if inside is None else 100 * inside, '.0f')} %"
            )
        if "d2" in ly:
            inside = ly["d2"]["fraction_certainly_inside"]
            line += f"  certainly in D2 {_f(None if inside is None else 100 * inside, '.0f')} %"
        print(line)
    if s.get("non_finite"):
        print(f"  not finite (null in JSON): {', '.join(s['non_finite'][:6])}")
    print(f"  wall time             {s['wall_time_s'] * 1e3:.1f} ms")


def _lyapunov(cfg, traj, error) -> dict:
    """V1, V2, D1, D2 and the contraction radius along the run (every 5th sample)."""
    from flightctl.metrics.lyapunov import lyapunov_report

    return lyapunov_report(cfg, traj, error, every=5)


def _reproduce(args) -> int:
    from flightctl.progress import Bar
    from flightctl.report.reproduce import ABLATIONS, RUNS, reproduce

    _positive(args.dt_s, "--dt-s")
    _check_out(args.out, "reproduce")
    out = Path(args.out)

    # A bar on a terminal only (never with --json), erased before the result or an error. The
    # library announces each step as it starts: every run, then the effort matching.
    bar = Bar("reproduce", total=len(RUNS) + len(ABLATIONS) + 1, unit="steps", active=not args.json)
    started = []

    def progress(msg):
        bar.update_to(len(started), total=max(bar.total, len(started) + 1), text=msg)
        started.append(msg)

    try:
        result = reproduce(out, dt_s=args.dt_s, progress=progress)
    finally:
        bar.close()
    if args.json:
        emit_json(result)
        return 0
    print(f"Lee & Kim (2001) Sec. V reproduced in {result['wall_time_s']:.1f} s -> {out}/")
    print(f"  trim alpha {result['alpha_trim_deg']:.4f} deg (paper 2.659)")
    for c in result["claims"]:
        print(f"  [{'ok' if c['holds'] else 'NO'}] {c['claim']}: {c['ours']}")
    print(
        "  files: fig3.png fig4.png flightpath.png table1.json table1.md summary.json "
        "report.md report.html"
    )
    # The reproduction ran: a claim that does not hold is a finding (report.md), not a failure,
    # in text mode as in --json.
    return 0


def _controllers(args) -> int:
    from flightctl.control.registry import describe
    from flightctl.sim.closed_loop import ClosedLoopConfig

    loop = ClosedLoopConfig().gains()
    listing = {
        "controllers": describe(),
        "loop_gains": {k: v for k, v in loop.items() if k.startswith(("filter_", "autothrottle_"))},
    }
    if args.json:
        emit_json(listing)
        return 0
    for c in listing["controllers"]:
        if "error" in c:
            print(f"{c['name']}: DOES NOT LOAD: {c['error']}")
            continue
        print(f"{c['name']}: {c['description']}")
        if c["adapts"]:
            protection = c["saturation_protection"] or "none"
            print(f"    adapts online; saturation protection: {protection}")
        for g, d in c["gains"].items():
            print(f"    {g:<10} = {d['default']:<8g} [{d['unit']}] in {d['interval']}: {d['doc']}")
        opts = ", ".join(f"{k} = {v}" for k, v in c["options"].items()) or "none"
        print(f"    options: {opts}")
        fam = c["family"]
        if fam["scaled"]:
            scaled = ", ".join(fam["scaled"])
            print(f"    bandwidth family (aggressiveness s): {scaled} times s; the others fixed")
        else:
            print("    bandwidth family: none declared")
        if fam["why"]:
            print(f"      {fam['why']}")
    print("loop gains (every controller):")
    for g, v in listing["loop_gains"].items():
        print(f"    {g} = {v:g}")
    return 0
