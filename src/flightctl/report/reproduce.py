"""The paper's Sec. V in one go: runs, Figs. 3 and 4, Table 1 and a plain-words report.

``reproduce(out_dir)`` flies the paper's scenario with the exact model (backstepping: Fig. 3)
and with the Table 1 modeling error (adaptive against backstepping: Fig. 4), plus the baselines
the text discusses (two-timescale, the literal printed Theorem 2), checks the paper's claims and
writes every file atomically, into a folder it holds (``flightctl.io.OutputFolder``: locked
for the whole run, refused when it holds another command's results, its manifest run.json
saying whether the run finished; an earlier reproduction there is replaced).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from flightctl.analysis.assumptions import check_trajectory
from flightctl.analysis.trim import TrimCondition, trim
from flightctl.control.registry import make
from flightctl.data import load
from flightctl.io import OutputFolder, json_text
from flightctl.metrics.effort import match_backstepping_effort, rms_surface_rate_dps
from flightctl.metrics.lyapunov import lyapunov_report
from flightctl.metrics.tracking import summary
from flightctl.model.state import X
from flightctl.plots.flightpath import plot_flightpath
from flightctl.plots.response import figure_png, plot_response
from flightctl.report.html import REPORT_FILE, reproduce_page
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.manoeuvre import manoeuvre_plant
from flightctl.sim.scenario import paper_scenario
from flightctl.sim.simulate import simulate, truth_plant
from flightctl.uncertainty.modeling_error import paper, table1_comparison
from flightctl.units import DEG_PER_RAD as DEG

PAPER_ALPHA_TRIM_DEG = 2.659
"""the paper's quoted trim angle of attack (Sec. V)"""
PAPER_C1 = 0.13
"""the paper's bound on c1 = c_g1a c_g1^-1 (Sec. III, after Assumption 5)"""
TRACKING_OK_DEG = 0.5
"""what we call 'tracks the command': every |alpha, beta, phi error| below this"""


@dataclass(frozen=True)
class Run:
    """One flight of the reproduction: a registered controller with options, with or without
    the Table 1 error."""

    key: str
    label: str
    controller: str
    error: bool
    options: tuple = ()
    """(option, value) pairs for ``flightctl.control.registry.make``"""


RUNS = (
    Run("backstepping_exact", "backstepping, exact model", "backstepping", False),
    Run("adaptive_exact", "adaptive, exact model", "adaptive", False),
    Run("two_timescale_exact", "two-timescale, exact model", "two-timescale", False),
    Run("backstepping_table1", "backstepping, Table 1 error", "backstepping", True),
    Run("adaptive_table1", "adaptive (R1), Table 1 error", "adaptive", True),
    Run("two_timescale_table1", "two-timescale, Table 1 error", "two-timescale", True),
    Run(
        "adaptive_literal_table1",
        "adaptive as printed (literal), Table 1 error",
        "adaptive",
        True,
        (("form", "literal"),),
    ),
)

ABLATIONS = (
    Run("ablation_network_off", "adaptive, network off", "adaptive", True, (("network", False),)),
    Run(
        "ablation_robust_off",
        "adaptive, robust term off",
        "adaptive",
        True,
        (("robust_term", False),),
    ),
    Run("ablation_v_frozen", "adaptive, V-hat frozen", "adaptive", True, (("adapt_v", False),)),
    Run(
        "ablation_sigma_off",
        "adaptive, sigma-modification off",
        "adaptive",
        True,
        (("sigma_modification", False),),
    ),
)
"""the adaptive controller with one part of Theorem 2 switched off, under the Table 1 error"""


def reproduce(out_dir: str | Path, dt_s: float = 0.005, progress=None) -> dict:
    """Run Sec. V and write fig3.png, fig4.png, flightpath.png (3-D paths of the Fig. 4 runs),
    table1.json/.md, summary.json, report.md and report.html (interactive)."""
    with OutputFolder(out_dir, "reproduce", replace=True) as folder:
        return _reproduce(folder, dt_s, progress)


