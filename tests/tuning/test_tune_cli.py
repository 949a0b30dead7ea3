"""``flightctl tune``: the files it writes, gains.toml through ``simulate --gains``, a tuned run
that repeats exactly, and one line with exit code 2 for every bad input (nothing written)."""

import contextlib
import csv
import io
import json
import subprocess
import sys

import numpy as np
import pytest

from flightctl.cli import main
from flightctl.control.gain_file import read_gains
from flightctl.control.registry import make
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.simulate import simulate
from flightctl.uncertainty.modeling_error import paper

FILES = ("gains.toml", "history.csv", "report.md", "convergence.png", "result.json")


def _run(argv):
    """(exit code, stdout, stderr) of ``flightctl`` in this process."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own errors exit through the parser
            code = exc.code
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    from flightctl.tuning.samples import TABLE1_SPEC

    root = tmp_path_factory.mktemp("tune")
    spec = root / "short.toml"
    spec.write_text(TABLE1_SPEC.replace('source = "paper"', 'source = "paper"\nduration_s = 3.0'))
    start = root / "start.toml"
    start.write_text('controller = "backstepping"\n[gains]\nk2 = 4.0\n')
    out = root / "out"
    argv = [
        "tune",
        "--controller",
        "backstepping",
        "--spec",
        str(spec),
        "--samples",
        "4",
        "--gains",
        str(start),
        "--out",
        str(out),
        "--validation-samples",
        "4",
        "--max-iter",
        "15",
        "--max-rms-surface-rate-dps",
        "4.3",
    ]
    code, stdout, stderr = _run([*argv, "--json"])
    return {
        "root": root,
        "spec": spec,
        "out": out,
        "code": code,
        "stdout": stdout,
        "stderr": stderr,
        "argv": argv,
    }


def test_tune_writes_its_files_and_reports_json(cli_run):
    assert cli_run["code"] == 0, cli_run["stderr"]
    assert cli_run["stderr"] == ""  # no progress on a pipe
    for name in FILES:
        assert (cli_run["out"] / name).stat().st_size > 0, name
    doc = json.loads(cli_run["stdout"])
    assert doc["controller"] == "backstepping" and doc["tuned"] == ["k1", "k2"]
    assert doc["objective_final"] < doc["objective_start"]
    assert doc["gains"]["k2"] > 4.0
    assert doc["effort_final_dps"] <= 4.3 * (1 + 1e-4)
    assert doc["validation_tuned"]["samples"] == 4
    assert (cli_run["out"] / "convergence.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = (cli_run["out"] / "report.md").read_text()
    assert "![convergence](convergence.png)" in report and "SLSQP" in report


def test_history_csv_has_one_row_per_iteration_from_the_start(cli_run):
    rows = list(csv.DictReader(open(cli_run["out"] / "history.csv")))
    doc = json.loads(cli_run["stdout"])
    assert [int(r["iteration"]) for r in rows] == list(range(len(rows)))
    assert float(rows[0]["gain_k2"]) == 4.0 and float(rows[0]["gain_k1"]) == 3.0
    assert float(rows[0]["objective"]) == pytest.approx(doc["objective_start"])
    assert {"objective", "grad_norm", "rms_rate_dps", "feasible"} <= set(rows[0])
    assert min(float(r["objective"]) for r in rows) <= doc["objective_final"] * (1 + 1e-9)


def test_gains_toml_round_trips_through_simulate_and_the_tuned_run_repeats(cli_run):
    gains_path = cli_run["out"] / "gains.toml"
    file = read_gains(gains_path)
    doc = json.loads(cli_run["stdout"])
    assert file.controller == "backstepping"
    assert file.gains == doc["gains"]  # every gain of the loop, bit for bit
    argv = [
        "simulate",
        "--gains",
        str(gains_path),
        "--modeling-error",
        "paper",
        "--duration-s",
        "3",
        "--json",
    ]
    code, out1, err = _run(argv)
    assert code == 0, err
    code, out2, _ = _run(argv)
    a, b = json.loads(out1), json.loads(out2)
    for k in ("max_abs_error_deg", "rms_error_deg", "max_abs_deflection_deg"):
        assert a[k] == b[k], k  # the tuned run repeats exactly
    cfg = ClosedLoopConfig(controller=make("backstepping")).with_gains(doc["gains"])
    traj = simulate(cfg, modeling_error=paper(), duration_s=3.0)
    want = np.degrees(np.max(np.abs(traj.tracking_error), axis=0))
    got = [a["max_abs_error_deg"][c] for c in ("alpha", "beta", "phi")]
    np.testing.assert_array_equal(got, want)


def test_the_same_tuning_twice_writes_the_same_gains(cli_run, tmp_path):
    argv = list(cli_run["argv"])
    argv[argv.index("--out") + 1] = str(tmp_path / "again")
    code, stdout, err = _run(argv)
    assert code == 0, err
    assert "tuned backstepping over 4 samples" in stdout
    assert (tmp_path / "again" / "gains.toml").read_text() == (
        cli_run["out"] / "gains.toml"
    ).read_text()
    assert (tmp_path / "again" / "history.csv").read_text().splitlines()[0] == (
        cli_run["out"] / "history.csv"
    ).read_text().splitlines()[0]


def _bad_cases(root):
    spec = str(root / "short.toml")
    nominal = root / "nominal.toml"
    nominal.write_text(
        '[campaign]\nname = "n"\nruns = 2\nseed = 1\ncontrollers = ["backstepping"]\n'
    )
    sampled = root / "sampled.toml"
    sampled.write_text(
        (root / "short.toml").read_text()
        + '\n[gains]\nk2 = { distribution = "uniform", low = 5.0, high = 9.0 }\n'
    )
    files = {
        "unknown_gain": "[bounds]\nk9 = [1.0, 2.0]\n",
        "excludes_start": "[bounds]\nk2 = [10.0, 20.0]\n",
        "inverted": "[bounds]\nk2 = [20.0, 10.0]\n",
        "not_a_pair": "[bounds]\nk2 = 5.0\n",
        "bad_constraint": "[constraints]\nmax_torque = 1.0\n",
        "bad_cost": "[cost]\nlimit_power = 3\n",
        "bad_table": "[limits]\nk2 = [1.0, 2.0]\n",
        "bad_toml": "[bounds\n",
    }
    for k, text in files.items():
        (root / f"{k}.toml").write_text(text)
    (root / "other.toml").write_text('controller = "adaptive"\n[gains]\nk2 = 9.0\n')
    (root / "a_file").write_text("x")
    base = ["tune", "--controller", "backstepping", "--spec", spec, "--samples", "2"]
    return [
        (["--bounds", str(root / "unknown_gain.toml")], "unknown gain(s) k9"),
        (["--bounds", str(root / "excludes_start.toml")], "exclude the start value 8"),
        (["--bounds", str(root / "inverted.toml")], "0 < low < high"),
        (["--bounds", str(root / "not_a_pair.toml")], "bounds.k2 must be [low, high]"),
        (["--bounds", str(root / "bad_constraint.toml")], "unknown key(s) constraints.max_torque"),
        (["--bounds", str(root / "bad_cost.toml")], "limit_power must be an even whole number"),
        (["--bounds", str(root / "bad_table.toml")], "unknown table(s) limits"),
        (["--bounds", str(root / "bad_toml.toml")], "not valid TOML"),
        (["--bounds", str(root / "missing.toml")], "bounds file not found"),
        (["--objective", "median"], "objective 'median'"),
        (["--objective", "cvar:1.5"], "cvar:ALPHA needs 0 < ALPHA < 1"),
        (["--max-rms-rate-dps", "-1"], "--max-rms-surface-rate-dps must be a positive number"),
        (["--max-rms-surface-rate-dps", "0"], "--max-rms-surface-rate-dps must be a positive"),
        (["--gains", str(root / "other.toml")], "is for controller adaptive"),
        (["--option", "hidden=20"], "controller backstepping has no such option"),
        (["--validation-seed", "2001"], "is the training seed"),
        (["--spec", str(nominal)], "uncertainty must be at least one sampled quantity"),
        (["--spec", str(sampled)], "gains.k2 must be a fixed number"),
        (["--spec", str(root / "nope.toml")], "cannot read campaign spec"),
        (["--spec", "campaign.json"], "must be table1 or a campaign spec .toml file"),
        (["--samples", "0"], "expected a positive integer"),
        (["--max-iter", "x"], "expected a positive integer"),
        (["--controller", "nonesuch"], "invalid choice"),
        (["OUT_IS_A_FILE"], "exists and is not a folder"),
        (["OUT_UNWRITABLE"], "cannot make this folder"),
    ], base


def test_every_bad_input_gets_one_line_exit_2_and_nothing_written(cli_run):
    root = cli_run["root"]
    cases, base = _bad_cases(root)
    failures = []
    for extra, message in cases:
        out = root / "never"
        argv = [*base, "--out", str(out), *extra]
        if extra == ["OUT_IS_A_FILE"]:
            argv = [*base, "--out", str(root / "a_file")]
        if extra == ["OUT_UNWRITABLE"]:  # refused before the tuning flies, not after
            argv = [*base, "--out", "/proc/flightctl-no/out"]
        if extra[0] in ("--samples", "--controller"):
            argv = [*base, "--out", str(out)]
            i = argv.index(extra[0])
            argv[i + 1] = extra[1]
        code, stdout, err = _run(argv)
        lines = err.strip().splitlines()
        if code != 2 or len(lines) != 1 or message not in err or out.exists():
            failures.append(f"{extra}: exit {code}, stderr {err!r}, wrote {out.exists()}")
    assert not failures, "\n".join(failures)


def test_bad_input_as_a_subprocess_is_one_line_without_traceback(cli_run, tmp_path):
    root = cli_run["root"]
    (root / "excl.toml").write_text("[bounds]\nk2 = [10.0, 20.0]\n")
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "flightctl.cli",
            "tune",
            "--controller",
            "backstepping",
            "--spec",
            str(root / "short.toml"),
            "--samples",
            "2",
            "--out",
            str(tmp_path / "x"),
            "--bounds",
            str(root / "excl.toml"),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "exclude the start value 8" in proc.stderr
    assert not (tmp_path / "x").exists()


class _Terminal:
    """A stderr that says it is a terminal."""

    def __init__(self):
        self.text = ""

    def isatty(self):
        return True

    def write(self, s):
        self.text += s

    def flush(self):
        pass


def test_progress_is_drawn_only_on_a_terminal_and_not_with_json(monkeypatch):
    from flightctl.commands.tune import _Progress

    rec = {
        "iteration": 3,
        "objective_rel": 0.5,
        "grad_norm": 0.1,
        "rms_rate_dps": 3.5,
        "effort_limit_dps": 3.6,
        "wall_s": 2.0,
    }
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    p = _Progress(True, "adaptive", 30)
    p(rec)
    p.close()
    assert "iteration 3/30" in term.text and term.text.startswith("\r")
    assert term.text.endswith("\r\x1b[K")  # the line is erased before the result
    term.text = ""
    quiet = _Progress(False, "adaptive", 30)  # --json
    quiet(rec)
    quiet.close()
    assert term.text == ""


# ----------------------------------------------------------------------------- issue 16
def _argv_into(cli_run, out, **flags):
    argv = list(cli_run["argv"])
    argv[argv.index("--out") + 1] = str(out)
    for flag, value in flags.items():
        flag = "--" + flag.replace("_", "-")
        if flag in argv:
            argv[argv.index(flag) + 1] = str(value)
        else:
            argv += [flag, str(value)]
    return argv


def test_no_gains_within_the_bound_is_exit_1_and_no_gains_file(cli_run, tmp_path):
    """Before: the last (infeasible) iterate was written as gains.toml under a header claiming
    the bound held, exit 0. A bound of 1 deg/s against the start's 3.9 is out of reach."""
    out = tmp_path / "infeasible"
    argv = _argv_into(cli_run, out, max_rms_surface_rate_dps=1.0, max_iter=3, samples=2)
    code, stdout, err = _run([*argv, "--json"])
    assert code == 1, err
    assert len(err.splitlines()) == 1 and "no gains meet the bound" in err, err
    assert "1 deg/s" in err, err
    assert not (out / "gains.toml").exists()
    doc = json.loads(stdout)
    assert doc["feasible"] is False and doc["gains"] is None
    assert doc["effort_best_dps"] > doc["effort_limit_dps"] == 1.0
    rec = json.loads((out / "run.json").read_text())
    assert rec["command"] == "tune" and rec["status"] == "failed"
    assert "no gains meet the bound" in rec["reason"]
    assert "gains.toml" not in rec["files"]
    report = (out / "report.md").read_text()
    assert "No gains meet the bound" in report and "RMS surface-command rate at most" not in report
    result = json.loads((out / "result.json").read_text())
    assert result["feasible"] is False and result["gains"] is None
    assert all(not h["feasible"] for h in result["history"])
    # In text mode too: exit 1, the one line on stderr, and no gains printed as tuned.
    code, stdout, err = _run(_argv_into(cli_run, tmp_path / "text", max_rms_surface_rate_dps=1.0,
                                        max_iter=3, samples=2))  # fmt: skip
    assert code == 1 and "no gains meet the bound" in err, err
    assert "->" not in stdout.split("gains", 1)[-1].splitlines()[0], stdout


