"""The league's failure reasons: like reasons counted together, and printed with the range of
the values their runs measured, never as "alpha = # deg"."""

from __future__ import annotations

from flightctl.league.results import _measured, _with_ranges, failure_key

A = "diverged at t = 0.930 s: beta = 32.2 deg left the morelli envelope (-30 to 30 deg)"
B = "diverged at t = 1.500 s: beta = -40.51 deg left the morelli envelope (-30 to 30 deg)"


def test_like_reasons_share_a_key_and_print_their_range():
    rows = [{"diverged": True, "reason": r} for r in (A, B, A)]
    keys = {failure_key(r) for r in rows}
    assert keys == {"diverged: beta = # deg left the morelli envelope (-30 to 30 deg)"}
    text = _with_ranges(keys.pop(), [_measured(r) for r in rows])
    assert text == "diverged: beta = -40.51 to 32.2 deg left the morelli envelope (-30 to 30 deg)"
    one = _with_ranges(failure_key(rows[0]), [_measured(rows[0])])
    assert one == "diverged: beta = 32.2 deg left the morelli envelope (-30 to 30 deg)"


def test_an_envelope_failure_has_no_numbers_to_range():
    row = {"diverged": False, "envelope_limits_violated": "nz"}
    assert _with_ranges(failure_key(row), [_measured(row)]) == "left the envelope (nz)"