def _reproduce(folder: OutputFolder, dt_s: float, progress) -> dict:
    t_start = time.perf_counter()
    scen = paper_scenario()
    err = paper()
    cfg0 = ClosedLoopConfig(dt_s=dt_s)
    tr = trim(truth_plant(cfg0), TrimCondition(scen.speed_fps, scen.altitude_ft))
    if not tr.converged:
        raise RuntimeError(f"the paper's trim did not converge: {tr.message}")
    trajs, sums = {}, {}

    def record(key, label, cfg, traj, error):
        trajs[key] = traj
        sums[key] = {
            "lyapunov": lyapunov_report(cfg, traj, err if error else None, every=5),
            "label": label,
            "modeling_error": "paper" if error else "none",
            "options": {k: str(getattr(cfg.controller, k)) for k in cfg.controller.option_names()},
            "gains": cfg.gains(),
            "rms_surface_rate_dps": rms_surface_rate_dps(traj),
            **summary(traj, traj.wall_time_s),
        }

    for run in (*RUNS, *ABLATIONS):
        if progress:
            progress(f"flying {run.label}")
        cfg = ClosedLoopConfig(controller=make(run.controller, **dict(run.options)), dt_s=dt_s)
        record(run.key, run.label, cfg, simulate(cfg, scen, err if run.error else None), run.error)
    if progress:
        progress("matching backstepping's effort to the adaptive controller's")
    target = sums["adaptive_table1"]["rms_surface_rate_dps"]
    match = match_backstepping_effort(target, cfg0, scen, err)
    matched_cfg = cfg0.with_gains({"k2": match.k2})
    record(
        "backstepping_matched_table1",
        f"backstepping, k2 = {match.k2:.1f} (effort matched), Table 1 error",
        matched_cfg,
        match.trajectory,
        True,
    )

    # One list of runs per figure, drawn twice: the PNG and the interactive report.html.
    figures = (
        (
            "fig3",
            "Fig. 3: exact model, backstepping controller",
            [(trajs["backstepping_exact"], "backstepping (Sec. III)", "-")],
        ),
        (
            "fig4",
            "Fig. 4: Table 1 modeling error, adaptive vs backstepping",
            [
                (trajs["adaptive_table1"], "adaptive (Sec. IV)", "-"),
                (trajs["backstepping_table1"], "backstepping (Sec. III)", "--"),
            ],
        ),
    )
    fig3, fig4 = (plot_response(runs, title=title) for _, title, runs in figures)
    # the 3-D paths of the Fig. 4 runs
    flightpath_png = figure_png(
        plot_flightpath(figures[1][2], title="Flight paths of Fig. 4 (Table 1 modeling error)")
    )
    rows = table1_comparison(err)
    table1 = [
        {"coefficient": r[0], "paper_percent": r[1], "ours_percent": r[2], "difference": r[3]}
        for r in rows
    ]
    alpha_trim = float(tr.state[X.ALPHA] * DEG)
    checks = check_trajectory(manoeuvre_plant(cfg0), trajs["backstepping_exact"])
    claims = _claims(alpha_trim, sums, table1, checks)
    setup = _setup_text(cfg0, trajs["adaptive_table1"], make("adaptive"))
    result = {
        "paper": "Lee & Kim, JGCD 24(4), 2001, Sec. V",
        "alpha_trim_deg": alpha_trim,
        "paper_alpha_trim_deg": PAPER_ALPHA_TRIM_DEG,
        "trim": {"state": tr.state_dict(), "input": tr.input_dict(), "residual": tr.residual},
        "dt_s": dt_s,
        "setup": setup,
        "runs": sums,
        "ablations": [r.key for r in ABLATIONS],
        "effort_match": {
            "measure": "RMS surface-command rate over the run [deg/s]",
            "target_dps": target,
            "k2": match.k2,
            "effort_dps": match.effort_dps,
        },
        "claims": claims,
        "assumptions_along_fig3": checks.to_dict(),
        "wall_time_s": time.perf_counter() - t_start,
    }
    page = reproduce_page(result, figures)
    # Everything is computed before anything is written; each file is replaced atomically.
    folder.write("fig3.png", figure_png(fig3))
    folder.write("fig4.png", figure_png(fig4))
    folder.write("flightpath.png", flightpath_png)
    folder.write("table1.json", json_text({"rows": table1}))
    folder.write("table1.md", _table1_md(table1))
    folder.write("summary.json", json_text(result))
    folder.write("report.md", _report_md(result, table1))
    folder.write(REPORT_FILE, page)
    return result


def _max_err(s: dict) -> float:
    return max(s["max_abs_error_deg"].values())


def _setup_text(cfg: ClosedLoopConfig, traj, adaptive) -> str:
    """The run setup in words, read from the configuration actually flown."""
    f = cfg.command_filter
    mode = cfg.control_mode.value
    return (
        f"RK4 step {cfg.dt_s * 1e3:g} ms, controller {mode} every "
        f"{cfg.control_period_steps} step(s); third-order command filter w = "
        f"{f.omega_rps:g} rad/s, zeta = {f.zeta:g}; speed mode {cfg.speed_mode.value}; "
        f"network N2 = {adaptive.hidden}, inputs {adaptive.inputs.value}, W(0) = 0, V(0) ~ "
        f"U(-{adaptive.init_range:g}, {adaptive.init_range:g}) with seed {adaptive.seed}; "
        f"actuators {'on' if cfg.actuators else 'off'}"
    )


