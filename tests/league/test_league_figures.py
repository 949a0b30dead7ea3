"""The league's figures: drawn from a constructed result, their text inside the canvas."""

from __future__ import annotations

from flightctl.league.figures import front_figure


def _cell(scenario: str) -> dict:
    points = [
        {
            "s": s,
            "effort": 10.0 * s,
            "metric": 1.0 / s,
            "limit_share": 0.01 * s,
            "failures": "passes",
        }
        for s in (0.5, 1.0, 2.0)
    ]
    level = {"value": 1.0, "ci": [0.9, 1.1]}
    return {
        "scenario": scenario,
        "condition_label": "800 ft/s, 25000 ft, xcg 0.35",
        "primary_level": 0,
        "levels": [{"effort": 10.0, "kind": "reference"}],
        "winner": None,
        "verdict": "partly decided",
        "controllers": {
            c: {"points": points, "levels": [level]} for c in ("backstepping", "adaptive")
        },
    }


def test_a_long_cell_names_title_stays_inside_the_front_figure():
    results = {
        "league": {"controllers": ["backstepping", "adaptive"], "points": [0.5, 1.0, 2.0]},
        "report": {"metric": "rms_norm_error_deg", "statistic": "median"},
    }
    fig = front_figure(results, _cell("alpha-doublets-with-a-long-scenario-name"))
    fig.canvas.draw()
    box = fig._suptitle.get_window_extent()
    width, height = fig.canvas.get_width_height()
    assert 0 <= box.x0 and box.x1 <= width and box.y1 <= height, (box, width, height)


def _heat_cell(scenario: str) -> dict:
    cell = _cell(scenario)
    cell.update(flown=True)
    for c in cell["controllers"].values():
        c.update(fails_cell=False, failure_share=0.0)
        c["levels"] = [{"value": 1.0, "edge": False}]
    return cell


def _scenario_labels_overlap(scenarios) -> bool:
    from flightctl.league.figures import heatmap

    results = {
        "league": {"name": "grid", "controllers": ["backstepping", "adaptive"]},
        "report": {
            "metric": "rms_norm_error_deg",
            "statistic": "median",
            "reference": "backstepping",
        },
        "cells": [_heat_cell(s) for s in scenarios],
    }
    fig = heatmap(results)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    # every scenario's name is drawn once, above its columns or in its column's label
    texts = [t for t in ax.texts if t.get_text() in scenarios]
    texts += [t for t in ax.get_xticklabels() if t.get_text().split("\n")[0] in scenarios]
    assert {t.get_text().split("\n")[0] for t in texts} == set(scenarios)
    boxes = [t.get_window_extent(renderer) for t in texts]
    return any(a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[i + 1 :])


def test_the_heat_maps_scenario_names_never_overlap():
    """A fault grid has one column per scenario and failure case: the names no longer fit
    above their columns and go under them, turned up; a league's wide groups keep them
    above."""
    narrow = [f"moderate-turbulence [{f}]" for f in ("elevator-50", "elevator-25", "rudder-lost")]
    assert not _scenario_labels_overlap(narrow)
    assert not _scenario_labels_overlap(["paper", "paper", "bank-to-bank", "bank-to-bank"])
