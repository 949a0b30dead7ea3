"""``flightctl simulate --sensors FILE.toml --noise-seed N`` as a user runs it (subprocesses)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flightctl.campaigns.sensor_spec import LEVELS, sensor_levels
from flightctl.control.registry import make
from flightctl.model.actuators import Actuators
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import paper_scenario
from flightctl.sim.sensors import Sensors
from flightctl.sim.simulate import simulate

SRC = str(Path(__file__).resolve().parents[1] / "src")
QUIET = {name: 0.0 for name in LEVELS if name != "tau_s"}


def run_cli(*args):
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run(
        [sys.executable, "-m", "flightctl.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )


def _write(path: Path, table: dict) -> Path:
    lines = ["[sensors]"]
    for k, v in table.items():
        lines.append(f"{k} = {json.dumps(v) if not isinstance(v, bool) else str(v).lower()}")
    path.write_text("\n".join(lines) + "\n")
    return path


def _fly(tmp_path, name, table, *extra):
    res = run_cli(
        "simulate",
        "--controller",
        "indi",
        "--actuators",
        "--duration-s",
        "2",
        "--json",
        *(["--sensors", str(_write(tmp_path / f"{name}.toml", table))] if table else []),
        *extra,
    )
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def test_quiet_sensors_fly_the_exact_run_and_noise_follows_the_seed(tmp_path):
    exact = _fly(tmp_path, "none", None)
    quiet = _fly(tmp_path, "quiet", {"delay_steps": 0, **QUIET})
    assert quiet["max_abs_error_deg"] == exact["max_abs_error_deg"]
    assert quiet["rms_error_deg"] == exact["rms_error_deg"]
    assert exact["sensors"] is None and quiet["sensors"]["delay_steps"] == 0
    noisy = {"delay_steps": 1, "filtered": True, "tau_s": 0.01, "noise_rates_dps_rthz": 0.014}
    a = _fly(tmp_path, "noisy", noisy, "--noise-seed", "7")
    b = _fly(tmp_path, "noisy", noisy, "--noise-seed", "7")
    c = _fly(tmp_path, "noisy", noisy, "--noise-seed", "8")
    assert a["rms_error_deg"] == b["rms_error_deg"]
    assert a["rms_error_deg"] != c["rms_error_deg"]
    assert a["rms_error_deg"] != exact["rms_error_deg"]
    # the CLI's run is the library's run with the same levels (converted here by hand) and seed
    levels = sensor_levels({name: noisy.get(name, level.default) for name, level in LEVELS.items()})
    assert levels.noise_rates == pytest.approx(np.radians(0.014), rel=1e-15)
    cfg = ClosedLoopConfig(
        controller=make("indi"),
        actuators=Actuators(),
        sensors=Sensors(delay_steps=1, filtered=True),
        sensor_levels=levels,
    )
    traj = simulate(cfg, paper_scenario(), duration_s=2.0, noise_seed=7)
    rms = np.degrees(np.sqrt(np.mean(traj.tracking_error**2, axis=0)))
    np.testing.assert_allclose(
        [a["rms_error_deg"][k] for k in ("alpha", "beta", "phi")], rms, rtol=1e-12
    )


@pytest.mark.parametrize(
    "content, words",
    [
        (
            "[sensors]\nnoise_rates_dps_rthz = {distribution = 'uniform', low = 0.0, high = 0.02}\n",
            "numbers",
        ),
        ("[sensors]\nbogus = 1\n", "bogus"),
        ("[sensors]\nnoise_rates_dps_rthz = -1.0\n", "noise_rates_dps_rthz"),
        ("[sensors]\nstd_rates_dps = 0.1\n", "noise_rates_dps_rthz = 0.00707107"),
        ("[sensors]\ntau_s = 0.01\n", "filtered"),
        ("[plant]\ndt_s = 0.005\n", "one [sensors] table"),
        ("[sensors\n", "toml"),
    ],
)
def test_bad_sensor_files_are_one_line_exit_2(tmp_path, content, words):
    path = tmp_path / "s.toml"
    path.write_text(content)
    res = run_cli("simulate", "--duration-s", "1", "--sensors", str(path))
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert words.lower() in lines[0].lower(), lines[0]


def test_sensors_need_sampled_control(tmp_path):
    path = _write(tmp_path / "s.toml", {"delay_steps": 0})
    res = run_cli(
        "simulate", "--control-mode", "continuous", "--duration-s", "1", "--sensors", str(path)
    )
    assert res.returncode == 2 and "sampled" in res.stderr, res.stderr
    assert "--control-mode" in res.stderr and "plant." not in res.stderr, res.stderr


@pytest.mark.parametrize(
    "args, words",
    [
        (("--noise-seed", "-1"), "--noise-seed"),
        (("--noise-seed", "x"), "--noise-seed"),
        (("--noise-seed", str(2**64)), "--noise-seed"),
        (("--noise-seed", "3"), "needs --sensors"),
    ],
)
def test_bad_noise_seeds_name_the_flag(args, words):
    res = run_cli("simulate", "--duration-s", "1", *args)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], res.stderr
