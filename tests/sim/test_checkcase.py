"""NASA's F-16 check cases 11, 12, 13.1 and 13.2 against NASA's reference runs, over their full
durations, within the tolerance of ``flightctl.metrics.checkcase`` (the references' spread plus a
floor); the comparison's own logic; wrong physics failing; and the cases without references
flying. The references are reduced copies of NASA's files (``tests/data/nesc``, see its
PROVENANCE.md). Runs fly on CasADi's virtual machine (seconds to build; the compiled path is the
CLI's, ``test_cli_checkcase``)."""

from __future__ import annotations

import math
from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from flightctl.metrics.checkcase import (
    FLOORS,
    Reference,
    compare,
    find_references,
    wrapped_difference,
)
from flightctl.sim.checkcase import NESC_COLUMNS, case_from_dict, fly, load_case, shipped_cases
from flightctl.sim.simulate import execute, setup_run, to_trajectory

DATA = Path(__file__).resolve().parents[1] / "data" / "nesc"
ALL_CASES = ("11", "12", "13p1", "13p2", "13p3", "13p4", "15", "16")
# SIM 05 (TM-2015-218675 Vol. II data) and this implementation share the model and its
# reading of the DAVE-ML files: in the SAS-off cases they agree to millimetres after 180 s.
SIM05_ALT_FT = {"11": 0.01, "12": 0.01, "13p1": 0.2, "13p2": 0.02}
"""largest |altitude - SIM 05| expected [ft] (measured 0.001, 0.002, 0.11, 0.004 ft)"""


@cache
def _run(case_id: str):
    return fly(load_case(case_id), compiled=False)


@cache
def _refs(case_id: str):
    return find_references(DATA, load_case(case_id).reference)


def test_every_shipped_case_parses():
    assert tuple(shipped_cases()) == tuple(sorted(ALL_CASES))
    for cid in ALL_CASES:
        case = load_case(cid)
        assert case.id == cid and case.duration_s > 0
    assert load_case("13.1").id == "13p1"


@pytest.mark.parametrize("case_id", ["11", "12", "13p1", "13p2"])
def test_case_passes_against_nasa_over_its_full_duration(case_id):
    run = _run(case_id)
    assert not run.trajectory.diverged, run.trajectory.reason
    assert run.columns["time"][-1] == pytest.approx(load_case(case_id).duration_s)
    refs = _refs(case_id)
    assert [r.label for r in refs] == ["SIM 02", "SIM 04", "SIM 05"]
    result = compare(run.columns, refs)
    bad = [
        f"{r.channel} vs {r.reference}: {r.worst_ratio:.2f} x tolerance at {r.worst_ratio_s:g} s"
        for r in result.failures()
    ]
    assert result.passed, "\n".join(bad)
    assert len({r.channel for r in result.results}) >= 30
    alt = {r.reference: r.max_deviation for r in result.results if r.channel == "altitudeMsl_ft"}
    assert alt["SIM 05"] < SIM05_ALT_FT[case_id], alt


def test_case_11_trim_matches_nasa():
    # NASA's SIM 04 and SIM 05 start case 11 at 2.63873 and 2.63893 deg pitch
    run = _run("11")
    assert 2.6386 < run.trim["pitch_deg"] < 2.6391
    assert run.trim["keas_kt"] == pytest.approx(287.98, abs=0.01)
    # the control law's own design point is 2.6538 deg, 287.8 KEAS (F16_control.dml)


def test_outputs_carry_nasa_column_names_and_units():
    run = _run("13p1")
    assert set(NESC_COLUMNS) <= set(run.columns)
    sim05 = _refs("13p1")[2]
    for ch in ("eiPosition_ft_X", "feVelocity_ft_s_X", "localGravity_ft_s2", "mach"):
        assert run.columns[ch][0] == pytest.approx(sim05.columns[ch][0], rel=1e-4), ch


# ------------------------------------------------------------------- wrong physics must fail
def test_a_late_altitude_step_fails_case_13p1():
    case = load_case("13p1")
    late = replace(case, steps=(replace(case.steps[0], time_s=5.5),))
    result = compare(fly(late, compiled=False).columns, _refs("13p1"))
    assert not result.passed
    assert any(r.channel == "eulerAngle_deg_Pitch" for r in result.failures())


