"""Campaign spec validation: the example, round trips and every kind of bad input."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from flightctl.campaigns import distributions as dist
from flightctl.campaigns import spec as sp
from flightctl.io import parse_toml
from flightctl.uncertainty.modeling_error import MOMENT_COEFFICIENTS
from flightctl.validation import ParameterError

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
        (
            '[uncertainty]\nmass_rel = { distribution = "normal", std = -0.1 }\n',
            "uncertainty.mass_rel.std must be a number >= 0; got -0.1.",
        ),
        ('[uncertainty]\nmass_rel = { distribution = "normal", sigma = 0.1 }\n', "'sigma'"),
        (
            '[uncertainty]\nmass_rel = { distribution = "uniform", low = 0.1, high = 0.0 }\n',
            "uncertainty.mass_rel.high must be a number >= low (0.1); got 0.0.",
        ),
        ('[uncertainty]\nmass_rel = { distribution = "gamma", value = 1 }\n', "gamma"),
        (
            '[uncertainty]\nelevator_loss_rel = { distribution = "uniform", low = 0.5, high = 1.0 }\n',
            "uncertainty.elevator_loss_rel must be a distribution with values in [0, 1)",
        ),
        (
            '[uncertainty]\nactuator_tau_s = { distribution = "fixed", value = 0.05 }\n',
            "plant.actuators must be true when uncertainty.actuator_tau_s is sampled",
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
        ("[plant]\ndt_s = 0.0\n", "plant.dt_s must be a number in (0, 0.05]; got 0.0."),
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
        ('runs = 3\nseed = 1\ncontrollers = ["adaptive", "adaptive"]', "distinct"),
        ('runs = 3\ncontrollers = ["adaptive"]', "campaign.seed must be an int"),
    ],
)
def test_bad_campaign_table(campaign, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        sp.from_text(f"[campaign]\n{campaign}\n")


def test_not_toml():
    with pytest.raises(ValueError, match="not valid TOML"):
        sp.from_text("[campaign\n", "x.toml")


# ----------------------------------------------------------------------------- every declared key
MINIMAL = {"campaign": {"runs": 2, "seed": 1, "controllers": ["backstepping"]}}
VALID_DISTRIBUTION = {
    "none": {},
    "fixed": {"value": 0.0},
    "uniform": {"low": 0.0, "high": 0.0},
    "normal": {"std": 0.0},
    "table1": {},
}


def _with(path: list[str], value) -> dict:
    doc = copy.deepcopy(MINIMAL)
    table = doc
    for key in path[:-1]:
        table = table.setdefault(key, {})
    table[path[-1]] = value
    return doc


def _bad_documents():
    """(field, document with a bad value of that field) for every key the spec declares."""
    for key, decl in sp.TOP_KEYS.items():
        yield key, {**copy.deepcopy(MINIMAL), key: decl.constraint.invalid()}
    for table, keys in (
        ("campaign", sp.CAMPAIGN_KEYS),
        ("scenario", sp.SCENARIO_KEYS),
        ("plant", sp.PLANT_KEYS),
        ("uncertainty", sp.UNCERTAINTY_KEYS),
    ):
        for key, decl in keys.items():
            yield f"{table}.{key}", _with([table, key], decl.constraint.invalid())
    for key, decl in dist.MOMENT_FACTOR_KEYS.items():
        yield (
            f"uncertainty.moment_factors.{key}",
            _with(["uncertainty", "moment_factors", key], decl.constraint.invalid()),
        )
    # The keys of every distribution kind, wherever a distribution is accepted.
    places = [(["uncertainty", n], dist.KINDS) for n in sp.SCALARS]
    places += [(["uncertainty", "moment_factors"], dist.FACTOR_KINDS)]
    places += [
        (["uncertainty", "moment_factors", n], dist.FACTOR_KINDS) for n in MOMENT_COEFFICIENTS
    ]
    for path, kinds in places:
        where = ".".join(path)
        yield f"{where}.distribution", _with(path, {"distribution": "no-such-kind"})
        for kind in kinds:
            for key, decl in dist.DISTRIBUTION_KEYS[kind].items():
                table = {"distribution": kind, **VALID_DISTRIBUTION[kind]}
                table[key] = decl.constraint.invalid()
                yield f"{where}.{key}", _with(path, table)


BAD_DOCUMENTS = list(_bad_documents())


def test_every_declared_key_is_fed_a_bad_value():
    fields = {f for f, _ in BAD_DOCUMENTS}
    declared = {f"campaign.{k}" for k in sp.CAMPAIGN_KEYS} | {f"plant.{k}" for k in sp.PLANT_KEYS}
    declared |= {
        f"uncertainty.{n}.{k}" for n in sp.SCALARS for k in dist.DISTRIBUTION_KEYS["normal"]
    }
    declared |= {f"uncertainty.moment_factors.{k}" for k in dist.DISTRIBUTION_KEYS["table1"]}
    assert declared <= fields
    assert len(BAD_DOCUMENTS) == len(fields)  # one bad document per field


@pytest.mark.parametrize("field, doc", BAD_DOCUMENTS, ids=[f for f, _ in BAD_DOCUMENTS])
def test_bad_value_of_a_declared_key_names_it_in_one_line(field, doc):
    with pytest.raises(ParameterError) as info:
        sp.from_dict(doc)
    text = str(info.value)
    assert info.value.field == field, text
    assert text.startswith(f"{field} must be ") and "; got " in text and text.endswith("."), text
    assert "\n" not in text


def test_the_minimal_document_is_valid():
    s = sp.from_dict(copy.deepcopy(MINIMAL))
    assert (s.runs, s.seed, s.controllers) == (2, 1, ("backstepping",))
    assert (s.chunk_runs, s.aero, s.dt_s) == (sp.DEFAULT_CHUNK_RUNS, "morelli", 0.005)


def test_message_form_example():
    with pytest.raises(ValueError) as info:
        sp.from_text('[campaign]\nruns = -3\nseed = 1\ncontrollers = ["adaptive"]\n', "x.toml")
    assert str(info.value) == "x.toml: campaign.runs must be an int in [1, 10000000]; got -3."


def test_with_runs_names_the_field():
    s = sp.from_dict(copy.deepcopy(MINIMAL))
    with pytest.raises(ParameterError, match=r"^campaign.runs must be an int in \[1, 10000000\]"):
        s.with_runs(0)
    assert s.with_runs(7).runs == 7


def test_controller_names_come_from_the_registry(monkeypatch):
    from flightctl.control import registry

    doc = _with(["campaign", "controllers"], ["new-law"])
    with pytest.raises(ParameterError, match="new-law"):
        sp.from_dict(copy.deepcopy(doc))
    from dataclasses import dataclass

    from flightctl.control.backstepping import Backstepping

    @dataclass(frozen=True)
    class NewLaw(Backstepping):
        name = "new-law"

    registry.register(NewLaw)
    try:
        assert sp.from_dict(doc).controllers == ("new-law",)
    finally:
        registry.unregister("new-law")


def test_unknown_key_names_the_table_and_the_key():
    with pytest.raises(ParameterError) as info:
        sp.from_dict(_with(["plant", "actuator"], True))
    assert info.value.field == "plant"
    assert "unknown key(s) 'actuator'" in str(info.value) and "actuators" in str(info.value)


def test_example_is_a_package_data_file():
    from importlib import resources

    text = resources.files("flightctl.data").joinpath("campaign_example.toml").read_text()
    assert text == sp.example_spec()
    assert "[uncertainty.moment_factors]" in text


def test_to_toml_is_read_back_by_a_toml_reader(small_spec):
    doc = parse_toml(small_spec.to_toml(), "again")
    assert doc == small_spec.to_dict()
