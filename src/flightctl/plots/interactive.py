"""Interactive (plotly) versions of the figures, for the offline report.html.

The same content as the PNGs of ``flightctl.plots.response`` and ``flightctl.plots.campaign``,
with zoom and hover: the time responses of Figs. 3 and 4, a campaign's error CDFs per
controller and its errors against each sampled parameter. Every number shown on hover is in
degrees (angles) or the parameter's own unit (its column name says which). Figures are plain
``plotly.graph_objects.Figure`` objects; ``flightctl.report.html`` puts them on a page.
"""

from __future__ import annotations

import numpy as np
import plotly.graph_objects as go
from plotly.subplots import make_subplots

from flightctl.campaigns.columns import CHANNELS, SURFACES
from flightctl.campaigns.stats import pooled_most_influential, varying_parameters
from flightctl.units import DEG_PER_RAD as DEG

SYMBOL = {
    "alpha": "α",
    "beta": "β",
    "phi": "φ",
    "elevator": "δe",
    "aileron": "δa",
    "rudder": "δr",
}
"""axis and hover names (Unicode: the page works offline, without MathJax)"""

DASH = {"-": "solid", "--": "dash", ":": "dot", "-.": "dashdot"}
"""matplotlib line styles (the PNG figures' run lists) as plotly dashes"""
COLORS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b", "#e377c2")
RESPONSE_PANELS = (("alpha", "beta", "phi"), ("elevator", "aileron", "rudder"))
"""left column: x1 = (alpha, beta, phi); right column: the surfaces (the paper's layout)"""


def _color(i: int) -> str:
    return COLORS[i % len(COLORS)]


def response_figure(runs, title: str | None = None, command_from=None) -> go.Figure:
    """alpha, beta, phi (left) and the three surface positions (right) against time.

    ``runs``: sequence of (Trajectory, label, style), the style a matplotlib line style
    ("-", "--", ":", "-.": the run lists of ``plot_response``) or a plotly dash name.
    The filtered command x1d of ``command_from`` (default: the first run) is drawn dotted in
    the left column. One trace per run and panel, plus the three commands, plus a marker at
    the last sample of each diverged run in each panel.
    """
    ref = command_from or runs[0][0]
    fig = make_subplots(
        rows=3,
        cols=2,
        shared_xaxes=True,
        vertical_spacing=0.06,
        horizontal_spacing=0.08,
    )
    for i, (traj, label, style) in enumerate(runs):
        dash = DASH.get(style, style)
        for col, names in enumerate(RESPONSE_PANELS, start=1):
            data = traj.x1 if col == 1 else traj.surfaces
            for j, name in enumerate(names):
                y = data[:, j] * DEG
                fig.add_trace(
                    go.Scatter(
                        x=traj.time_s,
                        y=y,
                        mode="lines",
                        name=label,
                        legendgroup=label,
                        showlegend=(col == 1 and j == 0),
                        line={"color": _color(i), "dash": dash, "width": 1.6},
                        hovertemplate=f"{label}<br>t = %{{x:.3f}} s<br>{SYMBOL[name]} = "
                        "%{y:.3f} deg<extra></extra>",
                    ),
                    row=j + 1,
                    col=col,
                )
                if traj.diverged and len(traj.time_s):
                    fig.add_trace(
                        go.Scatter(
                            x=traj.time_s[-1:],
                            y=y[-1:],
                            mode="markers",
                            marker={"symbol": "x", "color": "red", "size": 9},
                            name=f"{label}: diverged",
                            legendgroup=label,
                            showlegend=False,
                            hovertemplate=f"{label} diverged: {traj.reason}<br>t = %{{x:.3f}} "
                            "s<extra></extra>",
                        ),
                        row=j + 1,
                        col=col,
                    )
    for j, name in enumerate(RESPONSE_PANELS[0]):
        fig.add_trace(
            go.Scatter(
                x=ref.time_s,
                y=ref.references[:, j] * DEG,
                mode="lines",
                name="command (filtered)",
                legendgroup="command",
                showlegend=j == 0,
                line={"color": "black", "dash": "dot", "width": 1.4},
                hovertemplate=f"command (filtered)<br>t = %{{x:.3f}} s<br>{SYMBOL[name]}_d = "
                "%{y:.3f} deg<extra></extra>",
            ),
            row=j + 1,
            col=1,
        )
    for col, names in enumerate(RESPONSE_PANELS, start=1):
        for j, name in enumerate(names):
            fig.update_yaxes(title_text=f"{SYMBOL[name]} [deg]", row=j + 1, col=col)
        fig.update_xaxes(title_text="time [s]", row=3, col=col)
    fig.update_layout(
        title=title,
        margin={"t": 70 if title else 30},
        height=820,
        hovermode="closest",
        template="plotly_white",
        legend={"orientation": "h", "y": -0.08},
    )
    return fig


