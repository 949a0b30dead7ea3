"""``flightctl tune``: a controller's gains tuned by exact gradients over sampled modeling errors.

Thin: parse the flags, check every input before any work (one line on stderr, exit 2, nothing
written), draw the training and validation samples from the spec, take the output folder
(``flightctl.io.OutputFolder``: locked; new, empty, or a tuning that did not finish), call
``flightctl.tuning.solver.tune``, validate start and tuned gains, write the files
(``flightctl.tuning.report.write_outputs``, each atomically, gains.toml last). When no iterate
meets the bounds there are no gains: exit code 1, one line on stderr, no gains.toml. Progress
goes to stderr only when it is a terminal and ``--json`` is not given.
"""

from __future__ import annotations

import argparse
import time

from flightctl.commands import (
    UsageError,
    check_out_folder,
    emit_json,
    parse_options,
    positive_int,
)


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {text!r}")
    return value


def build(name: str, p) -> None:
    """Fill in the parser of ``tune``."""
    from flightctl.control.registry import tracking_names

    p.description = (
        "Tune the numeric gains of a controller: minimise the mean, CVaR or maximum of a "
        "smooth run cost (tracking error, surface rate, limit penalty) over training samples "
        "drawn from a campaign spec's uncertainty, with SciPy SLSQP and the exact gradients "
        "of the compiled runs, under a bound on the RMS surface-command rate and the surface "
        "limits; then compare start and tuned gains on validation samples of another seed."
    )
    p.add_argument("--controller", required=True, choices=tracking_names(), help="the controller")
    p.add_argument(
        "--spec",
        default="table1",
        metavar="SPEC.toml",
        help="campaign spec whose [uncertainty] the samples are drawn from, and whose [plant] "
        "and [scenario] are flown (default: table1, the README's Table-1 campaign)",
    )
    p.add_argument(
        "--samples", required=True, type=positive_int, metavar="N", help="training samples"
    )
    p.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help="output folder (new or empty; a finished tuning is never overwritten)",
    )
    p.add_argument(
        "--gains", default=None, metavar="START.toml", help="start gains (default: the paper's)"
    )
    p.add_argument(
        "--bounds",
        default=None,
        metavar="FILE.toml",
        help="[bounds] gain = [low, high] (the gains to tune; default: the controller's own, "
        "start/10 .. start*10), [constraints], [cost]",
    )
    p.add_argument(
        "--objective",
        default="mean",
        metavar="mean|cvar:0.9|max",
        help="how the samples' costs are combined (default: mean)",
    )
    p.add_argument(
        "--max-iter", type=positive_int, default=30, metavar="K", help="SLSQP iterations (30)"
    )
    p.add_argument(
        "--max-rms-surface-rate-dps",
        "--max-rms-rate-dps",  # the deprecated spelling, still accepted
        dest="max_rms_surface_rate_dps",
        type=float,
        default=None,
        metavar="X",
        help="bound on the RMS surface-command rate over the training set [deg/s] (default: "
        "the start gains')",
    )
    p.add_argument(
        "--validation-samples",
        type=positive_int,
        default=200,
        metavar="M",
        help="validation samples (default 200)",
    )
    p.add_argument(
        "--validation-seed",
        type=_seed,
        default=None,
        metavar="S",
        help="seed of the validation samples (default: the spec's seed + 1)",
    )
    p.add_argument(
        "--option",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a structural option of the controller (repeatable)",
    )
    p.add_argument(
        "--speed-fps",
        type=float,
        action="append",
        default=None,
        metavar="V",
        help="fly the spec's scenario trimmed at this airspeed [ft/s] (repeatable; with "
        "--altitude-ft the grid of every combination, each condition flying the same "
        "samples; default: the scenario's own condition)",
    )
    p.add_argument(
        "--altitude-ft",
        type=float,
        action="append",
        default=None,
        metavar="H",
        help="... and at this altitude [ft] (repeatable)",
    )
    p.add_argument(
        "--alpha-relative-to-trim",
        action="store_true",
        help="re-base the scenario's alpha commands on each condition's trim (as a league's "
        "alpha_relative_to_trim)",
    )
    p.add_argument(
        "--schedule",
        action="store_true",
        help="tune a gain schedule over dynamic pressure instead of fixed gains: a breakpoint "
        "at each condition's trim qbar, starting from the start gains at each (needs two or "
        "more conditions; a --gains file with a [schedule] table gives any other schedule)",
    )
    p.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="CasADi threads over the samples (default: every core this process may use)",
    )
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(handler=_tune)


