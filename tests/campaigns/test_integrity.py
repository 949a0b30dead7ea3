"""Integrity of campaign results (issue 9, item 1), end to end through the CLI as subprocesses.

Every chunk and metrics.parquet carry a SHA-256 sidecar. A chunk with a flipped bit (which
often still reads as valid Parquet with other numbers) or a damaged page header (unreadable) is
named by ``campaign summarize`` in one line (exit 1) and named and recomputed by ``campaign run
--resume``, which then rebuilds a metrics.parquet identical to the undamaged one.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("pyarrow")

SRC = Path(__file__).resolve().parents[2] / "src"

TINY = """\
[campaign]
name = "tiny"
runs = 4
seed = 11
controllers = ["backstepping"]
chunk_runs = 2

[scenario]
duration_s = 2.0

[uncertainty]
alpha0_deg = { distribution = "normal", std = 0.5 }
"""


def run_cli(*args, cwd=None) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(SRC), env.get("PYTHONPATH")]))
    return subprocess.run(
        [sys.executable, "-m", "flightctl.cli", *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=600,
    )


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """(spec, folder, metrics.parquet bytes) of a finished tiny campaign (2 chunks)."""
    root = tmp_path_factory.mktemp("integrity")
    spec = root / "tiny.toml"
    spec.write_text(TINY)
    out = root / "done"
    res = run_cli("campaign", "run", spec, "--out", out, "--no-figures")
    assert res.returncode == 0, res.stderr
    return spec, out, (out / "metrics.parquet").read_bytes()


def _copy(finished, tmp_path) -> Path:
    _, out, _ = finished
    dest = tmp_path / "copy"
    shutil.copytree(out, dest)
    return dest


def _flip_bit(path: Path, offset: int, bit: int = 3) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 1 << bit
    path.write_bytes(bytes(data))


def test_every_parquet_file_has_a_checksum_sidecar(finished):
    _, out, _ = finished
    files = sorted(out.rglob("*.parquet"))
    assert [p.name for p in files] == [
        "chunk-00000.parquet",
        "chunk-00001.parquet",
        "metrics.parquet",
    ]
    import hashlib

    for p in files:
        digest, name = (p.parent / (p.name + ".sha256")).read_text().split()
        assert name == p.name and digest == hashlib.sha256(p.read_bytes()).hexdigest(), p
    manifest = json.loads((out / "campaign.json").read_text())
    assert manifest["status"] == "complete" and "sha256" in manifest["integrity"]


def test_damaged_files_are_named_by_summarize_and_recomputed_by_resume(finished, tmp_path):
    """Chunk 0 gets a damaged page header (unreadable), chunk 1 one flipped bit (still valid
    Parquet, other numbers: the silent case of the issue), metrics.parquet one flipped bit."""
    spec, _, reference = finished
    out = _copy(finished, tmp_path)
    header = out / "chunks" / "chunk-00000.parquet"
    data = bytearray(header.read_bytes())
    data[4:40] = b"\xff" * 36  # the first page header follows the 4-byte magic "PAR1"
    header.write_bytes(bytes(data))
    flipped = out / "chunks" / "chunk-00001.parquet"
    _flip_bit(flipped, flipped.stat().st_size // 3)
    _flip_bit(out / "metrics.parquet", (out / "metrics.parquet").stat().st_size // 2)

    summ = run_cli("campaign", "summarize", out, "--no-figures")
    assert summ.returncode == 1, (summ.returncode, summ.stderr)
    lines = summ.stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in summ.stderr, summ.stderr
    assert "chunk-00000.parquet" in lines[0] and "2 more damaged" in lines[0], lines[0]
    assert "--resume" in lines[0], lines[0]
    assert not (out / ".flightctl.lock").exists()

    res = run_cli("campaign", "run", spec, "--out", out, "--resume", "--json", "--no-figures")
    assert res.returncode == 0, res.stderr
    notes = [line for line in res.stderr.splitlines() if "note:" in line]
    assert len(notes) == 2, res.stderr
    assert "chunk-00000.parquet" in notes[0] and "recomputing" in notes[0], notes
    assert "chunk-00001.parquet" in notes[1] and "checksum mismatch" in notes[1], notes
    result = json.loads(res.stdout)
    assert result["chunks_computed"] == 2 and result["chunks_reused"] == 0
    assert (out / "metrics.parquet").read_bytes() == reference
