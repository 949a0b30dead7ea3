"""Scenario files with an initial state, their own loop and a requirement: read, written back
exactly, flown from the stated state, and refused with one line when wrong."""

from __future__ import annotations

import math

import numpy as np
import pytest
import tomli_w

from flightctl.io import parse_toml
from flightctl.model.state import X
from flightctl.sim.scenario import (
    INITIAL_STATE_KEYS,
    benchmark_scenarios,
    library_scenarios,
    scenario,
    scenario_from_dict,
    scenario_to_dict,
)
from flightctl.sim.simulate import loop_config, setup_run
from flightctl.validation import ParameterError


def test_the_gcas_scenario_reads_writes_back_and_flies_from_its_state():
    sc = scenario("aerobench-gcas")
    assert "aerobench-gcas" in benchmark_scenarios()
    assert "aerobench-gcas" not in library_scenarios()  # leagues do not fly it
    again = scenario_from_dict(parse_toml(tomli_w.dumps(scenario_to_dict(sc)), "again"))
    assert again == sc
    x0 = sc.initial_state.state()
    assert x0[X.PHI] == -math.pi / 8 and x0[X.THETA] == -0.3 * math.pi / 2
    cfg = loop_config(sc.loop)
    assert cfg.controller.name == "gcas" and cfg.actuators is None
    assert cfg.dt_s == 1 / 30 and cfg.plant_aero.variant == "aerobench"
    setup = setup_run(cfg, sc)
    assert np.array_equal(setup.z0[: len(INITIAL_STATE_KEYS)], x0)


def _doc(**sections):
    base = {
        "name": "t",
        "speed_fps": 540.0,
        "altitude_ft": 1000.0,
        "duration_s": 1.0,
        "initial_state": dict(zip(INITIAL_STATE_KEYS, [540.0] + [0.0] * 10 + [1000.0, 9.0])),
    }
    base.update(sections)
    return {"scenario": base}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"initial_state": {"vt_fps": 540.0}}, "scenario.initial_state.alpha_deg must be"),
        ({"loop": {"controller": "lqg"}}, "scenario.loop.controller must be one of"),
        ({"loop": {"controller": "gcas", "dt_s": 0.5}}, "scenario.loop.dt_s must be"),
        ({"requirement": {"kind": "speed"}}, "scenario.requirement.kind must be one of"),
        ({"loop": {"controller": "gcas", "options": {"inner": [1]}}}, "options.inner must be"),
    ],
)
def test_bad_sections_are_one_line_errors(change, message):
    with pytest.raises((ParameterError, ValueError), match=message) as info:
        scenario_from_dict(_doc(**change))
    assert "\n" not in str(info.value)


def test_a_negative_speed_in_the_initial_state_is_refused():
    doc = _doc()
    doc["scenario"]["initial_state"]["vt_fps"] = -1.0
    with pytest.raises(ValueError, match="vt_fps = -1 must be positive"):
        scenario_from_dict(doc)


def test_a_campaign_refuses_a_scenario_that_flies_its_own_loop(tmp_path):
    from flightctl.campaigns.spec import example_spec, from_text

    own = tmp_path / "own.toml"
    own.write_text(tomli_w.dumps(scenario_to_dict(scenario("aerobench-gcas"))))
    text = example_spec().replace('source = "paper"', f'source = "{own}"')
    with pytest.raises(ValueError, match="scenario.source must be a scenario without"):
        from_text(text, "campaign.toml")
