"""``flightctl turbulence`` and ``simulate --wind/--turbulence/--gusts/--failures``: the CSV is
the air a flight with that seed flies through; bad input is one line and exit code 2."""

import json
from dataclasses import replace

import numpy as np
import pytest

from flightctl.cli import main
from flightctl.model.turbulence import Turbulence, draw_gusts, field_at
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import paper_scenario
from flightctl.sim.simulate import setup_run


def test_turbulence_writes_the_draw_a_flight_flies_through(tmp_path, capsys):
    out = tmp_path / "gusts.csv"
    args = [
        "turbulence",
        "--level",
        "severe",
        "--altitude-ft",
        "10000",
        "--speed-fps",
        "500",
        "--duration-s",
        "2",
        "--seed",
        "9",
        "--out",
        str(out),
    ]
    assert main(args) == 0
    assert "severe dryden turbulence at 10000 ft" in capsys.readouterr().out
    header = out.read_text().splitlines()[0]
    assert header == "time_s,u_fps,v_fps,w_fps,p_rps,q_rps,r_rps"
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert table.shape == (400, 7)
    np.testing.assert_allclose(table[:, 0], np.arange(400) * 0.005)
    want = draw_gusts(field_at(Turbulence("severe"), 10000.0, 500.0, 30.0), 0.005, 400, 9)
    np.testing.assert_allclose(table[:, 1:].T, want, rtol=1e-9, atol=1e-12)
    # the flight with that seed at that condition flies those gusts
    cfg = ClosedLoopConfig(turbulence=Turbulence("severe"))
    setup = setup_run(cfg, paper_scenario(), duration_s=2.0, turbulence_seed=9)
    np.testing.assert_allclose(setup.gusts, table[:, 1:].T, rtol=1e-9, atol=1e-12)
    assert main([*args, "--json"]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["sigma_fps"] == {"u": 23.1, "v": 23.1, "w": 23.1}
    # the von Karman form: its own scale length, and again the air that flight flies
    assert main([*args, "--form", "von-karman", "--json"]) == 0
    stats = json.loads(capsys.readouterr().out)
    assert stats["form"] == "von-karman" and stats["scale_length_ft"]["u"] == 2500.0
    vk = Turbulence("severe", form="von-karman")
    setup = setup_run(replace(cfg, turbulence=vk), paper_scenario(), duration_s=2.0,
                      turbulence_seed=9)  # fmt: skip
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    np.testing.assert_allclose(setup.gusts, table[:, 1:].T, rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(table[:, 1:].T - want)) > 0.1


@pytest.mark.parametrize(
    "change, message",
    [
        (("--out", "gusts.txt"), "--out 'gusts.txt' must name a .csv file"),
        (("--altitude-ft", "-5"), "--altitude-ft must be in [0, 100000]; got -5"),
        (("--speed-fps", "0"), "--speed-fps must be in (0, 3000]; got 0"),
        (("--seed", "-1"), "--seed: must be in 0 .. 2**64 - 1; got -1"),
        (("--level", "strong"), "argument --level: invalid choice: 'strong'"),
    ],
)
def test_bad_turbulence_flags_exit_2_in_one_line(tmp_path, capsys, change, message):
    args = {
        "--altitude-ft": "10000",
        "--speed-fps": "500",
        "--duration-s": "1",
        "--out": str(tmp_path / "g.csv"),
    }
    args[change[0]] = change[1] if change[0] != "--out" else str(tmp_path / change[1])
    argv = ["turbulence", *(x for kv in args.items() for x in kv)]
    with pytest.raises(SystemExit) if change[0] in ("--level", "--seed") else _nothing() as info:
        code = main(argv)
    code = info.value.code if change[0] in ("--level", "--seed") else code
    assert code == 2
    err = capsys.readouterr().err
    assert message.split("'")[0] in err and err.strip().count("\n") == 0, err
    assert not list(tmp_path.iterdir())


class _nothing:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def _file(tmp_path, name, text):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_simulate_flies_the_files_tables(tmp_path, capsys):
    wind = _file(tmp_path, "w.toml", "[wind]\nspeed_fps = 30.0\nfrom_deg = 90.0\n")
    fail = _file(
        tmp_path, "f.toml", '[failures.r]\nsurface = "rudder"\nkind = "loss"\ntime_s = 0.5\n'
    )
    gust = _file(
        tmp_path, "g.toml", '[gusts.up]\naxis = "w"\namplitude_fps = -10.0\nlength_ft = 200.0\n'
    )
    argv = [
        "simulate",
        "--wind",
        wind,
        "--failures",
        fail,
        "--gusts",
        gust,
        "--duration-s",
        "1",
        "--json",
    ]
    assert main(argv) == 0
    s = json.loads(capsys.readouterr().out)
    env = s["environment"]
    assert env["wind"]["speed_fps"] == 30.0 and env["wind"]["from_deg"] == pytest.approx(90.0)
    assert env["failures"]["r"]["kind"] == "loss" and env["gusts"][0]["axis"] == "w"


@pytest.mark.parametrize(
    "flag, text, message",
    [
        (
            "--wind",
            '[wind]\nspeed_fps = { distribution = "uniform", low = 0, high = 5 }\n',
            "--wind {}: wind.speed_fps must be a number in [0, 300] (distributions belong in a campaign or league spec); got a distribution table.",
        ),
        (
            "--wind",
            '[turbulence]\nlevel = "light"\n',
            "--wind {}: the file must hold the [wind] table only (found: turbulence)",
        ),
        (
            "--failures",
            '[failures.a]\nsurface = "rudder"\nkind = "slow"\nrate_limit_rel = 0.5\n',
            "failure 'a' slows an actuator: turn actuators on",
        ),
        (
            "--turbulence",
            '[turbulence]\nlevel = "moderate"\nscale = 11\n',
            "--turbulence {}: turbulence.scale must be a number in [0, 10]; got 11",
        ),
    ],
)
def test_bad_simulate_files_exit_2_in_one_line(tmp_path, capsys, flag, text, message):
    path = _file(tmp_path, "x.toml", text)
    assert main(["simulate", flag, path, "--duration-s", "1"]) == 2
    err = capsys.readouterr().err
    assert message.format(path) in err and err.count("\n") == 1, err


def test_a_turbulence_seed_needs_turbulence(capsys):
    assert main(["simulate", "--turbulence-seed", "3", "--duration-s", "1"]) == 2
    assert "--turbulence-seed needs turbulence" in capsys.readouterr().err
    assert (
        main(
            [
                "simulate",
                "--scenario",
                "moderate-turbulence",
                "--turbulence-seed",
                "3",
                "--duration-s",
                "0.5",
                "--json",
            ]
        )
        == 0
    )
    assert json.loads(capsys.readouterr().out)["environment"]["turbulence"]["seed"] == 3