class _Progress:
    """The tuning's progress bar on stderr (``flightctl.progress.Bar``): iterations of
    ``max_iter`` with the objective, gradient and effort; only on a terminal, never with
    ``--json``; erased before the result or an error."""

    def __init__(self, active: bool, controller: str, max_iter: int):
        from flightctl.progress import Bar

        self.bar = Bar(f"[tune {controller}] iteration", total=max_iter, active=active)

    def __call__(self, rec: dict) -> None:
        self.bar.update_to(
            int(rec["iteration"]),
            text=f"objective {rec['objective_rel']:.4f} of start  |grad| {rec['grad_norm']:.2e}"
            f"  effort {rec['rms_rate_dps']:.3f}/{rec['effort_limit_dps']:.3f} deg/s",
        )

    def status(self, text: str) -> None:
        self.bar.status(text)

    def close(self) -> None:
        self.bar.close()


def _options(args) -> dict:
    from flightctl.control.registry import controller_class

    known = controller_class(args.controller).option_names()
    return parse_options(args.option, args.controller, known)


def _conditions(args, scen) -> tuple | None:
    """The grid of --speed-fps x --altitude-ft (None: neither given)."""
    from flightctl.league.spec import Condition
    from flightctl.model.params import f16_params

    if args.speed_fps is None and args.altitude_ft is None:
        if args.schedule or args.alpha_relative_to_trim:
            flag = "--schedule" if args.schedule else "--alpha-relative-to-trim"
            raise UsageError(f"{flag} needs a grid of conditions: give --speed-fps/--altitude-ft")
        return None
    import math

    speeds = args.speed_fps or [scen.speed_fps]
    alts = args.altitude_ft or [scen.altitude_ft]
    for v in speeds:
        if not (math.isfinite(v) and v > 0):
            raise UsageError(f"--speed-fps {v:g}: give a positive number of ft/s")
    for h in alts:
        if not (math.isfinite(h) and h >= 0):
            raise UsageError(f"--altitude-ft {h:g}: give a number of ft >= 0")
    xcg = f16_params(inertia_constants="exact").xcg
    return tuple(Condition(v, h, xcg) for h in alts for v in speeds)