def test_the_gains_file_header_states_the_effort_it_has(cli_run):
    header = (cli_run["out"] / "gains.toml").read_text().split("controller =")[0]
    doc = json.loads(cli_run["stdout"])
    assert f"{doc['effort_final_dps']:.6g} deg/s" in header, header
    assert f"bound {doc['effort_limit_dps']:.6g}" in header, header
    assert doc["feasible"] is True
    assert doc["effort_final_dps"] <= doc["effort_limit_dps"] * (1 + 1e-4)


def test_a_second_tune_into_a_finished_tune_folder_is_refused(cli_run):
    """Before: two tunes into one folder both exited 0 and mixed their files."""
    out = cli_run["out"]
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    code, _, err = _run(_argv_into(cli_run, out, max_iter=2))
    assert code == 2, err
    assert "holds a finished 'flightctl tune' run" in err and len(err.splitlines()) == 1, err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    rec = json.loads((out / "run.json").read_text())
    assert rec["command"] == "tune" and rec["status"] == "complete"
    assert sorted(rec["files"]) == sorted(FILES)


def test_a_tune_into_a_folder_another_writer_holds_is_refused_before_flying(cli_run, tmp_path,
                                                                            monkeypatch):  # fmt: skip
    from flightctl.io import FolderLock

    def never(*a, **k):
        raise AssertionError("flew while another process held the folder")

    monkeypatch.setattr("flightctl.tuning.solver.tune", never)
    out = tmp_path / "busy"
    with FolderLock(out, command="tune (another)"):
        code, _, err = _run(_argv_into(cli_run, out))
    assert code == 2 and "being written by another flightctl process" in err, err


def test_a_tune_that_cannot_write_its_report_leaves_no_gains_file(cli_run, tmp_path,
                                                                  monkeypatch):  # fmt: skip
    """Before: on a full disk tune left a gains.toml with no report."""
    import errno

    import flightctl.io
    import flightctl.tuning.report

    real = flightctl.io.write_atomic

    def full(path, data):
        if str(path).endswith("report.md"):
            raise OSError(errno.ENOSPC, "No space left on device")
        real(path, data)

    monkeypatch.setattr(flightctl.io, "write_atomic", full)
    monkeypatch.setattr(flightctl.tuning.report, "write_atomic", full, raising=False)
    out = tmp_path / "full"
    code, _, err = _run(_argv_into(cli_run, out, max_iter=2))
    assert code == 1 and "No space left" in err, err
    assert not (out / "gains.toml").exists()
    left = sorted(p.name for p in out.iterdir()) if out.exists() else []
    assert left in ([], ["run.json"]), left
    if left:
        assert json.loads((out / "run.json").read_text())["status"] == "failed"
