"""Output folders (issue 16, item 3): every command that writes a folder takes its lock, refuses a
folder that holds another command's results, writes atomically and marks a run that did not
finish (``flightctl.io.OutputFolder``, the manifest run.json / campaign.json).

Before: ``simulate --out`` and ``reproduce --out`` overwrote a campaign folder's summary.json and
report.html, even while the campaign held the lock; a folder's files said nothing of who wrote
them or whether the run finished.
"""

from __future__ import annotations

import hashlib
import io
import json
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest

from flightctl.cli import main
from flightctl.io import (
    LOCK_FILE,
    RUN_MANIFEST,
    FolderBusy,
    FolderLock,
    ManifestError,
    OutputFolder,
    check_folder,
    read_record,
)


def _cli(*args) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            code = main([str(a) for a in args])
        except SystemExit as exc:
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def _state(folder: Path) -> dict:
    """Every file under ``folder`` with its SHA-256."""
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _campaign_folder(root: Path, status: str = "complete") -> Path:
    """A folder laid out as a finished campaign's (its manifest and result files)."""
    out = root / "campaign"
    (out / "chunks").mkdir(parents=True)
    (out / "campaign.json").write_text(
        json.dumps({"fingerprint": "0123456789abcdef", "status": status, "chunks": 1})
    )
    (out / "spec.toml").write_text('[campaign]\nname = "c"\n')
    (out / "summary.json").write_text('{"campaign": "its own summary"}\n')
    (out / "report.html").write_text("<html>the campaign's report</html>\n")
    return out


SIMULATE = ("simulate", "--duration-s", "0.05")


def test_simulate_refuses_a_campaign_folder_and_leaves_it_untouched(tmp_path):
    out = _campaign_folder(tmp_path)
    before = _state(out)
    code, _, err = _cli(*SIMULATE, "--out", out)
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "'flightctl campaign'" in err, err
    assert "campaign.json" in err and "another output folder" in err, err
    assert _state(out) == before


def test_reproduce_refuses_a_campaign_folder_before_flying(tmp_path, monkeypatch):
    out = _campaign_folder(tmp_path)
    before = _state(out)
    flown = []

    def reproduce(out, dt_s, progress):  # would overwrite summary.json and report.html
        flown.append(out)
        (Path(out) / "summary.json").write_text("{}")
        return {"wall_time_s": 0.0, "alpha_trim_deg": 2.659, "claims": []}

    monkeypatch.setattr("flightctl.report.reproduce.reproduce", reproduce)
    code, _, err = _cli("reproduce", "--out", out)
    assert code == 2 and "'flightctl campaign'" in err, err
    assert not flown and _state(out) == before


def test_simulate_refuses_a_folder_whose_campaign_holds_the_lock(tmp_path):
    out = tmp_path / "busy"
    with FolderLock(out, command="campaign run busy"):  # a campaign starting in it
        code, _, err = _cli(*SIMULATE, "--out", out)
        assert code == 2, err
        assert "being written by another flightctl process" in err, err
        assert sorted(p.name for p in out.iterdir()) == [LOCK_FILE]


def test_a_folder_whose_writer_is_writing_its_manifest_is_refused_naming_the_writer(tmp_path):
    """The commands' check of --out (``check_out_folder``) looks into the folder under its lock:
    checked without it, another writer's manifest being written (its temporary file, no run.json
    yet) was "files that no flightctl run recorded"."""
    out = tmp_path / "busy"
    with FolderLock(out, command="simulate"):
        (out / ".run.json.k3x9q1.tmp").write_text('{"command": "sim')
        code, _, err = _cli(*SIMULATE, "--out", out)
        assert code == 2 and err.count("\n") == 1, err
        assert "being written by another flightctl process" in err, err
        assert "no flightctl run recorded" not in err, err
        assert sorted(p.name for p in out.iterdir()) == [LOCK_FILE, ".run.json.k3x9q1.tmp"]


