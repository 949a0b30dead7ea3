"""``flightctl simulate`` and ``flightctl reproduce`` as a user runs them (subprocesses)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

SRC = str(Path(__file__).resolve().parents[1] / "src")


def run_cli(*args, cwd=None):
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    return subprocess.run(
        [sys.executable, "-m", "flightctl.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=600,
    )


def test_simulate_json_and_out_files(tmp_path):
    out = tmp_path / "run"
    res = run_cli(
        "simulate",
        "--controller",
        "adaptive",
        "--modeling-error",
        "paper",
        "--duration-s",
        "3",
        "--out",
        str(out),
        "--json",
    )
    assert res.returncode == 0, res.stderr
    s = json.loads(res.stdout)
    for key in (
        "diverged",
        "diverged_at_s",
        "reason",
        "max_abs_error_deg",
        "rms_error_deg",
        "max_abs_deflection_deg",
        "steps",
        "wall_time_s",
    ):
        assert key in s, key
    assert set(s["max_abs_error_deg"]) == {"alpha", "beta", "phi"}
    assert set(s["max_abs_deflection_deg"]) == {"elevator", "aileron", "rudder"}
    assert s["steps"] == 600
    assert json.loads((out / "summary.json").read_text())["steps"] == 600
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0].startswith("time_s,") and len(lines) == 602
    assert (out / "response.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_literal_form_reports_divergence(tmp_path):
    res = run_cli(
        "simulate",
        "--controller",
        "adaptive",
        "--adaptive-form",
        "literal",
        "--modeling-error",
        "paper",
        "--duration-s",
        "3",
        "--json",
    )
    assert res.returncode == 3  # a diverged flight: a result, with its own exit code
    s = json.loads(res.stdout)
    assert s["diverged"] is True and s["diverged_at_s"] < 3.0 and s["reason"]
    assert s["status"] == "diverged"


def _bad_scenario(tmp_path, text):
    p = tmp_path / "scen.toml"
    p.write_text(text)
    return str(p)


GOOD = """[scenario]
name = "x"
speed_fps = 500.0
altitude_ft = 10000.0
duration_s = 2.0
[[scenario.command]]
time_s = 0.0
alpha_deg = "trim"
beta_deg = 0.0
phi_deg = 0.0
"""


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--controller", "pid"], "--controller"),
        (["--modeling-error", "huge"], "modeling"),
        (["--dt-s", "0"], "--dt-s"),
        (["--dt-s", "-0.01"], "--dt-s"),
        (["--duration-s", "0"], "--duration-s"),
        (["--scenario", "nofile.toml"], "nofile.toml"),
        (["--scenario", "@MISSING"], "duration_s"),
        (["--scenario", "@TYPO"], "speed_fpss"),
        (["--scenario", "@ENVELOPE"], "envelope"),
    ],
)
def test_simulate_bad_input_one_line_exit_2(tmp_path, args, needle):
    subs = {
        "@MISSING": GOOD.replace("duration_s = 2.0\n", ""),
        "@TYPO": GOOD.replace("speed_fps", "speed_fpss"),
        "@ENVELOPE": GOOD + "[[scenario.command]]\ntime_s = 1.0\nalpha_deg = 60.0\n"
        "beta_deg = 0.0\nphi_deg = 0.0\n",
    }
    args = [_bad_scenario(tmp_path, subs[a]) if a in subs else a for a in args]
    out = tmp_path / "o"
    res = run_cli("simulate", *args, "--out", str(out))
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in res.stderr, res.stderr
    assert needle in lines[0], lines[0]
    assert not out.exists(), "nothing may be written on bad input"


def test_reproduce_writes_every_file(tmp_path):
    out = tmp_path / "rep"
    res = run_cli("reproduce", "--out", str(out), "--json")
    assert res.returncode == 0, res.stderr
    s = json.loads(res.stdout)
    for name in ("fig3.png", "fig4.png", "flightpath.png", "table1.json", "summary.json"):
        assert (out / name).stat().st_size > 0, name
    for name in ("table1.md", "report.md", "report.html"):
        assert (out / name).stat().st_size > 0, name
    assert abs(s["alpha_trim_deg"] - 2.659) < 0.002
    assert {"backstepping_exact", "adaptive_table1", "backstepping_table1"} <= set(s["runs"])
    t1 = json.loads((out / "table1.json").read_text())["rows"]
    assert len(t1) == 13 and all(abs(r["difference"]) < 0.05 for r in t1)
    assert "claim" in (out / "report.md").read_text()
    claims = {c["claim"].split(":")[0]: c["holds"] for c in s["claims"]}
    # The paper's claims that the reproduction confirms (report.md lists them all, including
    # the one it does not: "the performance of the system is not degraded").
    assert claims["trim alpha = 2.659 deg at 500 ft/s, 10,000 ft"]
    assert claims["Fig. 3"]
    assert claims["Table 1 average errors (by construction"]
    # The fair comparison is stated, whatever it shows, with the effort-matched gain.
    fair = [c for c in s["claims"] if c["claim"].startswith("(fair comparison)")]
    assert len(fair) == 1 and "effort-matched backstepping (k2 = " in fair[0]["ours"]
    assert s["effort_match"]["k2"] > 8.0
    assert abs(s["effort_match"]["effort_dps"] - s["effort_match"]["target_dps"]) < 1e-2
    assert "## Ablations and the effort-matched baseline" in (out / "report.md").read_text()
    assert claims["Sec. III"]  # c1 < 0.13 along the manoeuvre
    assert s["assumptions_along_fig3"]["max_c1"] < 0.13
    assert claims[
        "(docs/theory/theorem2.md) the literal printed Theorem 2 diverges with the Table 1 error"
    ]
    fig4 = [c for c in s["claims"] if "bank-angle error is clearly below" in c["claim"]]
    assert len(fig4) == 1 and fig4[0]["holds"]


def test_reproduce_exits_0_in_text_mode_even_when_a_claim_does_not_hold(tmp_path):
    """The README's first command: a claim that does not hold is a finding, not a failure."""
    res = run_cli("reproduce", "--out", str(tmp_path / "rep"))
    assert res.returncode == 0, res.stderr
    assert "[NO]" in res.stdout  # e.g. 'the performance of the system is not degraded'
