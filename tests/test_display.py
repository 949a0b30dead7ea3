"""The notebook tables (``_repr_html_``): escaped, and saying what the objects hold."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from flightctl.display import html_matrix, html_table, record_rows


def test_tables_escape_what_they_show():
    text = html_table("a <b>", [("x & y", "<script>"), ("n", 0.123456789), ("none", None)])
    assert "<script>" not in text and "&lt;script&gt;" in text and "x &amp; y" in text
    assert ">0.1235<" in text and ">-<" in text
    m = html_matrix("A", ["r<1"], ["c1", "c2"], np.array([[1.0, math.nan]]))
    assert "r&lt;1" in m and ">NaN<" in m and m.count("<td>") == 2


def test_record_rows_keep_scalars_and_join_lists():
    rows = dict(record_rows({"a": 1, "b": [1, 2.5], "c": {"x": 1}, "d": [], "e": True}))
    assert rows == {"a": 1, "b": "1, 2.5", "e": True}


def test_campaign_and_league_results_show_their_counts_and_standing():
    from flightctl.campaigns.runner import CampaignResult
    from flightctl.league.runner import LeagueResult

    c = CampaignResult(Path("out"), 8, ("backstepping",), 4, 3, 1, 2.0, 1.0, {}, runs_computed=6)
    text = c._repr_html_()
    assert "CampaignResult" in text and ">backstepping<" in text and ">3<" in text
    assert "<th style='text-align:left'>runs_per_s</th><td style='text-align:left'>3</td>" in text
    overall = {
        "a": {"cells_won": 1, "cells_flown": 2, "mean_rank": 1.5, "runs_failed": 0, "runs": 4},
        "b": {"cells_won": 1, "cells_flown": 2, "mean_rank": 1.25, "runs_failed": 1, "runs": 4},
    }
    lg = LeagueResult(Path("l"), 2, ("a", "b"), 2, 2, 2, 2, 0, 8, 3.0, 1.0,
                      {"overall": overall, "failed_cells": []})  # fmt: skip
    text = lg._repr_html_()
    assert text.index(">b<") < text.index(">a<")  # best mean rank first
    assert "1 / 4 runs failed" in text