def test_a_heavier_aircraft_fails_case_11():
    """2 % more mass than F16_inertia.dml (a run parameter: no new compilation)."""
    case = replace(load_case("11"), duration_s=60.0)
    cfg = case.config()
    from flightctl.sim.scenario import CommandStep, Scenario

    scen = Scenario("c", case.speed_fps, case.altitude_ft, case.duration_s,
                    (CommandStep(0.0, "trim", 0.0, 0.0),))  # fmt: skip
    setup = setup_run(cfg, scen)
    pp = list(setup.params.plant_params)
    pp[0] *= 1.02
    setup = replace(setup, params=replace(setup.params, plant_params=tuple(pp)))
    zs, outs, _ = execute(cfg, setup, compiled=False)
    traj = to_trajectory(cfg, setup, zs, outs)
    from flightctl.sim.checkcase import nesc_columns
    from flightctl.sim.simulate import truth_plant

    cols = nesc_columns(truth_plant(cfg), traj, 10)
    result = compare(cols, _refs("11"))
    assert not result.passed
    assert any(r.channel == "altitudeMsl_ft" for r in result.failures())


# ------------------------------------------------------------------- the comparison itself
def _ref(label, t, **cols):
    return Reference(label, Path(f"{label}.csv"), {"time": np.asarray(t, float), **cols})


def test_tolerance_is_the_spread_plus_the_floor():
    t = np.arange(0.0, 1.01, 0.1)
    a = _ref("SIM 01", t, altitudeMsl_ft=np.full(t.shape, 100.0))
    b = _ref("SIM 02", t, altitudeMsl_ft=np.full(t.shape, 102.0))
    floor = FLOORS["altitudeMsl_ft"][0]
    inside = {"time": t, "altitudeMsl_ft": np.full(t.shape, 102.0 + 0.9 * floor)}
    outside = {"time": t, "altitudeMsl_ft": np.full(t.shape, 102.0 + 1.1 * floor)}
    assert compare(inside, [a, b]).passed
    res = compare(outside, [a, b])
    assert not res.passed
    worst = {r.reference: r for r in res.results}
    assert worst["SIM 01"].max_deviation == pytest.approx(2.0 + 1.1 * floor)
    assert worst["SIM 01"].tolerance_there == pytest.approx(2.0 + floor)


def test_one_reference_alone_leaves_the_floor():
    t = np.arange(0.0, 1.01, 0.1)
    a = _ref("SIM 05", t, mach=np.full(t.shape, 0.5))
    f = FLOORS["mach"][0]
    assert compare({"time": t, "mach": np.full(t.shape, 0.5 + 0.5 * f)}, [a]).passed
    assert not compare({"time": t, "mach": np.full(t.shape, 0.5 + 2 * f)}, [a]).passed


def test_headings_are_compared_on_the_circle():
    t = np.arange(0.0, 1.01, 0.1)
    a = _ref("SIM 05", t, eulerAngle_deg_Yaw=np.full(t.shape, 179.999))
    ours = {"time": t, "eulerAngle_deg_Yaw": np.full(t.shape, -179.999)}
    res = compare(ours, [a])
    assert res.passed and res.results[0].max_deviation == pytest.approx(0.002, abs=1e-9)
    assert wrapped_difference(-179.0, 179.0, "longitude_deg") == pytest.approx(2.0)


def test_a_short_reference_is_compared_over_its_span_only():
    t = np.arange(0.0, 2.01, 0.1)
    short = _ref("SIM 04", t[t <= 1.0], mach=np.full(11, 0.5))
    ours = {"time": t, "mach": np.where(t <= 1.0, 0.5, 9.0)}  # wrong only after its end
    assert compare(ours, [short]).passed