def _claims(alpha_trim: float, sums: dict, table1: list, checks) -> list[dict]:
    bs, ad = sums["backstepping_exact"], sums["adaptive_table1"]
    bs_e, lit = sums["backstepping_table1"], sums["adaptive_literal_table1"]
    bs_m = sums["backstepping_matched_table1"]
    lyap_ad = ad["lyapunov"]
    worst_t1 = max(abs(r["difference"]) for r in table1)
    return [
        {
            "claim": "trim alpha = 2.659 deg at 500 ft/s, 10,000 ft",
            "ours": f"{alpha_trim:.4f} deg",
            "holds": abs(alpha_trim - PAPER_ALPHA_TRIM_DEG) < 2e-3,
        },
        {
            "claim": "Fig. 3: with the exact model the backstepping controller makes alpha, beta, "
            "phi follow the commands in a satisfactory way",
            "ours": f"max |error| {_max_err(bs):.3f} deg "
            f"(alpha {bs['max_abs_error_deg']['alpha']:.3f},"
            f" beta {bs['max_abs_error_deg']['beta']:.3f}, phi "
            f"{bs['max_abs_error_deg']['phi']:.3f})",
            "holds": not bs["diverged"] and _max_err(bs) < TRACKING_OK_DEG,
        },
        {
            "claim": "Fig. 4: with the Table 1 error the adaptive controller tracks the command "
            "quite well; its bank-angle error is clearly below the backstepping one",
            "ours": f"max |phi error| adaptive {ad['max_abs_error_deg']['phi']:.2f} deg vs "
            f"backstepping {bs_e['max_abs_error_deg']['phi']:.2f} deg",
            "holds": not ad["diverged"]
            and ad["max_abs_error_deg"]["phi"] < 0.7 * bs_e["max_abs_error_deg"]["phi"],
        },
        {
            "claim": "Fig. 4: 'the performance of the system is not degraded' with the adaptive "
            "controller (judged against the exact model)",
            "ours": f"max |error| {_max_err(ad):.2f} deg with the error vs {_max_err(bs):.2f} deg "
            f"for backstepping with the exact model",
            "holds": _max_err(ad) < TRACKING_OK_DEG,
        },
        {
            "claim": "the adaptive controller tracks better than the paper's backstepping "
            "(k2 = 8) under the Table 1 error",
            "ours": f"max |error| {_max_err(ad):.2f} vs {_max_err(bs_e):.2f} deg, at RMS surface "
            f"rates {ad['rms_surface_rate_dps']:.2f} vs {bs_e['rms_surface_rate_dps']:.2f} deg/s",
            "holds": _max_err(ad) < _max_err(bs_e),
        },
        {
            "claim": "(fair comparison) the adaptive controller tracks better than backstepping "
            "at equal control effort (RMS surface rate) under the Table 1 error",
            "ours": f"max |error| adaptive {_max_err(ad):.2f} deg vs effort-matched backstepping "
            f"(k2 = {float(bs_m['gains']['k2']):.1f}) {_max_err(bs_m):.2f} deg at "
            f"{bs_m['rms_surface_rate_dps']:.2f} deg/s",
            "holds": _max_err(ad) < _max_err(bs_m),
        },
        {
            "claim": "Sec. III: c1 = c_g1a c_g1^-1 stays below 0.13 (Assumption 5) along the "
            "manoeuvre",
            "ours": f"{checks.max_c1:.3f} (sup|g1a| sup|g1^-1| along the Fig. 3 run; pointwise "
            f"max {checks.max_c1_pointwise:.3f})",
            "holds": checks.max_c1 < PAPER_C1,
        },
        {
            "claim": "Table 1 average errors (by construction: Chat = (1 + e) C with e = "
            "Table1/100 reproduces the averages exactly; not evidence of anything)",
            "ours": f"largest difference {worst_t1:.2g} points",
            "holds": worst_t1 < 0.05,
        },
        {
            "claim": "(the contraction condition, docs/theory/derivations.md) the Table 1 error "
            "keeps rho(I - ghat2^-1 g2) below 1 along the Fig. 4 run, the regime where the "
            "adaptive argument applies",
            "ours": f"largest rho {lyap_ad['contraction_rho_max']:.3f} at t = "
            f"{lyap_ad['contraction_rho_max_at_s']:.2f} s (along the trajectory, not only at "
            "the trim)",
            "holds": bool(lyap_ad["contraction_below_1"]),
        },
        {
            "claim": "Theorem 2: the adaptive run stays in the residual set D2 (Eq. 80)",
            "ours": f"certainly inside at {100 * lyap_ad['d2']['fraction_certainly_inside']:.0f} "
            f"% of the samples, certainly outside at "
            f"{100 * lyap_ad['d2']['fraction_certainly_outside']:.0f} % (C5/mu2 = "
            f"{lyap_ad['d2']['radius']:.3f}; eps_N taken as 0; the ideal weights are unknown)",
            "holds": lyap_ad["d2"]["fraction_certainly_outside"] == 0.0,
        },
        {
            "claim": "(docs/theory/theorem2.md) the literal printed Theorem 2 diverges with the "
            "Table 1 error",
            "ours": lit["reason"] or "did not diverge",
            "holds": bool(lit["diverged"]),
        },
    ]


