"""One writer per campaign folder (issue 9, item 1): the folder lock.

Two ``campaign run`` processes started at once into one new --out with different seeds: one
flies, the other is refused in one line (naming the first's PID while it runs), and the folder
holds one campaign whose spec.toml names the seed of its numbers. A lock left by a dead process
is taken over; the lock is released on an exception and on SIGTERM.
"""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
from contextlib import redirect_stderr
from pathlib import Path

import pytest

from flightctl.cli import main
from flightctl.io import LOCK_FILE, FolderBusy, FolderLock

pytest.importorskip("pyarrow")

SRC = Path(__file__).resolve().parents[2] / "src"

SPEC = """\
[campaign]
name = "lock"
runs = {runs}
seed = {seed}
controllers = ["backstepping"]
chunk_runs = 2

[scenario]
duration_s = 2.0

[uncertainty]
alpha0_deg = {{ distribution = "normal", std = 0.5 }}
"""


def _popen(*args) -> subprocess.Popen:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(SRC), env.get("PYTHONPATH")]))
    return subprocess.Popen(
        [sys.executable, "-m", "flightctl.cli", *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_two_writers_at_once_one_flies_the_other_is_refused(tmp_path):
    specs = []
    for seed in (1, 2):
        p = tmp_path / f"seed{seed}.toml"
        p.write_text(SPEC.format(runs=40, seed=seed))
        specs.append(p)
    out = tmp_path / "out"
    procs = [_popen("campaign", "run", s, "--out", out, "--no-figures") for s in specs]
    results = [(p.pid, *p.communicate(timeout=600), p.returncode) for p in procs]
    codes = sorted(r[3] for r in results)
    assert codes == [0, 2], [(r[3], r[2]) for r in results]
    (win_pid, _, _, _), (_, _, err, _) = sorted(results, key=lambda r: r[3])
    lines = err.splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    # Refused by the lock while the winner runs, or (if it finished first) by its campaign.
    assert f"PID {win_pid}" in lines[0] or "already holds a campaign" in lines[0], lines[0]
    # One campaign, whose spec names the seed of its numbers.
    from flightctl.campaigns.results import read_metrics
    from flightctl.campaigns.sampling import draw
    from flightctl.campaigns.spec import load_spec

    spec = load_spec(out / "spec.toml")
    winner = 1 if procs[0].returncode == 0 else 2
    assert spec.seed == winner
    df = read_metrics(out)
    assert len(df) == 40 and sorted(df["sample"]) == list(range(40))
    expected = draw(spec, range(40), (1.0,) * 6)["alpha0_deg"]
    assert list(df.sort_values("sample")["alpha0_deg"]) == pytest.approx(list(expected))
    assert not (out / LOCK_FILE).exists()


def test_a_second_writer_is_refused_naming_the_holder(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.format(runs=2, seed=1))
    out = tmp_path / "busy"
    out.mkdir()
    err = io.StringIO()
    with FolderLock(out, command="test holder"), redirect_stderr(err):
        assert main(["campaign", "run", str(spec), "--out", str(out)]) == 2
    line = err.getvalue()
    assert line.count("\n") == 1 and f"PID {os.getpid()}" in line, line
    assert sorted(p.name for p in out.iterdir()) == [], "nothing written by the refused writer"
    # the same for summarize (it writes the summary and figures)
    (out / "metrics.parquet").write_bytes(b"")
    err = io.StringIO()
    with FolderLock(out), redirect_stderr(err):
        assert main(["campaign", "summarize", str(out)]) == 2
    assert f"PID {os.getpid()}" in err.getvalue() and err.getvalue().count("\n") == 1


# The folder as the first of two writers leaves it while it starts: its lock taken, then its
# manifest being written (write_atomic's temporary file, no campaign.json yet), then written.
HALF_MADE = {
    "the manifest being written": {".campaign.json.k3x9q1.tmp": '{"command": "camp'},
    "the manifest written": {"campaign.json": '{"command": "campaign", "status": "running"}'},
}


@pytest.mark.parametrize("state", HALF_MADE, ids=list(HALF_MADE))
def test_a_second_writer_finds_the_first_half_way_and_is_refused_naming_it(tmp_path, state):
    """The race of ``test_two_writers_at_once...`` made deterministic: the folder looked into
    before its lock was taken was refused as "holds other files" (the first state) or as a
    campaign to resume (the second), while its first writer was still running."""
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.format(runs=2, seed=1))
    out = tmp_path / "race"
    with FolderLock(out, command="campaign run lock"):  # the first writer, in this process
        for name, text in HALF_MADE[state].items():
            (out / name).write_text(text)
        before = sorted(p.name for p in out.iterdir())
        err = io.StringIO()
        with redirect_stderr(err):
            assert main(["campaign", "run", str(spec), "--out", str(out), "--no-figures"]) == 2
        line = err.getvalue()
        assert line.count("\n") == 1 and f"PID {os.getpid()}" in line, line
        assert "holds" not in line and "resume" not in line, line
        assert sorted(p.name for p in out.iterdir()) == before, "the first writer's files stay"


def test_summarize_of_a_folder_being_made_names_its_writer(tmp_path):
    out = tmp_path / "race"
    with FolderLock(out, command="campaign run lock"):
        for name, text in HALF_MADE["the manifest being written"].items():
            (out / name).write_text(text)
        err = io.StringIO()
        with redirect_stderr(err):
            assert main(["campaign", "summarize", str(out)]) == 2
        line = err.getvalue()
        assert line.count("\n") == 1 and f"PID {os.getpid()}" in line, line  # not "holds no"


def test_a_folder_of_unrelated_files_is_refused_as_such_and_left_as_it_was(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.format(runs=2, seed=1))
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    err = io.StringIO()
    with redirect_stderr(err):
        assert main(["campaign", "run", str(spec), "--out", str(out), "--no-figures"]) == 2
    line = err.getvalue()
    assert line.count("\n") == 1 and "holds other files" in line, line
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"], "no lock file left behind"


def test_the_lock_makes_its_folder_again_when_another_writer_removed_it(tmp_path, monkeypatch):
    """Two writers into one new folder: the other's probe of the folder (or its lock's release)
    removes the folder it made between this lock's making it and writing the lock file in it;
    the lock raised FileNotFoundError (a traceback)."""
    import tempfile

    import flightctl.io as fio

    folder = tmp_path / "new"
    real = tempfile.mkstemp
    removed = []

    def mkstemp(*args, **kwargs):
        if not removed:
            folder.rmdir()  # the other writer's rmdir of the (empty) folder it made
            removed.append(folder)
        return real(*args, **kwargs)

    monkeypatch.setattr(fio.tempfile, "mkstemp", mkstemp)
    with FolderLock(folder) as lock:
        assert removed and lock.held and (folder / LOCK_FILE).exists()
    assert not folder.exists(), "the folder the lock made is removed with it"


def test_a_stale_lock_of_a_dead_process_is_taken_over(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.format(runs=2, seed=1))
    out = tmp_path / "stale"
    out.mkdir()
    pid = _dead_pid()
    (out / LOCK_FILE).write_text(json.dumps({"pid": pid, "host": os.uname().nodename}))
    err = io.StringIO()
    with redirect_stderr(err):
        assert main(["campaign", "run", str(spec), "--out", str(out), "--no-figures"]) == 0
    assert f"stale lock of PID {pid}" in err.getvalue(), err.getvalue()
    assert not (out / LOCK_FILE).exists() and (out / "metrics.parquet").exists()


def test_lock_is_released_on_an_exception_and_refuses_while_held(tmp_path):
    folder = tmp_path / "f"
    with pytest.raises(ZeroDivisionError):
        with FolderLock(folder):
            assert (folder / LOCK_FILE).exists()
            with pytest.raises(FolderBusy, match=f"PID {os.getpid()}"):
                FolderLock(folder).acquire()
            1 / 0  # noqa: B018
    assert not (folder / LOCK_FILE).exists()
    assert not folder.exists(), "the lock removes the folder it made when nothing else used it"


def test_sigterm_releases_the_lock_and_marks_the_campaign_interrupted(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.format(runs=400, seed=3))
    out = tmp_path / "term"
    proc = _popen("campaign", "run", spec, "--out", out, "--no-figures")
    deadline = time.monotonic() + 300
    while not (out / "chunks").exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, "the campaign ended before it could be stopped"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 128 + signal.SIGTERM, (proc.returncode, err)
    assert len(err.splitlines()) == 1 and "--resume" in err, err
    assert not (out / LOCK_FILE).exists()
    assert json.loads((out / "campaign.json").read_text())["status"] == "interrupted"
