"""Campaign spec validation: the example, round trips and every kind of bad input."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from flightctl.campaigns import spec as sp

TABLE1 = json.loads(
    (Path(sp.__file__).resolve().parents[1] / "data" / "lee_kim_2001_table1.json").read_text()
)["average_error_percent"]


def test_example_parses_with_documented_defaults():
    s = sp.from_text(sp.example_spec(), "example")
    assert s.runs == 200
    assert s.controllers == ("backstepping", "adaptive")
    assert s.factors.default.kind == "table1"


def test_toml_round_trip(small_spec):
    again = sp.from_text(small_spec.to_toml(), "again")
    assert again == small_spec
    assert again.fingerprint() == small_spec.fingerprint()


def test_fingerprint_ignores_name_but_not_runs(small_spec):
    from dataclasses import replace

    assert replace(small_spec, name="other").fingerprint() == small_spec.fingerprint()
    assert small_spec.with_runs(9).fingerprint() != small_spec.fingerprint()


def test_table1_random_signs_only_where_admissible():
    s = sp.from_text(
        '[campaign]\nruns = 1\nseed = 0\ncontrollers = ["adaptive"]\n'
        '[uncertainty.moment_factors]\ndistribution = "table1"\n'
    )
    for name, pct in TABLE1.items():
        limit = -0.5 if name in ("Clda", "Cldr", "Cmde", "Cnda", "Cndr") else -1.0
        assert s.factors.random_sign(name) == (-pct / 100 > limit), name


BASE = '[campaign]\nruns = 4\nseed = 1\ncontrollers = ["backstepping"]\n'


@pytest.mark.parametrize(
    "extra, message",
    [
        ("[campaign.extra]\nx = 1\n", "unknown key"),
        ("[plant]\nactuator = true\n", "unknown key(s) 'actuator'"),
        ('[uncertainty]\nmass = { distribution = "normal", std = 0.1 }\n', "unknown key(s) 'mass'"),
        ('[uncertainty]\nmass_rel = { distribution = "normal", std = -0.1 }\n', "negative"),
        ('[uncertainty]\nmass_rel = { distribution = "normal", sigma = 0.1 }\n', "'sigma'"),
        (
            '[uncertainty]\nmass_rel = { distribution = "uniform", low = 0.1, high = 0.0 }\n',
            "low = 0.1 > high",
        ),
        ('[uncertainty]\nmass_rel = { distribution = "gamma", value = 1 }\n', "gamma"),
        (
            '[uncertainty]\nelevator_loss_rel = { distribution = "uniform", low = 0.5, high = 1.0 }\n',
            "outside the domain",
        ),
        (
            '[uncertainty]\nactuator_tau_s = { distribution = "fixed", value = 0.05 }\n',
            "plant.actuators = true",
        ),
        (
            '[uncertainty.moment_factors]\ndistribution = "uniform"\nlow = -0.6\nhigh = 0.2\n',
            "flips a control derivative's sign",
        ),
        (
            '[uncertainty.moment_factors.Cmde]\ndistribution = "normal"\nstd = 0.2\n',
            "flips a control derivative's sign",
        ),
        ('[uncertainty.moment_factors]\ndistribution = "fixed"\nvalue = -1.2\n', "zeroes or flips"),
        ('[uncertainty.moment_factors]\ndistribution = "table1"\nsigns = "maybe"\n', "maybe"),
        ('[uncertainty.moment_factors]\ndistribution = "table1"\nscale = -1.0\n', "scale"),
        ("[plant]\ndt_s = 0.0\n", "dt_s"),
        ('[scenario]\nsource = "nowhere.toml"\n', "nowhere.toml"),
    ],
)
def test_bad_spec_one_line(extra, message):
    with pytest.raises(ValueError) as info:
        sp.from_text(BASE + extra, "bad.toml")
    text = str(info.value)
    assert message in text
    assert "\n" not in text
    assert text.startswith("bad.toml: ")


@pytest.mark.parametrize(
    "campaign, message",
    [
        ('runs = -3\nseed = 1\ncontrollers = ["adaptive"]', "campaign.runs"),
        ('runs = 3\nseed = 1.5\ncontrollers = ["adaptive"]', "campaign.seed"),
        ('runs = 3\nseed = 1\ncontrollers = ["pid"]', "pid"),
        ('runs = 3\nseed = 1\ncontrollers = ["adaptive", "adaptive"]', "twice"),
        ('runs = 3\ncontrollers = ["adaptive"]', "missing key(s) 'seed'"),
    ],
)
def test_bad_campaign_table(campaign, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        sp.from_text(f"[campaign]\n{campaign}\n")


def test_not_toml():
    with pytest.raises(ValueError, match="not valid TOML"):
        sp.from_text("[campaign\n", "x.toml")
