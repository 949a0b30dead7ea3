"""The league's failure reasons: like reasons counted together, and printed with the range of
the values their runs measured, never as "g2 = # ..."."""

from __future__ import annotations

import pandas as pd

from flightctl.league.fronts import failure_reasons, with_ranges
from flightctl.metrics.failure import divergence_key

A = "diverged at t = 0.930 s: g2 near-singular (det 0.0012)"
B = "diverged at t = 1.500 s: g2 near-singular (det 0.0441)"


def test_like_reasons_share_a_key_and_print_their_range():
    keys = {divergence_key(r) for r in (A, B, A)}
    assert keys == {"g2 near-singular (det #)"}
    rows = pd.DataFrame(
        {
            "failed": [True, True, True, False],
            "failure_kind": ["diverged"] * 3 + [""],
            "failure_key": [divergence_key(r) for r in (A, B, A)] + [""],
            "failure": [A, B, A, ""],
        }
    )
    assert failure_reasons(rows) == {"diverged: g2 near-singular (det 0.0012 to 0.0441)": 3}
    assert with_ranges("diverged: g2 near-singular (det #)", [A]) == (
        "diverged: g2 near-singular (det 0.0012)"
    )


def test_a_key_without_numbers_is_kept_and_the_sides_count_apart():
    up = "diverged at t = 0.930 s: beta = 32.2 deg left the morelli envelope (-30 to 30 deg)"
    down = "diverged at t = 1.500 s: beta = -40.51 deg left the morelli envelope (-30 to 30 deg)"
    assert divergence_key(up) == "beta above the morelli envelope (-30 to 30 deg)"
    assert with_ranges("envelope: Nz below -2 g", ["at t = 1 s: Nz = -2.3 g"]) == (
        "envelope: Nz below -2 g"
    )
    rows = pd.DataFrame(
        {
            "failed": [True, True],
            "failure_kind": ["diverged", "diverged"],
            "failure_key": [divergence_key(up), divergence_key(down)],
            "failure": [up, down],
        }
    )
    assert set(failure_reasons(rows)) == {
        "diverged: beta above the morelli envelope (-30 to 30 deg)",
        "diverged: beta below the morelli envelope (-30 to 30 deg)",
    }
