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


def test_experiment_results_show_their_counts():
    from flightctl.campaigns.runner import ExperimentResult

    r = ExperimentResult(Path("out"), "campaign", 8, ("backstepping",), (1.0,), 1, 1, 4, 3, 1,
                         6, 2.0, 1.0, {})  # fmt: skip
    text = r._repr_html_()
    assert "ExperimentResult" in text and ">backstepping<" in text and ">3<" in text
    assert "<th style='text-align:left'>runs_per_s</th><td style='text-align:left'>3</td>" in text