def _ecdf(values: np.ndarray, samples: np.ndarray):
    """(sorted finite values, their CDF levels, their sample numbers)."""
    ok = np.isfinite(values)
    order = np.argsort(values[ok], kind="stable")
    v, s = values[ok][order], samples[ok][order]
    return v, np.arange(1, v.size + 1) / max(v.size, 1), s


def _controllers(df) -> list:
    return list(dict.fromkeys(df["controller"]))


def cdf_figure(df) -> go.Figure:
    """Empirical CDFs of the max tracking errors (top row) and max deflections (bottom row),
    one trace per controller and panel with data, over the runs that did not diverge. The
    error axes are logarithmic when every value is positive."""
    fig = make_subplots(
        rows=2,
        cols=3,
        vertical_spacing=0.16,
        horizontal_spacing=0.07,
        subplot_titles=[f"max |{SYMBOL[c]} error|" for c in CHANNELS]
        + [f"max |{SYMBOL[s]}|" for s in SURFACES],
    )
    good = df[~df["diverged"].astype(bool)]
    for i, c in enumerate(_controllers(df)):
        d = good[good["controller"] == c]
        n_div = int(((df["controller"] == c) & df["diverged"].astype(bool)).sum())
        label = f"{c} ({n_div} of {n_div + len(d)} diverged)"
        shown = False
        for row, names, metric in (
            (1, CHANNELS, "max_abs_error_{}_deg"),
            (2, SURFACES, "max_abs_deflection_{}_deg"),
        ):
            for j, name in enumerate(names):
                x, y, s = _ecdf(d[metric.format(name)].to_numpy(float), d["sample"].to_numpy())
                if not x.size:
                    continue
                what = f"max |{SYMBOL[name]} error|" if row == 1 else f"max |{SYMBOL[name]}|"
                fig.add_trace(
                    go.Scatter(
                        x=x,
                        y=y,
                        customdata=s,
                        mode="lines+markers",
                        line={"shape": "hv", "color": _color(i)},
                        marker={"size": 4},
                        name=label,
                        legendgroup=c,
                        showlegend=not shown,
                        hovertemplate=f"{c}, sample %{{customdata}}<br>{what} = %{{x:.3f}} deg"
                        "<br>fraction of runs = %{y:.3f}<extra></extra>",
                    ),
                    row=row,
                    col=j + 1,
                )
                shown = True
    for j, ch in enumerate(CHANNELS):
        v = good[f"max_abs_error_{ch}_deg"].to_numpy(float)
        v = v[np.isfinite(v)]
        log = v.size and np.all(v > 0)
        fig.update_xaxes(title_text="deg", type="log" if log else "linear", row=1, col=j + 1)
        fig.update_xaxes(title_text="deg", row=2, col=j + 1)
    fig.update_yaxes(title_text="fraction of runs", range=[0, 1.02], col=1)
    title = "Max tracking errors and deflections, runs that did not diverge"
    if len(df) and not len(good):
        title += f": all {len(df)} runs diverged, nothing to show"
    fig.update_layout(title=title, height=640, template="plotly_white", hovermode="closest")
    return fig


def _factor_hover(controller: str, channel: str, param: str) -> str:
    return (
        f"{controller}, sample %{{customdata}}<br>{param} = %{{x:.4g}}<br>"
        f"max |{SYMBOL[channel]} error| = %{{y:.3f}} deg<extra></extra>"
    )