def _cell(text: str) -> str:
    """Markdown table cell: a literal | would end the cell."""
    return str(text).replace("|", "\\|")


def _table1_md(table1: list) -> str:
    lines = [
        "# Table 1: average modeling errors of the aerodynamic coefficients, %",
        "",
        "| coefficient | paper | ours | difference |",
        "|---|---:|---:|---:|",
    ]
    for r in table1:
        lines.append(
            f"| {r['coefficient']} | {r['paper_percent']:.1f} | "
            f"{r['ours_percent']:.4f} | {r['difference']:+.2g} |"
        )
    lines += [
        "",
        "Ours: E_j = 100 sum|Chat_j - C_j| / sum|C_j| over the Morelli fit grid "
        "(alpha -10..45 deg, beta -30..30 deg, 1-deg steps) with Chat_j = (1 + e_j) C_j.",
        "",
    ]
    return "\n".join(lines)


def _lyapunov_md(result: dict) -> list[str]:
    lines = [
        "",
        "## Lyapunov monitoring along the runs",
        "",
        "V1 = (|z1|^2 + |z2|^2)/2 (Eq. 34). D1 (Eq. 42) is Theorem 1's residual set with c1, c2 "
        "taken along the run; outside its threshold V1 must decrease (Eq. 40), a guarantee for "
        "the exact model only. D2 (Eq. 80) is Theorem 2's, with V2 computed with the unknown "
        "ideal weights taken as zero and membership decided with |Z-tilde| between |Z-hat| - "
        "Z_M and |Z-hat| + Z_M. rho = rho(I - ghat2^-1 g2), its largest value along the run.",
        "",
        "| run | c1 | rho max | V1 max | in D1 | V1 decreasing outside the threshold | "
        "certainly in D2 |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for s in result["runs"].values():
        ly = s["lyapunov"]
        d1, d2 = ly.get("d1"), ly.get("d2")
        if d1 is None:
            continue
        in_d2 = f"{100 * d2['fraction_certainly_inside']:.0f} %" if d2 else "-"
        lines.append(
            f"| {_cell(s['label'])} | {ly['c1']:.3f} | {ly['contraction_rho_max']:.3f} | "
            f"{d1['v1_max']:.2e} | {100 * d1['fraction_inside']:.0f} % | "
            f"{100 * d1['v1_decreasing_outside']:.0f} % | {in_d2} |"
        )
    return lines


def _ablation_md(result: dict) -> list[str]:
    runs = result["runs"]
    keys = ["adaptive_table1", *result["ablations"], "backstepping_table1"]
    keys.append("backstepping_matched_table1")
    lines = [
        "",
        "## Ablations and the effort-matched baseline (Table 1 error)",
        "",
        "Control effort = RMS surface-command rate over the run. The effort-matched "
        "backstepping has k2 raised (k1 kept) until its effort equals the adaptive "
        "controller's.",
        "",
        "| run | max abs error alpha / beta / phi [deg] | RMS surface rate [deg/s] | "
        "max weight norm |",
        "|---|---|---:|---:|",
    ]
    for k in keys:
        s = runs[k]
        e = s["max_abs_error_deg"]
        lines.append(
            f"| {_cell(s['label'])} | {e['alpha']:.3f} / {e['beta']:.3f} / {e['phi']:.3f} | "
            f"{s['rms_surface_rate_dps']:.2f} | {s['max_weight_norm']:.3f} |"
        )
    ad, bm = runs["adaptive_table1"], runs["backstepping_matched_table1"]
    better = max(ad["max_abs_error_deg"].values()) < max(bm["max_abs_error_deg"].values())
    lines += [
        "",
        "What this shows: "
        + (
            "the adaptive controller also beats backstepping at equal effort."
            if better
            else "at equal control effort, plain backstepping tracks better than the adaptive "
            "controller. The network does lower the error at the paper's gains (compare "
            "'network off'), but spending the same control effort on backstepping's k2 "
            "lowers it more: the adaptive controller's advantage over the paper's "
            "backstepping is mostly loop gain, not learning of the modeling error."
        ),
    ]
    return lines


def _report_md(result: dict, table1: list) -> str:
    runs = result["runs"]
    src = load("lee_kim_2001_table1").get("sources", [])
    lines = [
        "# Lee & Kim (2001), Sec. V, reproduced by flightctl",
        "",
        f"Trim: alpha = {result['alpha_trim_deg']:.4f} deg (paper: 2.659 deg), Morelli aero, "
        f"xcg 0.35, US-1976 atmosphere, 500 ft/s, 10,000 ft. {result['setup']}.",
        "",
        "## The paper's claims, checked",
        "",
        "| claim | ours | holds |",
        "|---|---|---|",
    ]
    for c in result["claims"]:
        cells = (c["claim"], c["ours"], "yes" if c["holds"] else "NO")
        lines.append("| " + " | ".join(_cell(v) for v in cells) + " |")
    lines += [
        "",
        "## Runs",
        "",
        "| run | diverged | max abs error alpha / beta / phi [deg] | rms phi [deg] | "
        "max abs de / da / dr [deg] | min V [ft/s] |",
        "|---|---|---|---:|---|---:|",
    ]
    for s in runs.values():
        e, d = s["max_abs_error_deg"], s["max_abs_deflection_deg"]
        div = _cell(f"yes, {s['reason']}") if s["diverged"] else "no"
        lines.append(
            f"| {s['label']} | {div} | {e['alpha']:.3f} / {e['beta']:.3f} / "
            f"{e['phi']:.3f} | {s['rms_error_deg']['phi']:.3f} | {d['elevator']:.2f} / "
            f"{d['aileron']:.2f} / {d['rudder']:.2f} | {s['min_speed_fps']:.1f} |"
        )
    lines += _ablation_md(result)
    lines += _lyapunov_md(result)
    lines += [
        "",
        "## What differs from the paper, in plain words",
        "",
        "- The paper's figures are missing from our copy of the text, so `fig3.png` and "
        "`fig4.png` are compared with what the text says of them (the claims above), not with "
        "digitised curves. They use the paper's layout: alpha, beta, phi and the three "
        "deflections against time; solid lines the controller, dotted the (filtered) command; "
        "in Fig. 4 adaptive solid and backstepping dashed.",
        "- Theorem 2 is implemented in the consistent form R1 (docs/theory/theorem2.md; NN output "
        "and robust term in angular-acceleration units). The literal printed form drops a g2 "
        "factor; with the Table 1 error it diverges (row above), so it cannot be what produced "
        "the paper's Fig. 4.",
        "- The paper neither gives its NN inputs, N2, initial weights, command-filter "
        f"parameters nor time step; the runs above used: {result['setup']}.",
        "- The paper assumes constant V (Assumption 2) while flying a 6-DOF model; we keep the "
        "full V dynamics with a PI autothrottle, so V dips during the 50-deg bank "
        f"(lowest {min(r['min_speed_fps'] for r in runs.values() if not r['diverged']):.0f} "
        "ft/s in the runs that did not diverge) "
        "and the controller neglects (dx2d/dV) V_dot as the paper does.",
        "- The paper says the modeling error was 'made arbitrarily'; we scale the controller's "
        "13 moment functions by (1 + Table1/100), which reproduces Table 1 exactly but is one "
        "choice among many with the same averages. With the exact model the adaptive "
        f"controller's largest error is {_max_err(runs['adaptive_exact']):.3f} deg against "
        f"{_max_err(runs['backstepping_exact']):.3f} deg for backstepping; with the error its "
        f"largest bank-angle error is {runs['adaptive_table1']['max_abs_error_deg']['phi']:.2f} "
        f"deg against {runs['backstepping_table1']['max_abs_error_deg']['phi']:.2f} deg.",
        "",
        f"Table 1 source: {src[0]['document'] if src else 'the paper'}.",
        "",
    ]
    return "\n".join(lines)
