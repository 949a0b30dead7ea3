"""The plant subcommands (``flightctl trim | derivative | linearize``) run as subprocesses.

Works installed and from the checkout: when ``src/flightctl`` sits next to ``tests/`` it is put
first on PYTHONPATH. The bad-input cases run in parallel in one fixture to keep the wall time low.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from flightctl.analysis.linearize import LinearModel, linearize
from flightctl.analysis.trim import TrimCondition, trim
from flightctl.model.aero.tables import TableAero
from flightctl.model.atmosphere import StevensLewisADC
from flightctl.model.dynamics import F16, state_derivative
from flightctl.model.params import f16_params
from flightctl.model.state import INPUT_NAMES, STATE_NAMES, X

_SRC = Path(__file__).resolve().parents[1] / "src"
# The paper quotes alpha_trim = 2.659 deg (within 0.002 deg, as in tests/analysis/test_trim.py).
PAPER_ALPHA_DEG = 2.659
TOL_PAPER_ALPHA_DEG = 0.002
# JSON carries repr-exact floats, and the CLI calls the same NumPy path as the library.
REL_JSON = 1e-15

CHECK_STATE = "500 0.5 -0.2 -1 1 -1 0.7 -0.8 0.9 1000 900 10000 90".split()
CHECK_INPUT = ["0.9", repr(math.radians(20)), repr(math.radians(-15)), repr(math.radians(-20))]
PAPER = ["--speed-fps", "500", "--altitude-ft", "10000"]


def _env() -> dict:
    env = dict(os.environ)
    if (_SRC / "flightctl").is_dir():
        env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(_SRC), env.get("PYTHONPATH")]))
    return env


def run_cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "flightctl.cli", *args],
        capture_output=True,
        text=True,
        env=_env(),
        cwd=cwd,
        timeout=120,
    )


def test_trim_json():
    proc = run_cli("trim", *PAPER, "--json")
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["converged"] is True and out["residual"] < 1e-8
    assert list(out["state"]) == list(STATE_NAMES)
    assert list(out["input"]) == list(INPUT_NAMES)
    alpha_deg = math.degrees(out["state"]["alpha"])
    assert alpha_deg == pytest.approx(PAPER_ALPHA_DEG, abs=TOL_PAPER_ALPHA_DEG), "alpha"
    assert out["condition"]["aero"] == "morelli" and out["condition"]["atmosphere"] == "us76"


def test_trim_text_turn():
    proc = run_cli(
        "trim",
        "--aero",
        "tables",
        "--speed-fps",
        "502",
        "--altitude-ft",
        "0",
        "--atmosphere",
        "stevens-lewis",
        "--turn-rate-rps",
        "0.3",
    )
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    assert "converged: yes" in text and "coordinated turn at 0.3 rad/s" in text
    assert "deg" in text and "thrust:" in text
    for name in (*STATE_NAMES, *INPUT_NAMES):
        assert f"  {name} " in text, f"{name} missing from the text output"


def test_derivative_json_equals_library():
    proc = run_cli(
        "derivative",
        "--aero",
        "tables",
        "--xcg",
        "0.4",
        "--atmosphere",
        "stevens-lewis",
        "--state",
        *CHECK_STATE,
        "--input",
        *CHECK_INPUT,
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)
    assert got["warnings"] == []
    plant = F16(aero=TableAero(), atmosphere=StevensLewisADC(), params=f16_params(0.4))
    ref = state_derivative(np.array(CHECK_STATE, float), np.array(CHECK_INPUT, float), plant)
    for name, value in zip(STATE_NAMES, ref, strict=True):
        assert got["derivative"][name] == pytest.approx(value, rel=REL_JSON), name


def test_derivative_out_of_envelope_is_flagged():
    state = list(CHECK_STATE)
    state[X.ALPHA] = "0.9"  # alpha = 51.6 deg, beyond the Morelli fit (45 deg)
    proc = run_cli("derivative", "--state", ",".join(state), "--input", *CHECK_INPUT)
    assert proc.returncode == 0, proc.stderr
    assert "alpha_dot" in proc.stdout
    assert "warning: alpha = 51.57 deg is outside the morelli data" in proc.stderr


def test_linearize_npz_and_json(tmp_path):
    npz, js = tmp_path / "lin.npz", tmp_path / "lin.json"
    with ThreadPoolExecutor(2) as pool:
        procs = list(
            pool.map(
                lambda a: run_cli(*a),
                [
                    ("linearize", *PAPER, "--out", str(npz), "--outputs", "nz,alpha,q"),
                    ("linearize", *PAPER, "--out", str(js), "--json"),
                ],
            )
        )
    for proc in procs:
        assert proc.returncode == 0, proc.stderr
    assert "written to" in procs[0].stdout and "eigenvalues" in procs[0].stdout
    data = np.load(npz)
    assert data["A"].shape == (13, 13) and data["B"].shape == (13, 4)
    assert data["C"].shape == (3, 13) and list(data["output_names"]) == ["nz", "alpha", "q"]
    assert list(data["state_names"]) == list(STATE_NAMES)
    record = json.loads(js.read_text())
    assert json.loads(procs[1].stdout)["out"] == str(js)
    assert np.allclose(np.array(record["A"]), data["A"], rtol=1e-14, atol=0)
    assert record["output_names"] == ["nz"] and record["trim"]["converged"] is True
    assert math.degrees(record["x0"][X.ALPHA]) == pytest.approx(
        PAPER_ALPHA_DEG, abs=TOL_PAPER_ALPHA_DEG
    )
    # both files load back as the library's LinearModel, equal to the library's linearisation
    plant = F16()
    res = trim(plant, TrimCondition(500.0, 10_000.0))
    for path, outputs in ((npz, ("nz", "alpha", "q")), (js, ("nz",))):
        lin = LinearModel.load(path)
        want = linearize(plant, res.state, res.input, output_names=outputs)
        assert lin.meta["trim"]["converged"] is True, path.name
        for name in ("a", "b", "c", "d", "x0", "u0"):
            np.testing.assert_allclose(
                getattr(lin, name), getattr(want, name), rtol=1e-12, atol=1e-12, err_msg=name
            )
        assert lin.output_names == outputs and lin.state_names == STATE_NAMES


def test_failed_trim_exits_1():
    proc = run_cli("trim", "--speed-fps", "120", "--altitude-ft", "10000", "--json")
    assert proc.returncode == 1, proc.stderr
    out = json.loads(proc.stdout)
    assert out["converged"] is False and out["state"] is None
    assert "equations not satisfied" in out["message"]
    assert "equations not satisfied" in proc.stderr and "Traceback" not in proc.stderr


_S, _I = ["--state", *CHECK_STATE], ["--input", *CHECK_INPUT]
BAD = {  # name -> (arguments, words the one-line message must contain)
    "speed-negative": (["trim", "--speed-fps", "-5", "--altitude-ft", "0"], ["--speed-fps"]),
    "speed-zero": (["trim", "--speed-fps", "0", "--altitude-ft", "0"], ["--speed-fps", "positive"]),
    "speed-nan": (["trim", "--speed-fps", "nan", "--altitude-ft", "0"], ["--speed-fps", "finite"]),
    "speed-text": (["trim", "--speed-fps", "fast", "--altitude-ft", "0"], ["--speed-fps", "fast"]),
    "altitude-low": (
        ["trim", "--speed-fps", "500", "--altitude-ft", "-100"],
        ["--altitude-ft", "us76", "0 to"],
    ),
    "altitude-high": (
        ["trim", "--speed-fps", "500", "--altitude-ft", "150000", "--atmosphere", "stevens-lewis"],
        ["--altitude-ft", "stevens-lewis", "100000"],
    ),
    "xcg-high": (["trim", *PAPER, "--xcg", "1.2"], ["--xcg", "(0, 1)"]),
    "xcg-zero": (["derivative", "--xcg", "0", *_S, *_I], ["--xcg", "(0, 1)"]),
    "xcg-nan": (["linearize", *PAPER, "--xcg", "nan"], ["--xcg", "nan", "(0, 1)"]),
    "xcg-text": (["trim", *PAPER, "--xcg", "aft"], ["--xcg", "aft"]),
    "aero-unknown": (["trim", *PAPER, "--aero", "datcom"], ["--aero", "morelli", "tables"]),
    "atmosphere-unknown": (
        ["trim", *PAPER, "--atmosphere", "mars"],
        ["--atmosphere", "us76", "stevens-lewis"],
    ),
    "kind-exclusive": (
        ["trim", *PAPER, "--climb-deg", "3", "--turn-rate-rps", "0.1"],
        ["--turn-rate-rps", "--climb-deg"],
    ),
    "climb-range": (["trim", *PAPER, "--climb-deg", "95"], ["--climb-deg", "90"]),
    "state-count": (["derivative", "--state", "500", "0.1", *_I], ["--state", "13", "got 2"]),
    "state-text": (
        ["derivative", "--state", *CHECK_STATE[:12], "lots", *_I],
        ["--state", "power", "lots"],
    ),
    "state-speed": (
        ["derivative", "--state", "-500", *CHECK_STATE[1:], *_I],
        ["--state", "vt", "positive"],
    ),
    "input-count": (["derivative", *_S, "--input", "0.5", "0", "0"], ["--input", "4", "got 3"]),
    "input-text": (
        ["derivative", *_S, "--input", "0.5", "up", "0", "0"],
        ["--input", "elevator", "up"],
    ),
    "out-suffix": (
        ["linearize", *PAPER, "--out", "lin.mat"],
        ["--out", "lin.mat", ".npz", ".json"],
    ),
    "out-no-suffix": (["linearize", *PAPER, "--out", "lin"], ["--out", ".npz", ".json"]),
    "outputs-unknown": (
        ["linearize", *PAPER, "--outputs", "nz,gload"],
        ["--outputs", "gload", "nz"],
    ),
}


@pytest.fixture(scope="module")
def bad_runs(tmp_path_factory):
    cwd = tmp_path_factory.mktemp("cli")
    with ThreadPoolExecutor(max_workers=4) as pool:
        procs = pool.map(lambda a: run_cli(*a, cwd=cwd), [args for args, _ in BAD.values()])
        return dict(zip(BAD, procs, strict=True))


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_input_one_line_exit_2(bad_runs, name):
    proc = bad_runs[name]
    lines = proc.stderr.splitlines()
    assert proc.returncode == 2, f"{name}: exit {proc.returncode}, stderr {proc.stderr!r}"
    assert "Traceback" not in proc.stderr, f"{name}: {proc.stderr}"
    assert len(lines) == 1, f"{name}: {len(lines)} lines on stderr: {proc.stderr!r}"
    assert proc.stdout == "", f"{name}: wrote to stdout: {proc.stdout!r}"
    for word in BAD[name][1]:
        assert word in lines[0], f"{name}: {word!r} not in {lines[0]!r}"
