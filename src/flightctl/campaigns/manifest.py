"""A campaign's folder: its layout, its manifest, the versions record and the refusals.

    DIR/campaign.json     the manifest: command, fingerprint, status, chunk counts, timings
    DIR/spec.toml         the spec as run (and its checksum, spec.toml.sha256)
    DIR/versions.json     Python, platform and package versions of the first run
    DIR/chunks/           one Parquet file per finished chunk (``chunks``)
    DIR/metrics.parquet   all chunks in order
    DIR/summary.json, summary.md, figures/

The manifest is the folder's record of ``flightctl.io.OutputFolder`` (written first, status
"running", before any other file). ``check_out_dir`` refuses, before anything is written, a
folder that holds another command's results or files no run recorded, to overwrite a
campaign, to resume a folder that holds none or whose manifest is damaged, or to resume one
made from a different spec (naming the keys that differ). A folder stopped before its manifest
was written (by flightctl versions that wrote spec.toml first) resumes when its spec.toml is
this spec: its chunks are verified one by one.
"""

from __future__ import annotations

import platform
import sys
from importlib import metadata
from pathlib import Path

import flightctl.sim.compile as sim_compile
from flightctl.campaigns.spec import load_spec
from flightctl.io import ManifestError, is_empty_folder, json_text, read_record, write_atomic
from flightctl.validation import fail, names_text

MANIFEST = "campaign.json"
SPEC_FILE = "spec.toml"
VERSIONS_FILE = "versions.json"
CHUNK_DIR = "chunks"
METRICS_FILE = "metrics.parquet"
INTEGRITY = "sha256 sidecar per Parquet file and spec.toml (NAME.sha256, as written by sha256sum)"
"""campaign.json's ``integrity``: how the folder's files are checksummed"""
INTEGRITY_PARQUET = "sha256 sidecar per Parquet file (NAME.sha256, as written by sha256sum)"
"""the ``integrity`` of folders made before spec.toml had its checksum"""

PACKAGES = (
    "flightctl",
    "casadi",
    "numpy",
    "scipy",
    "pandas",
    "pyarrow",
    "dask",
    "distributed",
    "matplotlib",
)
"""the packages whose versions ``versions.json`` records"""


def spec_diff(a: dict, b: dict, prefix: str = "") -> list[str]:
    """The keys (``table.key``) whose values differ between two spec dicts."""
    keys = sorted(set(a) | set(b))
    out = []
    for k in keys:
        va, vb = a.get(k), b.get(k)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += spec_diff(va, vb, f"{prefix}{k}.")
        elif va != vb:
            out.append(f"{prefix}{k}")
    return out


def holds_campaign(out: Path, manifest: str = MANIFEST) -> bool:
    """Folder ``out`` holds (part of) a campaign (or of another experiment whose manifest is
    ``manifest``: the same files)."""
    return any((Path(out) / n).exists() for n in (manifest, SPEC_FILE, CHUNK_DIR, METRICS_FILE))


def check_out_dir(
    out: Path,
    spec,
    fingerprint: str,
    resume: bool,
    *,
    what: str = "campaign",
    manifest_name: str = MANIFEST,
    load=load_spec,
    holds=None,
) -> None:
    """Refuse to write into a folder that holds another command's results, to overwrite a
    run, or to resume one from a different spec or code (one-line ``ValueError`` naming what
    differs). ``what`` (the command), ``manifest_name``, ``load`` (its spec file's reader) and
    ``holds`` (does ``out`` hold one; default: its manifest, spec.toml, chunks or
    metrics.parquet) say which kind of run: a campaign by default
    (``flightctl.campaigns.runner.FolderKind``)."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        fail("out", f"a folder (new, or holding the {what} to resume)", f"the file {out}")
    try:
        rec = read_record(out)
    except ManifestError as exc:
        if resume:
            raise ValueError(
                f"cannot resume: {exc}; delete it to resume from the chunks (each is verified "
                "against its checksum and this spec), or use another output folder"
            ) from None
        raise ValueError(f"{exc}; use another output folder") from None
    if rec is not None and rec.command != what:
        raise ValueError(f"{out} holds {rec.describe()}: name another output folder")
    held = holds(out) if holds is not None else holds_campaign(out, manifest_name)
    if not resume:
        if held:
            raise ValueError(
                f"{out} already holds a {what}; resume it (--resume) or choose another "
                "output folder"
            )
        if out.exists() and not is_empty_folder(out):
            raise ValueError(f"{out} holds other files: name a new or an empty folder")
        return
    if rec is None:
        if not held:
            raise ValueError(
                f"cannot resume: {out} holds no {what} to resume (no {manifest_name}); start "
                "one without resuming"
            )
        # Stopped before its manifest was written: resumable when its spec is this one (its
        # chunks carry their fingerprint and checksum, and are verified one by one).
        if (out / SPEC_FILE).exists():
            try:
                diff = spec_diff(load(out / SPEC_FILE).to_dict(), spec.to_dict())
            except ValueError as exc:
                raise ValueError(
                    f"cannot resume: {out} has no {manifest_name}, and its {SPEC_FILE} does not "
                    f"read ({exc}); use another output folder"
                ) from None
            if diff:
                raise _different_spec(out, what, diff)
        return
    old = rec.doc
    if old.get("fingerprint") == fingerprint:
        return
    diff = None
    try:
        diff = spec_diff(load(out / SPEC_FILE).to_dict(), spec.to_dict())
    except ValueError:
        pass
    if diff:
        raise _different_spec(out, what, diff)
    # The same spec (or its spec.toml no longer reads): the code or the libraries changed.
    built = old.get("build") if isinstance(old.get("build"), dict) else None
    now = spec.build_info()
    changed = (
        [f"{k} {built.get(k)} -> {now.get(k)}" for k in now if built.get(k) != now[k]]
        if built is not None
        else []
    )
    detail = f" ({names_text(changed, 3)})" if changed else ""
    same = "the same spec, " if diff is not None else ""
    raise ValueError(
        f"cannot resume: {out} holds a {what} made by other code or library versions "
        f"({same}other build{detail}); its chunks cannot be mixed with new ones: use "
        "another output folder, or resume with the version that made it"
    )


def _different_spec(out: Path, what: str, diff: list[str]) -> ValueError:
    return ValueError(
        f"cannot resume: {out} holds a {what} from a different spec (differs in "
        f"{names_text(diff)}); resume it with the spec it was started with, or use another "
        "output folder"
    )


def write_json(path: Path, doc: dict) -> None:
    """``doc`` as indented JSON (a non-finite number as null), written atomically."""
    write_atomic(path, json_text(doc))


def versions() -> dict:
    """Versions of Python, the platform and the packages a campaign uses."""
    out = {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "machine": platform.machine(),
    }
    for pkg in PACKAGES:
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    out["c_compiler"] = sim_compile.c_compiler()
    return out


__all__ = [
    "CHUNK_DIR",
    "INTEGRITY",
    "INTEGRITY_PARQUET",
    "MANIFEST",
    "METRICS_FILE",
    "SPEC_FILE",
    "VERSIONS_FILE",
    "check_out_dir",
    "holds_campaign",
    "spec_diff",
    "versions",
    "write_json",
]
