"""``flightctl checkcase`` as a subprocess: the output folder, exit codes 0, 1, 2 and 3."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from flightctl.sim.checkcase import NESC_COLUMNS, shipped_cases

_SRC = Path(__file__).resolve().parents[1] / "src"
DATA = Path(__file__).resolve().parent / "data" / "nesc"


def _env() -> dict:
    env = dict(os.environ)
    if (_SRC / "flightctl").is_dir():
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(_SRC), env.get("PYTHONPATH")]))
    return env


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "flightctl.cli", "checkcase", *args],
        capture_output=True,
        text=True,
        env=_env(),
        timeout=300,
    )


def test_list_names_every_shipped_case():
    proc = run_cli("--list", "--json")
    assert proc.returncode == 0, proc.stderr
    ids = [c["id"] for c in json.loads(proc.stdout)["cases"]]
    assert ids == list(shipped_cases())


def test_case_13p2_writes_the_folder_and_passes(tmp_path):
    out = tmp_path / "c13p2"
    proc = run_cli("13.2", "--reference", str(DATA), "--out", str(out), "--no-compile")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "case 13.2: PASS against SIM 02, SIM 04, SIM 05" in proc.stdout
    header = (out / "run.csv").read_text().splitlines()[0].split(",")
    assert header == ["time", *NESC_COLUMNS]
    rows = (out / "run.csv").read_text().splitlines()[1:]
    assert len(rows) == 201  # 0 to 20 s every 0.1 s
    verdict = json.loads((out / "checkcase.json").read_text())
    assert verdict["passed"] is True and verdict["references"] == ["SIM 02", "SIM 04", "SIM 05"]
    table = (out / "deviations.md").read_text()
    assert "| `altitudeMsl_ft` |" in table and "**PASS**" in table
    figures = sorted(p.name for p in out.glob("fig_*.png"))
    assert "fig_euler.png" in figures and "fig_ground_track.png" in figures
    assert all((out / f).read_bytes()[:4] == b"\x89PNG" for f in figures)
    assert not (out / ".flightctl.lock").exists()
    manifest = json.loads((out / "run.json").read_text())
    assert manifest["command"] == "checkcase" and manifest["status"] == "complete"
    assert set(manifest["files"]) == {"run.csv", "deviations.md", "checkcase.json", *figures}


def test_another_commands_folder_is_refused(tmp_path):
    out = tmp_path / "theirs"
    out.mkdir()
    (out / "run.json").write_text(json.dumps({"command": "simulate", "status": "complete"}))
    proc = run_cli("13.2", "--out", str(out), "--no-compile")
    assert proc.returncode == 2 and "holds the results of 'flightctl simulate'" in proc.stderr


def test_out_of_tolerance_exits_1(tmp_path):
    text = (_SRC / "flightctl" / "data" / "checkcases" / "case_13p1.toml").read_text()
    case = tmp_path / "late_step.toml"
    case.write_text(text.replace("time_s = 5.0", "time_s = 5.5"))
    out = tmp_path / "late"
    proc = run_cli(str(case), "--reference", str(DATA), "--out", str(out), "--no-compile",
                   "--no-figures", "--json")  # fmt: skip
    assert proc.returncode == 1, proc.stdout + proc.stderr
    verdict = json.loads(proc.stdout)
    assert verdict["passed"] is False
    assert any(not r["passed"] for r in verdict["results"])


def test_a_flight_into_the_ground_exits_3_with_its_files(tmp_path):
    """An altitude command 2,000 ft below a start at 300 ft: the autopilot dives into the
    ground; the run is a result (written in full, the failure's time and reason in it)."""
    text = (_SRC / "flightctl" / "data" / "checkcases" / "case_13p1.toml").read_text()
    case = tmp_path / "dive.toml"
    case.write_text(
        text.replace("altitude_ft = 10013.0", "altitude_ft = 300.0")
        .replace("delta_altitude_ft = 100.0", "delta_altitude_ft = -2000.0")
        .replace("autopilot = true }", "autopilot = true, trim_engaged = false }")
    )
    out = tmp_path / "dive"
    proc = run_cli(str(case), "--out", str(out), "--no-compile", "--no-figures")
    assert proc.returncode == 3, proc.stdout + proc.stderr
    assert (
        "the run failed: diverged at t = " in proc.stdout and "altitude below zero" in proc.stdout
    )
    verdict = json.loads((out / "checkcase.json").read_text())
    assert verdict["diverged"] is True and verdict["passed"] is False
    assert "altitude below zero" in (out / "deviations.md").read_text()
    assert json.loads((out / "run.json").read_text())["status"] == "complete"


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad")
    (d / "a_file").write_text("x")
    (d / "empty_refs").mkdir()
    cases = {
        "unknown case": ("14", "--out", str(d / "o1")),
        "no out": ("11",),
        "out is a file": ("11", "--out", str(d / "a_file")),
        "no references there": ("11", "--reference", str(d / "empty_refs"), "--out", str(d / "o2")),
        "missing folder": ("11", "--reference", str(d / "nowhere"), "--out", str(d / "o3")),
        "no case": ("--out", str(d / "o4")),
    }
    with ThreadPoolExecutor(4) as pool:
        procs = dict(zip(cases, pool.map(lambda a: run_cli(*a), cases.values())))
    return procs, d


@pytest.mark.parametrize(
    "name, message",
    [
        ("unknown case", "unknown check case '14'"),
        ("no out", "--out must name the output folder"),
        ("out is a file", "--out"),
        ("no references there", "no Atmos_11_sim_*.csv below it"),
        ("missing folder", "does not exist"),
        ("no case", "name a case"),
    ],
)
def test_bad_input_is_one_line_with_exit_2(bad_runs, name, message):
    procs, d = bad_runs
    proc = procs[name]
    assert proc.returncode == 2, (name, proc.stdout, proc.stderr)
    lines = [x for x in proc.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and message in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (d / "o1").exists() and not (d / "o2").exists()
