"""simulate --speed-fps / --altitude-ft / --xcg: the scenario flown at another flight condition
and c.g. The references are independent: a scenario file written at that condition, and the
trim of the truth at that c.g. computed through the public API."""

from __future__ import annotations

import json
from dataclasses import replace

import pytest

from flightctl.cli import main


def _run(capsys, *args) -> dict:
    assert main(["simulate", "--duration-s", "1.5", "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_speed_and_altitude_fly_as_a_scenario_file_at_that_condition(capsys, tmp_path):
    flags = _run(capsys, "--speed-fps", "600", "--altitude-ft", "15000")
    from flightctl.sim.scenario import paper_scenario

    paper = paper_scenario()
    lines = ["[scenario]", 'name = "paper"', "speed_fps = 600.0", "altitude_ft = 15000.0",
             f"duration_s = {paper.duration_s}"]  # fmt: skip
    for c in paper.commands:
        alpha = c.alpha_deg if isinstance(c.alpha_deg, str) else float(c.alpha_deg)
        lines += ["[[scenario.command]]", f"time_s = {c.time_s}",
                  f"alpha_deg = {json.dumps(alpha)}", f"beta_deg = {c.beta_deg}",
                  f"phi_deg = {c.phi_deg}"]  # fmt: skip
    (tmp_path / "fast.toml").write_text("\n".join(lines) + "\n")
    from_file = _run(capsys, "--scenario", str(tmp_path / "fast.toml"))
    assert flags["speed_fps"] == 600.0 and flags["altitude_ft"] == 15000.0
    for key in ("alpha_trim_deg", "max_abs_error_deg", "rms_error_deg"):
        assert flags[key] == from_file[key]
    nominal = _run(capsys)
    assert nominal["alpha_trim_deg"] != flags["alpha_trim_deg"]


def test_xcg_trims_the_truth_there_and_flies_it(capsys):
    from flightctl import F16, TrimCondition, f16_params, trim

    aft = _run(capsys, "--xcg", "0.30")
    nominal = _run(capsys)
    same = _run(capsys, "--xcg", "0.35")
    res = trim(F16(params=replace(f16_params(inertia_constants="exact"), xcg=0.30)),
               TrimCondition(speed_fps=500.0, altitude_ft=10000.0))  # fmt: skip
    assert res.converged
    from math import degrees

    from flightctl.model.state import X

    assert aft["alpha_trim_deg"] == pytest.approx(degrees(res.state[X.ALPHA]), abs=1e-9)
    assert aft["xcg"] == 0.30 and nominal["xcg"] == 0.35
    assert same["max_abs_error_deg"] == nominal["max_abs_error_deg"]  # nominal c.g.: as before
    assert aft["max_abs_error_deg"]["alpha"] != nominal["max_abs_error_deg"]["alpha"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--xcg", "1.5"), "--xcg must be a fraction of the chord"),
        (("--speed-fps", "-3"), "--speed-fps must be in (0, 3000] ft/s"),
        (("--altitude-ft", "nan"), "--altitude-ft must be a number of feet"),
        (("--scenario", "aerobench-gcas", "--xcg", "0.3"), "starts from its own initial state"),
    ],
)
def test_bad_conditions_are_one_line(capsys, args, message):
    assert main(["simulate", *args]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