def prepare(args):
    """Every input checked, nothing run or written: (spec, problem, train, validation)."""
    import math
    from dataclasses import replace

    from flightctl.control.gain_file import read_gains
    from flightctl.control.registry import make
    from flightctl.sim.scenario import scenario as load_scenario
    from flightctl.sim.simulate import for_scenario
    from flightctl.tuning.objective import Objective
    from flightctl.tuning.problem import make_problem, read_tuning_file
    from flightctl.tuning.samples import (
        check_spec_for_tuning,
        draw_grid_samples,
        draw_samples,
        loop_config,
        schedule_at_conditions,
        tuning_spec,
    )

    check_out_folder(args.out, "--out", command="tune")  # writable and free, before any flight
    objective = Objective.parse(args.objective)
    if args.max_rms_surface_rate_dps is not None and not (
        math.isfinite(args.max_rms_surface_rate_dps) and args.max_rms_surface_rate_dps > 0
    ):
        raise UsageError(
            "--max-rms-surface-rate-dps must be a positive number of deg/s, got "
            f"{args.max_rms_surface_rate_dps}"
        )
    if args.workers is None:
        from flightctl.campaigns.runner import available_cores

        args.workers = available_cores()
    spec = tuning_spec(args.spec)
    check_spec_for_tuning(spec)
    scen = load_scenario(spec.scenario_source)
    conditions = _conditions(args, scen)
    cfg = for_scenario(loop_config(spec, make(args.controller, **_options(args))), scen)
    fixed = {n: d.value for n, d in spec.gains if n in cfg.gain_names()}
    if fixed:
        cfg = cfg.with_gains(fixed)
    if args.gains is not None:
        file = read_gains(args.gains)
        if file.controller is not None and file.controller != args.controller:
            raise UsageError(
                f"--gains {args.gains} is for controller {file.controller}, not {args.controller}"
            )
        try:
            cfg = cfg.with_gains(file.gains)
        except ValueError as exc:
            raise UsageError(f"--gains {args.gains}: {exc}") from None
    if args.schedule:
        if cfg.schedule is not None:
            raise UsageError("--schedule and a --gains file with a schedule: give one of them")
        if len(conditions) < 2:
            raise UsageError("--schedule needs two or more conditions (--speed-fps, --altitude-ft)")
        try:
            cfg = replace(cfg, schedule=schedule_at_conditions(cfg, conditions))
        except ValueError as exc:
            raise UsageError(f"--schedule: {exc}") from None
    tfile = read_tuning_file(args.bounds) if args.bounds is not None else None
    try:
        problem = make_problem(
            cfg,
            tfile,
            objective,
            max_iter=args.max_iter,
            max_rms_surface_rate_dps=args.max_rms_surface_rate_dps,
            workers=args.workers,
        )
    except ValueError as exc:
        where = f"--bounds {args.bounds}: " if args.bounds is not None else ""
        raise UsageError(f"{where}{exc}") from None
    v_seed = spec.seed + 1 if args.validation_seed is None else args.validation_seed
    if v_seed == spec.seed:
        raise UsageError(
            f"--validation-seed {v_seed} is the training seed: validation needs other samples"
        )
    _check_memory(args, spec, cfg, 1 if conditions is None else len(conditions))
    if conditions is None:
        train = draw_samples(spec, cfg, args.samples)
        val = draw_samples(spec, cfg, args.validation_samples, seed=v_seed)
    else:
        rel = args.alpha_relative_to_trim
        train = draw_grid_samples(spec, cfg, args.samples, conditions, alpha_relative_to_trim=rel)
        val = draw_grid_samples(
            spec, cfg, args.validation_samples, conditions, seed=v_seed, alpha_relative_to_trim=rel
        )
    return spec, problem, train, val


def _check_memory(args, spec, cfg, n_conditions: int = 1) -> None:
    """Refuse, before any sample is drawn, a tuning too large for the memory (over a grid,
    every sample is flown at each of its ``n_conditions`` conditions)."""
    from flightctl.memory import check_memory
    from flightctl.sim.scenario import scenario
    from flightctl.sim.simulate import setup_run
    from flightctl.tuning.samples import tuning_memory
    from flightctl.tuning.validate import CHUNK

    steps = setup_run(cfg, scenario(spec.scenario_source), duration_s=spec.duration_s).steps
    fix = (
        f"use fewer --samples (now {args.samples}) or --validation-samples (now "
        f"{args.validation_samples}), a shorter flight (the spec's scenario.duration_s) or "
        "fewer --workers"
    )
    check_memory(
        tuning_memory(
            cfg,
            steps,
            args.samples * n_conditions,
            args.validation_samples * n_conditions,
            args.workers,
            fix,
            CHUNK,
        )
    )