def test_simulate_records_its_run_and_replaces_only_its_own(tmp_path):
    out = tmp_path / "sim"
    code, _, err = _cli(*SIMULATE, "--out", out)
    assert code == 0, err
    rec = read_record(out)
    assert rec is not None and rec.command == "simulate" and rec.finished
    assert sorted(rec.doc["files"]) == ["response.png", "summary.json", "trajectory.csv"]
    assert not (out / LOCK_FILE).exists()
    # Again into the same folder: its own earlier run is replaced.
    code, _, err = _cli(*SIMULATE, "--out", out)
    assert code == 0, err
    assert read_record(out).finished
    # A tuning's folder is not a simulation's.
    (out / RUN_MANIFEST).write_text(json.dumps({"command": "tune", "status": "complete"}))
    before = _state(out)
    code, _, err = _cli(*SIMULATE, "--out", out)
    assert code == 2 and "'flightctl tune'" in err, err
    assert _state(out) == before


def test_simulate_refuses_a_folder_of_unrecorded_files(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "summary.json").write_text('{"my": "notes"}')
    code, _, err = _cli(*SIMULATE, "--out", out)
    assert code == 2 and "no flightctl run recorded" in err, err
    assert (out / "summary.json").read_text() == '{"my": "notes"}'


@pytest.mark.parametrize(
    "text, why",
    [
        ("{not json", "not JSON"),
        ("[1, 2]", "not a JSON object"),
        ('{"command": "simulate", "status": "halfway"}', "status 'halfway'"),
        ('{"command": "", "status": "complete"}', "command ''"),
    ],
)
def test_a_damaged_manifest_is_refused_not_guessed(tmp_path, text, why):
    out = tmp_path / "damaged"
    out.mkdir()
    (out / RUN_MANIFEST).write_text(text)
    code, _, err = _cli(*SIMULATE, "--out", out)
    assert code == 2 and why in err and "damaged manifest" in err, err
    with pytest.raises(ManifestError, match="damaged manifest"):
        read_record(out)


def test_campaign_and_league_refuse_each_others_folders_and_other_commands(tmp_path):
    campaign = _campaign_folder(tmp_path)
    spec = tmp_path / "league.toml"
    spec.write_text(
        '[league]\nsamples = 1\nseed = 1\nchunk_runs = 1\ncontrollers = ["backstepping"]\n'
        'scenarios = ["paper"]\nduration_s = 0.05\n[conditions]\nspeed_fps = [500.0]\n'
        "altitude_ft = [10000.0]\nxcg = [0.35]\n"
    )
    before = _state(campaign)
    for resume in ([], ["--resume"]):
        code, _, err = _cli("league", "--spec", spec, "--out", campaign, *resume)
        assert code == 2 and "'flightctl campaign'" in err, (resume, err)
    assert _state(campaign) == before

    tuned = tmp_path / "tuned"
    tuned.mkdir()
    (tuned / RUN_MANIFEST).write_text(json.dumps({"command": "tune", "status": "complete"}))
    (tuned / "gains.toml").write_text('controller = "backstepping"\n[gains]\nk2 = 9.0\n')
    before = _state(tuned)
    cspec = tmp_path / "c.toml"
    cspec.write_text(
        '[campaign]\nname = "c"\nruns = 1\nseed = 1\ncontrollers = ["backstepping"]\n'
        "[scenario]\nduration_s = 0.05\n"
    )
    for argv in (
        ("league", "--spec", spec, "--out", tuned),
        ("league", "--spec", spec, "--out", tuned, "--resume"),
        ("campaign", "run", cspec, "--out", tuned),
        ("campaign", "run", cspec, "--out", tuned, "--resume"),
    ):
        code, _, err = _cli(*argv)
        assert code == 2 and "'flightctl tune'" in err, (argv, err)
    assert _state(tuned) == before


# ----------------------------------------------------------------------------- the mechanism
def test_a_run_is_running_then_complete_and_lists_its_files_before_writing_them(tmp_path):
    out = tmp_path / "run"
    with OutputFolder(out, "simulate") as folder:
        doc = json.loads((out / RUN_MANIFEST).read_text())
        assert doc["command"] == "simulate" and doc["status"] == "running"
        assert (out / LOCK_FILE).exists()
        seen = []
        real = folder._write_manifest

        def spy():
            real()
            seen.append(json.loads((out / RUN_MANIFEST).read_text())["files"])

        folder._write_manifest = spy
        folder.write("a.txt", "x")
        assert seen == [["a.txt"]]  # listed before it was written
    doc = json.loads((out / RUN_MANIFEST).read_text())
    assert doc["status"] == "complete" and doc["files"] == ["a.txt"] and "finished" in doc
    assert not (out / LOCK_FILE).exists()


