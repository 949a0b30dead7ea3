"""``falsify``: search a box of initial states for a violation of a requirement, and report.

Every method of the spec runs on the same problem (``flightctl.falsify.problem``), each
counted in simulations and seconds (``flightctl.falsify.methods``). The point of the lowest
robustness any method found is the counterexample when its robustness is <= 0 (else the
closest point): it is written as a scenario file (its initial state, its loop and the
requirement) that ``flightctl simulate`` replays to the same robustness, bit for bit, with an
ACMI replay of it. The robustness landscape over two axes of the box (the other coordinates
at that point) is written as CSV and PNG. Where no violation was found the uniform samples
give the statement they support: with N independent runs of which none failed, the failure
probability (under the uniform distribution on the box) is at most p at 95 % confidence, p
the one-sided Clopper-Pearson bound 1 - 0.05^(1/N).

Output folder (``out``), held through ``flightctl.io.OutputFolder`` (the lock, the manifest
``run.json``, atomic writes): ``falsify.json`` (everything below), ``spec.toml`` (as run),
``counterexample.toml`` or ``closest.toml`` with its ``.acmi``, ``landscape.csv``,
``landscape.png`` and ``report.md``.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import tomli_w

from flightctl.falsify.methods import CONFIDENCE, clopper_pearson_upper, run_method
from flightctl.falsify.problem import Problem
from flightctl.falsify.spec import FalsifySpec
from flightctl.io import OutputFolder, json_safe
from flightctl.metrics.modes import mode_changes
from flightctl.plots.landscape import plot_landscape
from flightctl.plots.response import figure_png
from flightctl.report.acmi import acmi_text
from flightctl.sim.scenario import scenario_to_dict


def landscape(problem: Problem, center, axes: tuple[str, str], points: int) -> dict:
    """rho over a ``points`` x ``points`` grid of ``axes`` (the other coordinates at
    ``center``, unit coordinates): the axes' values in the box's units and rho[row = y, col =
    x]."""
    i, j = (problem.names.index(a) for a in axes)
    grid = np.linspace(0.0, 1.0, points)
    pts = []
    for gy in grid:
        for gx in grid:
            u = np.array(center, dtype=float)
            u[i], u[j] = gx, gy
            pts.append(u)
    rho = problem.robustness_many(np.array(pts)).reshape(points, points)
    x = problem.low[i] + grid * (problem.high[i] - problem.low[i])
    y = problem.low[j] + grid * (problem.high[j] - problem.low[j])
    return {"axes": list(axes), "x": x.tolist(), "y": y.tolist(), "robustness": rho.tolist()}


def falsify(
    spec: FalsifySpec,
    out: str | Path | None = None,
    compiled: bool = True,
    progress=None,
    gradient_compiled: bool | None = None,
) -> dict:
    """Run ``spec``'s methods, find the best point, replay it and write the folder ``out``
    (module docstring); returns the summary (``falsify.json``'s content). ``compiled``: the
    runs as C (else CasADi's virtual machine); ``gradient_compiled``: the robustness gradient
    too (default: as the runs; its C takes a minute or two to build once, then is cached).

    The folder is held for the whole search (``flightctl.io.OutputFolder``: its lock, its
    manifest ``run.json`` with the command "falsify", every file written atomically and listed
    first; a search that fails or is interrupted leaves no result behind)."""
    if out is None:
        return _search(spec, compiled, progress, gradient_compiled)[0]
    with OutputFolder(out, COMMAND) as folder:
        summary, artefacts = _search(spec, compiled, progress, gradient_compiled)
        _write(folder, spec, summary, *artefacts)
    return summary


COMMAND = "falsify"
"""the command name in an output folder's manifest"""


def _search(spec: FalsifySpec, compiled, progress, gradient_compiled):
    say = progress or (lambda msg: None)
    t_start = time.perf_counter()
    say("building the runs")
    problem = Problem(spec, compiled, gradient_compiled)
    warm = problem.warm_up()
    results = []
    for name in spec.methods:
        say(f"method {name}")
        results.append(run_method(name, problem, spec))
    found = [r for r in results if r.best_u is not None]
    if not found:
        raise RuntimeError("no method produced a finite robustness: every run failed")
    best = min(found, key=lambda r: r.best)
    sc = problem.scenario_at(best.best_u)
    replayed, traj_full = problem.replay(sc)
    violated = bool(replayed <= 0.0)
    stem = "counterexample" if violated else "closest"
    sc = replace(sc, name=f"{spec.name}-{stem}")
    uniform = next((r for r in results if r.method == "uniform"), None)
    bound = None
    if uniform is not None:
        n_ok = uniform.counter.simulations - uniform.failures
        p = clopper_pearson_upper(uniform.violations, n_ok)
        bound = {
            "runs": n_ok,
            "violations": uniform.violations,
            "confidence": CONFIDENCE,
            "upper_bound": p,
            "statement": (
                f"with {n_ok} uniform runs and {uniform.violations} violating, the probability "
                f"that a state drawn uniformly from the box violates the requirement is at most "
                f"{p:.3g} at {100 * CONFIDENCE:g} % confidence (one-sided Clopper-Pearson)"
            ),
        }
    axes = spec.axes_of_landscape()
    land = None
    if axes is not None:
        say("landscape")
        land = landscape(problem, best.best_u, axes, spec.landscape_points)
    traj = problem.trajectory(best.best_u)
    changes = mode_changes(traj_full, problem.cfg.controller)
    summary = {
        "name": spec.name,
        "requirement": spec.requirement.to_dict(),
        "horizon_s": problem.base.duration_s,
        "box": {k: [float(lo), float(hi)] for k, lo, hi in spec.ranges},
        "fixed": dict(spec.fixed),
        "violated": violated,
        "best_method": best.method,
        "best_robustness": replayed,
        "best_point": problem.values(best.best_u),
        "best_mode_changes": [c._asdict() for c in changes],
        "scenario_file": f"{stem}.toml",
        "methods": [r.to_dict(problem) for r in results],
        "clopper_pearson": None if violated else bound,
        "uniform_bound": bound,
        "landscape_simulations": 0 if land is None else spec.landscape_points**2,
        "build_seconds": warm,
        "wall_time_s": time.perf_counter() - t_start,
    }
    return json_safe(summary), (sc, traj, land, stem)


def _write(folder: OutputFolder, spec, summary: dict, sc, traj, land, stem: str) -> None:
    header = (
        f"# {spec.name}: the {stem} of a falsification (flightctl falsify); robustness "
        f"{summary['best_robustness']:.6g}, replayed by 'flightctl simulate --scenario "
        f"{stem}.toml'\n\n"
    )
    folder.write(f"{stem}.toml", header + tomli_w.dumps(scenario_to_dict(sc)))
    acmi = acmi_text([(traj, "F-16")], title=f"{spec.name}: {stem}")
    folder.write(f"{stem}.acmi", acmi.encode("utf-8-sig"))  # as write_acmi writes it
    folder.write("spec.toml", spec.to_toml())
    if land is not None:
        x, y, rho = land["x"], land["y"], np.asarray(land["robustness"])
        rows = [f"{land['axes'][0]},{land['axes'][1]},robustness"]
        rows += [
            f"{float(x[c])!r},{float(y[r])!r},{float(rho[r, c])!r}"
            for r in range(len(y))
            for c in range(len(x))
        ]
        folder.write("landscape.csv", "\n".join(rows) + "\n")
        bp = summary["best_point"]
        ax = plot_landscape(
            x, y, rho, land["axes"][0], land["axes"][1],
            best=(bp[land["axes"][0]], bp[land["axes"][1]]),
            title=f"{spec.name}: robustness ({spec.requirement.kind})",
            unit="ft" if spec.requirement.kind == "altitude" else "",
        )  # fmt: skip
        folder.write("landscape.png", figure_png(ax))
    folder.write("falsify.json", json.dumps(summary, indent=2, allow_nan=False))
    folder.write("report.md", report_text(summary))


def report_text(s: dict) -> str:
    """``report.md`` of a summary."""
    req = s["requirement"]
    what = (
        f"altitude > {req['floor_ft']:g} ft"
        if req["kind"] == "altitude"
        else f"inside AeroBench's envelope (floor {req['floor_ft']:g} ft)"
    )
    lines = [
        f"# Falsification: {s['name']}",
        "",
        f"Requirement: {what} over [0, {s['horizon_s']:g}] s. Box: "
        + ", ".join(f"{k} in [{lo:g}, {hi:g}]" for k, (lo, hi) in s["box"].items())
        + ("; " + ", ".join(f"{k} = {v:g}" for k, v in s["fixed"].items()) if s["fixed"] else "")
        + ".",
        "",
        "| method | simulations | of them with gradient | seconds | first violation at | "
        "violations | lowest robustness |",
        "|---|---|---|---|---|---|---|",
    ]
    for m in s["methods"]:
        first = m["first_violation"] if m["first_violation"] is not None else "none"
        best = f"{m['best_robustness']:.4g}" if m["best_robustness"] is not None else "n/a"
        lines.append(
            f"| {m['method']} | {m['simulations']} | {m['gradients']} | {m['seconds']:.3f} | "
            f"{first} | {m['violations']} | {best} |"
        )
    lines.append("")
    verdict = "VIOLATED" if s["violated"] else "no violation found"
    lines.append(
        f"Verdict: **{verdict}**; the lowest robustness {s['best_robustness']:.6g} "
        f"({s['best_method']}) at "
        + ", ".join(f"{k} = {v:.6g}" for k, v in s["best_point"].items() if k in s["box"])
        + f" (replayed: `flightctl simulate --scenario {s['scenario_file']}`)."
    )
    if s["clopper_pearson"] is not None:
        lines += ["", s["clopper_pearson"]["statement"] + "."]
    for c in s["best_mode_changes"]:
        lines.append(f"- mode {c['before']} -> {c['after']} at {c['time_s']:.3f} s")
    lines += ["", f"Compiled functions built in {s['build_seconds']:.1f} s; total "
              f"{s['wall_time_s']:.1f} s."]  # fmt: skip
    return "\n".join(lines) + "\n"


__all__ = ["falsify", "landscape", "report_text"]