def _tune(args) -> int:
    import sys

    from flightctl.io import OutputFolder, json_safe
    from flightctl.tuning.report import write_outputs
    from flightctl.tuning.solver import tune
    from flightctl.tuning.validate import validate

    t0 = time.perf_counter()
    spec, problem, train, val = prepare(args)
    progress = _Progress(not args.json, args.controller, args.max_iter)
    with OutputFolder(args.out, "tune") as folder:  # held from before the first flight
        before = after = None
        try:
            progress.status("building the sensitivities (compiled once per structure)")
            result = tune(problem, train, progress)
            if result.feasible:
                progress.status(f"validating on {val.size} samples")
                before = validate(problem.cfg, val, problem.weights, args.workers)
                after = validate(result.config(), val, problem.weights, args.workers)
        finally:
            progress.close()
        paths = write_outputs(folder, result, before, after, args.spec, spec.seed)
    wall = time.perf_counter() - t0
    if args.json:
        emit_json(
            json_safe(
                {
                    **result.to_dict(),
                    "spec": args.spec,
                    "train_seed": spec.seed,
                    "validation_start": before.summary() if before is not None else None,
                    "validation_tuned": after.summary() if after is not None else None,
                    "files": [str(p) for p in paths],
                    "total_wall_s": wall,
                }
            )
        )
    elif result.feasible:
        _print(result, before, after, args, spec, paths, wall)
    else:
        _print_infeasible(result, args, spec, paths, wall)
    if not result.feasible:
        print(
            f"flightctl tune: no gains meet the bound: {result.reason}; no gains.toml written "
            "(loosen --max-rms-surface-rate-dps, raise --max-iter, or start from other --gains)",
            file=sys.stderr,
        )
        return 1
    return 0


def _print_infeasible(result, args, spec, paths, wall) -> None:
    p = result.problem
    print(
        f"tuning of {args.controller} over {result.samples} samples of {args.spec} (seed "
        f"{spec.seed}, objective {p.objective}) in {wall:.1f} s: {result.iterations} "
        f"iterations, {result.evaluations} evaluations; {result.message}"
    )
    print(
        f"  RMS surface rate     start {result.effort_start_dps:.4f} deg/s, lowest reached "
        f"{result.effort_best_dps:.4f} (bound {result.effort_limit_dps:.4f})"
    )
    start = ", ".join(f"{n} {result.start_gains[n]:.4g}" for n in p.tuned)
    print(f"  gains                none meet the bound (start: {start})")
    print(f"  wrote                {', '.join(str(x) for x in paths)} (no gains.toml)")


def _print(result, before, after, args, spec, paths, wall) -> None:
    p = result.problem
    rel = 100 * (result.objective_final / result.objective_start - 1)
    print(
        f"tuned {args.controller} over {result.samples} samples of {args.spec} (seed "
        f"{spec.seed}, objective {p.objective}) in {wall:.1f} s: {result.iterations} "
        f"iterations, {result.evaluations} evaluations; {result.message}"
    )
    print(
        f"  objective            {result.objective_start:.5g} -> {result.objective_final:.5g} "
        f"({rel:+.1f} %)"
    )
    print(
        f"  RMS surface rate     {result.effort_start_dps:.4f} -> {result.effort_final_dps:.4f} "
        f"deg/s (bound {result.effort_limit_dps:.4f})"
    )
    print(
        "  gains                "
        + ", ".join(f"{n} {result.start_gains[n]:.4g} -> {result.gains[n]:.4g}" for n in p.tuned)
    )
    b95 = before.quantile("max_abs_error_phi_deg", 0.95)
    a95 = after.quantile("max_abs_error_phi_deg", 0.95)
    print(
        f"  validation           {val_text(before)}: p95 max |phi error| {b95:.3f} -> {a95:.3f} "
        f"deg, median {before.quantile('max_abs_error_phi_deg', 0.5):.3f} -> "
        f"{after.quantile('max_abs_error_phi_deg', 0.5):.3f} deg; diverged "
        f"{int(before.diverged.sum())} -> {int(after.diverged.sum())}"
    )
    print(f"  wrote                {', '.join(str(x) for x in paths)}")


def val_text(v) -> str:
    return f"{v.size} samples (seed {v.seed})"