def test_a_failed_run_discards_its_files_and_says_why(tmp_path):
    out = tmp_path / "replaced"
    with OutputFolder(out, "tune"):
        pass  # an earlier run that did not finish
    (out / RUN_MANIFEST).write_text(
        json.dumps({"command": "tune", "status": "failed", "files": ["old.txt"]})
    )
    (out / "old.txt").write_text("the earlier run's")
    with pytest.raises(OSError, match="No space left"):
        with OutputFolder(out, "tune") as folder:
            assert not (out / "old.txt").exists()  # the earlier run's files go first
            folder.write("history.csv", "1,2\n")
            raise OSError(28, "No space left on device")
    doc = json.loads((out / RUN_MANIFEST).read_text())
    assert doc["status"] == "failed" and "No space left" in doc["reason"], doc
    assert sorted(p.name for p in out.iterdir()) == [RUN_MANIFEST]  # nothing half-written

    new = tmp_path / "new"
    with pytest.raises(RuntimeError):
        with OutputFolder(new, "tune") as folder:
            folder.write("history.csv", "1,2\n")
            raise RuntimeError("the solver failed")
    assert not new.exists()  # a folder this run made, with no result: gone


def test_an_interrupted_run_is_marked_interrupted(tmp_path):
    out = tmp_path / "stop"
    out.mkdir()
    (out / RUN_MANIFEST).write_text(json.dumps({"command": "reproduce", "status": "complete"}))
    with pytest.raises(KeyboardInterrupt):
        with OutputFolder(out, "reproduce", replace=True) as folder:
            folder.write("fig3.png", b"png")
            raise KeyboardInterrupt
    doc = json.loads((out / RUN_MANIFEST).read_text())
    assert doc["status"] == "interrupted" and not (out / "fig3.png").exists()


def test_a_finished_run_is_replaced_only_when_the_command_says_so(tmp_path):
    out = tmp_path / "done"
    with OutputFolder(out, "tune") as folder:
        folder.write("gains.toml", "x")
    with pytest.raises(ValueError, match="holds a finished 'flightctl tune' run"):
        check_folder(out, "tune")
    assert check_folder(out, "tune", replace=True).finished
    with pytest.raises(ValueError, match="holds the results of 'flightctl tune'"):
        check_folder(out, "simulate", replace=True)
    with pytest.raises(FolderBusy):
        with FolderLock(out, command="another tune"):
            with OutputFolder(out, "tune", replace=True):
                pass
    assert (out / "gains.toml").read_text() == "x"


def test_simulate_acmi_is_not_written_into_another_commands_folder(tmp_path):
    out = _campaign_folder(tmp_path)
    before = _state(out)
    code, _, err = _cli(*SIMULATE, "--acmi", out / "flight.acmi")
    assert code == 2 and "'flightctl campaign'" in err and "--acmi" in err, err
    assert _state(out) == before


def test_a_run_whose_last_manifest_write_fails_is_not_left_looking_finished(tmp_path,
                                                                           monkeypatch):  # fmt: skip
    import flightctl.io

    out = tmp_path / "full"
    out.mkdir()
    real = flightctl.io.write_atomic
    calls = []

    def full_at_the_end(path, data):
        calls.append(Path(path).name)
        if Path(path).name == RUN_MANIFEST and '"complete"' in str(data):
            raise OSError(28, "No space left on device")
        real(path, data)

    monkeypatch.setattr(flightctl.io, "write_atomic", full_at_the_end)
    with pytest.raises(OSError):
        with OutputFolder(out, "tune") as folder:
            folder.write("gains.toml", "x")
    assert not (out / "gains.toml").exists()
    assert json.loads((out / RUN_MANIFEST).read_text())["status"] == "failed"