def factor_figure(df) -> tuple[go.Figure, list[str]]:
    """Each max tracking error against one sampled parameter, one trace per controller and
    channel; a menu chooses the parameter (all that vary), starting with the one most
    rank-correlated with the alpha error. Returns (figure, the parameters of the menu)."""
    good = df[~df["diverged"].astype(bool)]
    params = varying_parameters(df)
    ctrls = _controllers(df)
    fig = make_subplots(
        rows=1,
        cols=3,
        horizontal_spacing=0.07,
        subplot_titles=[f"max |{SYMBOL[c]} error|" for c in CHANNELS],
    )
    if not params or not len(good):
        why = "no sampled parameter varies" if not params else "every run diverged"
        fig.update_layout(title=f"Errors against the sampled parameters: {why}", height=420)
        return fig, []
    first = pooled_most_influential(good, params, "max_abs_error_alpha_deg", ctrls) or params[0]
    order = [first, *(p for p in params if p != first)]
    xs, hovers = [], []  # per trace: the x data and the hover text of each menu entry
    for i, c in enumerate(ctrls):
        d = good[good["controller"] == c]
        for j, ch in enumerate(CHANNELS):
            fig.add_trace(
                go.Scatter(
                    x=d[first].to_numpy(float),
                    y=d[f"max_abs_error_{ch}_deg"].to_numpy(float),
                    customdata=d["sample"].to_numpy(),
                    mode="markers",
                    marker={"color": _color(i), "size": 6, "opacity": 0.7},
                    name=c,
                    legendgroup=c,
                    showlegend=j == 0,
                    hovertemplate=_factor_hover(c, ch, first),
                ),
                row=1,
                col=j + 1,
            )
            xs.append([d[p].to_numpy(float) for p in order])
            hovers.append([_factor_hover(c, ch, p) for p in order])
    buttons = []
    for k, p in enumerate(order):
        buttons.append(
            {
                "label": p,
                "method": "update",
                "args": [
                    {"x": [x[k] for x in xs], "hovertemplate": [h[k] for h in hovers]},
                    {f"xaxis{'' if j == 0 else j + 1}.title.text": p for j in range(3)},
                ],
            }
        )
    for j in range(3):
        fig.update_xaxes(title_text=first, row=1, col=j + 1)
    fig.update_yaxes(title_text="deg", col=1)
    fig.update_layout(
        title="Max tracking error against a sampled parameter (choose it in the menu)",
        height=470,
        template="plotly_white",
        hovermode="closest",
        updatemenus=[{"buttons": buttons, "x": 1.0, "xanchor": "right", "y": 1.22}],
    )
    return fig, order


def front_figure(results: dict, cell: dict) -> go.Figure:
    """A league cell's fronts (``flightctl.league.results``): the metric against the effort
    and against the limit-time share, one curve per controller through its front points in
    order of s (open markers: points that fail; hover: s, the failure share), the cell's effort
    levels as vertical lines (the primary one solid) and each controller's value at the
    primary level with its interval."""
    rep = results["report"]
    fig = make_subplots(rows=1, cols=2, shared_yaxes=True, horizontal_spacing=0.06)
    p = cell["primary_level"]
    for i, lv in enumerate(cell["levels"]):
        fig.add_vline(
            x=lv["effort"], line_dash="solid" if i == p else "dash", line_color="#888888",
            line_width=1.4 if i == p else 0.8, row=1, col=1,
        )  # fmt: skip
    for k, c in enumerate(results["league"]["controllers"]):
        f = cell["controllers"][c]
        pts = [q for q in f["points"] if q["effort"] is not None and q["metric"] is not None]
        if not pts:
            continue
        hover = [
            f"{c}<br>s = {q['s']:.3g}<br>failed {q['failed']} / {q['runs']} ({q['failures']})"
            for q in pts
        ]
        symbols = ["circle-open" if q["failures"] == "fails" else "circle" for q in pts]
        for col, key in ((1, "effort"), (2, "limit_share")):
            fig.add_trace(
                go.Scatter(
                    x=[q[key] for q in pts],
                    y=[q["metric"] for q in pts],
                    mode="lines+markers",
                    name=c,
                    legendgroup=c,
                    showlegend=col == 1,
                    line={"color": _color(k)},
                    marker={"symbol": symbols, "size": [11 if q["s"] == 1.0 else 7 for q in pts]},
                    hovertext=hover,
                    hoverinfo="text+x+y",
                ),
                row=1,
                col=col,
            )
        v = f["levels"][p] if p is not None else None
        if v is not None and v["ci"][0] is not None and v["ci"][1] is not None:
            fig.add_trace(
                go.Scatter(
                    x=[cell["levels"][p]["effort"]],
                    y=[v["value"]],
                    mode="markers",
                    marker={"symbol": "square", "color": _color(k), "size": 7},
                    error_y={
                        "type": "data",
                        "symmetric": False,
                        "array": [v["ci"][1] - v["value"]],
                        "arrayminus": [v["value"] - v["ci"][0]],
                    },
                    legendgroup=c,
                    showlegend=False,
                    hovertext=f"{c} at the primary level (s = {v['s']:.3g})",
                    hoverinfo="text+y",
                ),
                row=1,
                col=1,
            )
    fig.update_xaxes(title_text=f"{rep['statistic']} RMS surface rate [deg/s]", row=1, col=1)
    fig.update_xaxes(title_text=f"{rep['statistic']} share of time at a limit", row=1, col=2)
    fig.update_yaxes(title_text=f"{rep['statistic']} {rep['metric']}", row=1, col=1)
    fig.update_layout(height=420, template="plotly_white", hovermode="closest")
    return fig


__all__ = ["cdf_figure", "factor_figure", "front_figure", "response_figure"]