# --------------------------------------------------------------- cases without references
@pytest.mark.parametrize(
    "case_id",
    [
        "13p3",
        "13p4",
        pytest.param("15", marks=pytest.mark.slow),
        pytest.param("16", marks=pytest.mark.slow),
    ],
)
def test_cases_without_references_fly_as_the_tm_describes(case_id):
    run = _run(case_id)
    assert not run.trajectory.diverged, run.trajectory.reason
    c = run.columns
    yaw = np.degrees(np.unwrap(np.radians(c["eulerAngle_deg_Yaw"])))
    alt = c["altitudeMsl_ft"]
    if case_id == "13p3":  # 15 deg right heading change at 15 s, altitude held to feet
        assert yaw[-1] - yaw[0] == pytest.approx(15.0, abs=0.5)
        assert np.ptp(alt) < 10.0
    if case_id == "13p4":  # steps right onto a track 2,000 ft to the right, heading back
        assert yaw.max() - yaw[0] > 5.0 and abs(yaw[-1] - yaw[0]) < 1.0
        lat0, lon0 = math.radians(c["latitude_deg"][0]), math.radians(c["longitude_deg"][0])
        # cross-track offset from the 45 deg course line through the start [ft]
        north = (np.radians(c["latitude_deg"]) - lat0) * 20.9e6
        east = (np.radians(c["longitude_deg"]) - lon0) * 20.9e6 * math.cos(lat0)
        cross = (east - north) / math.sqrt(2.0)
        assert cross[-1] == pytest.approx(2000.0, abs=300.0)
    if case_id in ("15", "16"):  # a 3-nmi circle at the 30 deg bank limit, altitude held
        assert np.abs(c["eulerAngle_deg_Roll"][-600:]).min() > 15.0
        assert np.ptp(alt) < 30.0
    if case_id == "15":
        # circling the pole: the distance to it settles at about 3 nmi
        dist_nmi = (90.0 - c["latitude_deg"][-300:]) * 60.0
        assert dist_nmi == pytest.approx(3.0, abs=0.5)
    if case_id == "16":
        lon = c["longitude_deg"]
        assert (lon > 179.9).any() and (lon < -179.9).any()  # it crosses the date line
        r = np.hypot(c["latitude_deg"][-300:], ((lon[-300:] + 360.0) % 360.0) - 180.0) * 60.0
        assert r == pytest.approx(3.0, abs=0.5)


@pytest.mark.parametrize("case_id", ["15", "16"])
def test_circling_cases_turn_at_the_bank_limit_in_their_first_40_s(case_id):
    """The default suite's short version of the 180-s circling cases."""
    run = fly(replace(load_case(case_id), duration_s=40.0), compiled=False)
    assert not run.trajectory.diverged, run.trajectory.reason
    roll = run.columns["eulerAngle_deg_Roll"]
    assert roll.min() == pytest.approx(-30.0, abs=3.0)  # a left turn at the 30 deg limit
    assert np.ptp(run.columns["altitudeMsl_ft"]) < 30.0


# ------------------------------------------------------------------------- case-file errors
GOOD = load_case("13p1")


def _case_dict(**changes):
    d = {
        "id": "x",
        "reference": "Atmos_x",
        "duration_s": 10.0,
        "controller": "nesc-autopilot",
        "start": {"lat_deg": 36.0, "lon_deg": -75.0, "altitude_ft": 10000.0,
                  "v_north_fps": 400.0, "v_east_fps": 400.0},
    }  # fmt: skip
    d.update(changes)
    return {"case": d}


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"colour": "red"}, "unknown key(s) colour in [case]"),
        ({"controller": "backstepping"}, "case.controller must be nesc-autopilot or nesc-gnc"),
        ({"duration_s": -1.0}, "case.duration_s must be positive"),
        ({"step": [{"time_s": 20.0, "delta_altitude_ft": 10.0}]}, "must lie in [0, duration_s)"),
        (
            {"step": [{"time_s": 1.0, "delta_mass": 10.0}]},
            "unknown key(s) delta_mass; allowed: time_s",
        ),
        ({"options": {"sas": "yes"}}, "case.options values must be true or false"),
        ({"start": {"lat_deg": 36.0}}, "[case.start] needs exactly"),
    ],
)
def test_bad_case_files_get_one_line(changes, message):
    with pytest.raises(ValueError) as err:
        case_from_dict(_case_dict(**changes), "bad.toml")
    assert message in str(err.value) and "\n" not in str(err.value)


def test_gnc_case_refuses_a_course_step():
    d = _case_dict(controller="nesc-gnc", step=[{"time_s": 1.0, "delta_course_deg": 5.0}])
    with pytest.raises(ValueError, match="changes course_cmd_deg, which nesc-gnc does not take"):
        case_from_dict(d, "bad.toml")


def test_unknown_case_lists_the_shipped_ones():
    with pytest.raises(ValueError, match="unknown check case '14': use one of 11, 12, 13.1"):
        load_case("14")
