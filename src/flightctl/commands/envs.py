"""The ``envs`` command: the reinforcement-learning environments and their reference returns.

``flightctl envs`` lists the Gymnasium environments that ``flightctl.envs`` registers and flies
the league's controllers (each alone: the residual action 0) through one of them on held-out
episodes (the first samples its spec's campaign or league flies), printing each controller's
mean return and the league's metrics in the environment's units: what a policy's return
compares with. Needs the ``envs`` extra (gymnasium).
"""

from __future__ import annotations

import sys

from flightctl.commands import UsageError, emit_json, positive_int

DEFAULT_ENV = "flightctl/F16Track-v0"


def build(name: str, p) -> None:
    """Fill in the parser of the ``envs`` command."""
    p.description = (
        "List the Gymnasium environments of flightctl.envs (gymnasium.make(ID) after "
        "'import flightctl.envs'; gymnasium.make_vec(ID, num_envs=N, "
        "vectorization_mode='vector_entry_point') for the native vector environment) and print "
        "the reference returns of the league's controllers flown through one of them alone "
        "(residual action 0) on held-out episodes: return, RMS tracking error [deg], RMS "
        "surface rate [deg/s] (the league's effort measure) and terminations. The first run "
        "compiles one kernel per controller (cached on disk)."
    )
    p.add_argument("--env", default=DEFAULT_ENV, help=f"environment id (default {DEFAULT_ENV})")
    p.add_argument(
        "--controllers",
        default=None,
        help="comma-separated base controllers (default: the default league's)",
    )
    p.add_argument(
        "--episodes", type=positive_int, default=8, help="held-out episodes per controller"
    )
    p.add_argument("--list-only", action="store_true", help="list the environments only")
    p.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    p.set_defaults(handler=_run)


def _describe(envs) -> list[dict]:
    return [{"id": k, "description": d} for k, (_, d) in envs.ENVIRONMENTS.items()]


def _run(args) -> int:
    import flightctl.envs as envs

    listing = _describe(envs)
    if args.list_only:
        if args.json:
            emit_json({"environments": listing})
        else:
            for e in listing:
                sys.stdout.write(f"{e['id']}\n  {e['description']}\n")
        return 0
    if args.env not in envs.ENVIRONMENTS:
        raise UsageError(
            f"--env {args.env!r} is not a flightctl environment: use one of "
            f"{', '.join(envs.ENVIRONMENTS)}"
        )
    from flightctl.control.registry import names
    from flightctl.envs.baselines import evaluate, summary
    from flightctl.league.spec import example_spec, from_text

    if args.controllers is None:
        controllers = list(from_text(example_spec(), "default_league.toml").configs())
    else:
        controllers = [c.strip() for c in args.controllers.split(",") if c.strip()]
        unknown = [c for c in controllers if c not in names()]
        if unknown or not controllers:
            raise UsageError(
                f"--controllers: unknown {', '.join(unknown) or '(none given)'}; registered: "
                f"{', '.join(names())}"
            )
    kwargs, _ = envs.ENVIRONMENTS[args.env]
    source = envs.make_source(**kwargs)
    rows = []
    skipped = []
    for c in controllers:
        try:
            res = evaluate(source, args.episodes, c)
        except ValueError as exc:
            if args.controllers is not None:
                raise
            # a controller of the league this environment's loop cannot fly (INDI without
            # the actuator model): said, not hidden
            skipped.append({"controller": c, "reason": str(exc)})
            continue
        rows.append({"controller": c, **summary(res)})
    if args.json:
        emit_json({"environments": listing, "env": args.env, "returns": rows, "skipped": skipped})
        return 0
    for e in listing:
        sys.stdout.write(f"{e['id']}\n  {e['description']}\n")
    sys.stdout.write(
        f"\nreference returns on {args.env}: {args.episodes} held-out episodes, each controller "
        "alone (residual 0)\n"
    )
    sys.stdout.write(
        f"  {'controller':<28}{'mean return':>13}{'std':>8}{'rms error':>11}{'rms rate':>10}"
        f"{'terminated':>12}\n"
    )
    for r in rows:
        err, rate = (
            "-" if v is None else f"{v:.3f}"
            for v in (r["mean_rms_error_deg"], r["mean_rms_rate_dps"])
        )
        sys.stdout.write(
            f"  {r['controller']:<28}{r['mean_return']:>13.3f}{r['std_return']:>8.3f}"
            f"{err:>11}{rate:>10}{r['terminated']:>12}\n"
        )
    for r in skipped:
        sys.stdout.write(f"  {r['controller']:<28}not flown: {r['reason']}\n")
    sys.stdout.write("  (rms error [deg] and rms surface rate [deg/s]: means over the episodes "
                     "not terminated)\n")  # fmt: skip
    return 0
