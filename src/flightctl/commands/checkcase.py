"""The ``checkcase`` command: fly one of NASA's F-16 check cases and compare it with NASA's runs.

``flightctl checkcase CASE --reference DIR --out OUT``: CASE is a shipped case ("11", "12",
"13.1" ... "16", ``--list`` shows them) or a case file; DIR holds NASA's reference CSVs (found
by name, ``Atmos_ID_sim_NN.csv``, in DIR or below it); OUT receives the run under NASA's
column names, the table of deviations, the JSON verdict and the figures. Exit code 0 when every
compared channel is within tolerance (or nothing is compared), 1 when one is not, 3 when the
flight diverges, 2 for bad input.
"""

from __future__ import annotations

import sys

from flightctl.commands import (
    EXIT_DIVERGED,
    EXIT_FAILED,
    UsageError,
    check_out_folder,
    emit_json,
)


def build(name: str, p) -> None:
    """Fill in the parser of ``checkcase``."""
    p.description = (
        "Fly one of NASA's F-16 check cases (NASA/TM-2015-218675: 11, 12, 13.1-13.4, 15, 16) "
        "with the DAVE-ML F-16 and control laws over the rotating WGS-84 Earth, and compare "
        "it channel by channel with NASA's reference simulations: the tolerance is their own "
        "spread plus a floor per channel. Writes run.csv (NASA's column names), "
        "deviations.md, checkcase.json and the figures fig_*.png in --out."
    )
    p.add_argument("case", nargs="?", help="case id (11, 12, 13.1 ... 16) or a .toml case file")
    p.add_argument(
        "--reference",
        metavar="DIR",
        help="folder of NASA's reference CSVs (Atmos_ID_sim_NN.csv, searched below it)",
    )
    p.add_argument(
        "--out", metavar="OUT", help="output folder (new or empty, or an earlier checkcase run's)"
    )
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument(
        "--no-compile",
        action="store_true",
        help="fly on CasADi's virtual machine instead of compiled C (no C compiler needed; "
        "starts sooner, steps slower)",
    )
    p.add_argument("--list", action="store_true", help="list the shipped cases and exit")
    p.add_argument("--json", action="store_true", help="print the verdict as JSON")
    p.set_defaults(handler=_checkcase)


def _list(as_json: bool) -> int:
    from flightctl.sim.checkcase import load_case, shipped_cases

    cases = [load_case(k) for k in shipped_cases()]
    if as_json:
        emit_json(
            {
                "cases": [
                    {"id": c.id, "title": c.title, "duration_s": c.duration_s,
                     "controller": c.controller, "reference": c.reference}
                    for c in cases
                ]
            }
        )  # fmt: skip
        return 0
    for c in cases:
        sys.stdout.write(f"{c.number:5s} {c.duration_s:5g} s  {c.title}\n")
    return 0


def _checkcase(args) -> int:
    if args.list:
        return _list(args.json)
    if not args.case:
        raise UsageError("name a case (11, 12, 13.1 ... 16, see --list) or a .toml case file")
    if args.out is None:
        raise UsageError("--out must name the output folder (e.g. --out case11)")
    out = check_out_folder(args.out, "--out", command="checkcase", replace=True)
    from flightctl.sim.checkcase import load_case

    case = load_case(args.case)
    references = []
    if args.reference is not None:
        from flightctl.metrics.checkcase import find_references

        references = find_references(args.reference, case.reference)
        if not references:
            raise UsageError(
                f"--reference {args.reference}: no {case.reference}_sim_*.csv below it "
                f"(NASA's files of case {case.number})"
            )
    from flightctl.metrics.checkcase import compare
    from flightctl.report.checkcase import write_checkcase
    from flightctl.sim.checkcase import fly

    run = fly(case, compiled=not args.no_compile)
    comparison = compare(run.columns, references) if references else None
    result = write_checkcase(out, run, comparison, references, figures=not args.no_figures)
    if args.json:
        emit_json(result)
    else:
        _print(run, comparison, out)
    if run.trajectory.diverged:
        return EXIT_DIVERGED
    return 0 if result["passed"] else EXIT_FAILED


def _print(run, comparison, out) -> None:
    case = run.case
    name = case.number
    if run.trajectory.diverged:
        sys.stdout.write(f"case {name}: the run failed: {run.trajectory.reason}\n")
    if comparison is None:
        sys.stdout.write(f"case {name}: flown ({case.duration_s:g} s), nothing compared; {out}\n")
        return
    verdict = "PASS" if comparison.passed and not run.trajectory.diverged else "FAIL"
    sys.stdout.write(
        f"case {name}: {verdict} against {', '.join(comparison.references)} "
        f"({len({r.channel for r in comparison.results})} channels); table in "
        f"{out / 'deviations.md'}\n"
    )
    key = ("altitudeMsl_ft", "eulerAngle_deg_Pitch", "eulerAngle_deg_Yaw", "latitude_deg")
    for r in comparison.results:
        if r.channel in key:
            sys.stdout.write(
                f"  {r.channel:22s} {r.reference}: max |diff| {r.max_deviation:.4g} at "
                f"{r.at_s:g} s (tolerance {r.tolerance_there:.4g})\n"
            )
    for r in comparison.failures():
        sys.stdout.write(
            f"  OUT OF TOLERANCE {r.channel} against {r.reference}: {r.worst_ratio:.2f} x the "
            f"tolerance at {r.worst_ratio_s:g} s\n"
        )
