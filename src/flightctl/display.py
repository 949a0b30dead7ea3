"""Rich display in a notebook: the HTML tables of the results objects' ``_repr_html_``.

Jupyter shows an object by its ``_repr_html_`` when it has one. ``Trajectory``,
``LinearModel``, ``TrimResult`` and the campaign, league and tuning results build theirs from
``html_table``: a caption and (name, value) rows, every text escaped. A base module: it
imports nothing from flightctl.
"""

from __future__ import annotations

import html
import math
from collections.abc import Iterable, Sequence


def fmt(value, digits: int = 4) -> str:
    """``value`` as short text: floats to ``digits`` significant digits, None as a dash."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "NaN" if math.isnan(value) else f"{value:.{digits}g}"
    return str(value)


def html_table(caption: str, rows: Iterable[tuple[str, object]]) -> str:
    """A two-column table (name, value) under ``caption``."""
    body = "".join(
        f"<tr><th style='text-align:left'>{html.escape(str(k))}</th>"
        f"<td style='text-align:left'>{html.escape(fmt(v))}</td></tr>"
        for k, v in rows
    )
    return f"<table>{_caption(caption)}{body}</table>"


def record_rows(record: dict) -> list[tuple[str, object]]:
    """(name, value) rows of a JSON-ready record's scalars; lists joined, dicts left out."""
    rows: list[tuple[str, object]] = []
    for key, value in record.items():
        if isinstance(value, dict):
            continue
        if isinstance(value, (list, tuple)):
            if not value:
                continue
            value = ", ".join(fmt(v) for v in value)
        rows.append((key, value))
    return rows


def html_matrix(caption: str, rows: Sequence[str], cols: Sequence[str], values) -> str:
    """A labelled matrix (``values[i][j]`` at row ``rows[i]``, column ``cols[j]``)."""
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join(
        f"<tr><th style='text-align:left'>{html.escape(r)}</th>"
        + "".join(f"<td>{html.escape(fmt(float(v), 3))}</td>" for v in values[i])
        + "</tr>"
        for i, r in enumerate(rows)
    )
    return f"<table>{_caption(caption)}<tr><th></th>{head}</tr>{body}</table>"


def _caption(text: str) -> str:
    return f"<caption style='text-align:left'><b>{html.escape(text)}</b></caption>"


__all__ = ["fmt", "html_matrix", "html_table", "record_rows"]
