"""The declared checks (``flightctl.validation``) and the optional-dependency guard.

(Base modules used by the campaign spec first; they belong beside ``tests/test_cli*.py`` once other
layers use them.)
"""

from __future__ import annotations

import math

import pytest

from flightctl.optional import missing, require
from flightctl.validation import (
    MISSING,
    AnyOf,
    Boolean,
    Interval,
    Key,
    ListOf,
    Options,
    ParameterError,
    String,
    Table,
    check,
    check_table,
    show,
)

CONSTRAINTS = [
    Interval(int, 1, 10_000_000),
    Interval(int, 0, None),
    Interval(float, 0, None, closed="neither"),
    Interval(float, 0, 0.05, closed="right"),
    Interval(float, None, 1.0, closed="left"),
    Interval(float),
    Options(("morelli", "tables")),
    Boolean(),
    String(),
    String(".toml", "a .toml file"),
    Table(),
    ListOf(Options(("a", "b"))),
    AnyOf(Options(("paper",)), String(".toml", "a .toml file")),
]


@pytest.mark.parametrize("constraint", CONSTRAINTS, ids=str)
def test_invalid_example_is_refused_in_the_one_form(constraint):
    bad = constraint.invalid()
    assert not constraint.accepts(bad)
    with pytest.raises(ParameterError) as info:
        check("table.key", bad, constraint)
    assert str(info.value) == f"table.key must be {constraint.describe()}; got {show(bad)}."


@pytest.mark.parametrize(
    "constraint, text",
    [
        (Interval(int, 1, 10_000_000), "an int in [1, 10000000]"),
        (Interval(int, 1, None), "an int >= 1"),
        (Interval(float, 0, None, closed="neither"), "a number > 0"),
        (Interval(float, 0, 0.05, closed="right"), "a number in (0, 0.05]"),
        (Interval(float, 0.0, 1.0, closed="left"), "a number in [0, 1)"),
        (Interval(float, None, 2.5), "a number <= 2.5"),
        (Interval(float), "a finite number"),
        (Options(("morelli", "tables")), 'one of "morelli", "tables"'),
        (Options(("paper",)), '"paper"'),
    ],
)
def test_descriptions(constraint, text):
    assert constraint.describe() == text


def test_interval_types_and_bounds():
    ints = Interval(int, 1, 3)
    assert ints.accepts(1) and ints.accepts(3)
    assert not ints.accepts(True) and not ints.accepts(2.0) and not ints.accepts(4)
    reals = Interval(float, 0, 1, closed="neither")
    assert Interval(float, 0, 1).accepts(1) and check("x", 1, Interval(float)) == 1.0
    assert isinstance(check("x", 1, Interval(float)), float)
    assert not reals.accepts(0.0) and not reals.accepts(1.0) and reals.accepts(0.5)
    for bad in (math.nan, math.inf, "0.5", None, False):
        assert not Interval(float).accepts(bad), bad


def test_list_of_distinct_entries():
    names = ListOf(Options(("a", "b")))
    assert names.accepts(["a", "b"]) and check("x", ["b"], names) == ("b",)
    assert not names.accepts(["a", "a"]) and not names.accepts([]) and not names.accepts("a")


def test_options_read_at_every_check():
    values = ["a"]
    opts = Options(lambda: tuple(values))
    assert not opts.accepts("b")
    values.append("b")
    assert opts.accepts("b")


def test_check_table_defaults_unknown_and_missing():
    keys = {"runs": Key(Interval(int, 1, None)), "aero": Key(Options(("m", "t")), "m")}
    assert check_table("campaign", {"runs": 2}, keys) == {"runs": 2, "aero": "m"}
    with pytest.raises(ParameterError) as info:
        check_table("campaign", {"runs": 2, "aer": "t"}, keys)
    assert info.value.field == "campaign"
    assert str(info.value) == (
        "campaign must be a table with only the keys runs, aero; got unknown key(s) 'aer'."
    )
    with pytest.raises(ParameterError) as info:
        check_table("campaign", {"aero": "t"}, keys)
    assert str(info.value) == (
        "campaign.runs must be an int >= 1; got no value (the key is required)."
    )
    with pytest.raises(ParameterError, match="^the document must be a table; got 3.$"):
        check_table("", 3, keys)


def test_renamed_keeps_the_message_but_the_field():
    err = ParameterError("campaign.runs", "an int >= 1", "0")
    assert str(err.renamed("--runs")) == "--runs must be an int >= 1; got 0."
    assert isinstance(err, ValueError)


def test_show_writes_toml_values():
    assert show(True) == "true" and show("a") == '"a"' and show([1, "b"]) == '[1, "b"]'
    assert show(MISSING).startswith("no value")


def test_require_names_the_extra():
    require("json", "math")
    assert missing("json", "flightctl_no_such_module") == ["flightctl_no_such_module"]
    with pytest.raises(ValueError) as info:
        require("flightctl_no_such_module", extra="campaign", purpose="campaigns")
    text = str(info.value)
    assert "flightctl_no_such_module is not installed" in text
    assert "pip install 'flightctl[campaign]'" in text and "\n" not in text
