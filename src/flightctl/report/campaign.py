"""The report of a campaign folder: summary.json, summary.md and the figures.

``write_figures(DIR, metrics)`` draws the campaign figures into DIR/figures (the ``figures``
hook of ``flightctl.campaigns.runner.run_campaign``); ``summarize(DIR)`` verifies everything
of a finished campaign it reads (``verify``: ``DamagedCampaign``, one line naming the first bad
file and the remedy) and rebuilds its summary and figures from its metrics.parquet (``flightctl
campaign summarize``), with report.html beside them (interactive plots and the summary tables,
offline: ``flightctl.report.html``), holding the folder's lock meanwhile.
"""

from __future__ import annotations

from pathlib import Path

from flightctl.campaigns.chunks import damaged_files, foreign_files
from flightctl.campaigns.manifest import (
    INTEGRITY,
    INTEGRITY_PARQUET,
    MANIFEST,
    SPEC_FILE,
    holds_campaign,
)
from flightctl.campaigns.results import read_metrics, write_summary
from flightctl.io import (
    RUN_MANIFEST,
    FolderLock,
    ManifestError,
    check_unlocked,
    read_record,
    read_toml,
    verify_checked,
    write_atomic,
)
from flightctl.plots.campaign import save_figures
from flightctl.report.html import REPORT_FILE, campaign_page

FIGURE_DIR = "figures"


class DamagedCampaign(RuntimeError):
    """A file of a campaign folder fails its checksum, is not this campaign's, or its manifest
    is missing or damaged (one line naming the first such file and the remedy)."""

    def __init__(self, out: Path, damaged: list[str], remedy: str | None = None):
        self.damaged = damaged
        more = f" (and {len(damaged) - 1} more damaged file(s))" if len(damaged) > 1 else ""
        resume = (
            f"recompute with 'flightctl campaign run {Path(out) / SPEC_FILE} --out {out} --resume'"
        )
        super().__init__(f"{Path(out) / damaged[0]}{more}; {remedy or resume}")


def write_figures(out: str | Path, df) -> list[Path]:
    """Draw the campaign figures of metrics table ``df`` into ``out``/figures."""
    return save_figures(df, Path(out) / FIGURE_DIR)


def verify(out: str | Path, notice=None) -> dict:
    """Raise ``DamagedCampaign`` unless campaign folder ``out`` is a finished campaign whose
    every file ``summarize`` reads is intact and its own; returns the summary's ``campaign``
    block (name, runs, seed, controllers, fingerprint). Checked: the manifest campaign.json
    (present, a JSON object, status "complete", its checksum record, fingerprint, chunk count,
    runs and controllers); the checksum of every chunk, of metrics.parquet and of spec.toml;
    that spec.toml is the manifest's campaign; that every chunk and metrics.parquet carry the
    manifest's fingerprint, that the chunks hold samples 0 to runs - 1 in order, each flown by
    every controller, and that metrics.parquet is their rows in order. A folder of another
    command is a ``ValueError``. (``notice`` is kept for callers; nothing is only noted.)"""
    out = Path(out)
    again = f"it cannot be verified: run {out / SPEC_FILE} again into a new folder"
    try:
        rec = read_record(out)
    except ManifestError as exc:
        raise DamagedCampaign(out, [f"{exc.path.name}: {exc.why}"], again) from None
    if rec is None:
        raise DamagedCampaign(
            out,
            [f"{MANIFEST}: missing"],
            f"{again}, or recompute it with 'flightctl campaign run {out / SPEC_FILE} --out "
            f"{out} --resume'",
        )
    if rec.command != "campaign":
        raise ValueError(f"{out} holds {rec.describe()}, not a campaign")
    doc = rec.doc
    if not rec.finished:
        why = f": {doc['reason']}" if isinstance(doc.get("reason"), str) else ""
        raise DamagedCampaign(
            out, [f"{MANIFEST}: the campaign did not finish (status {rec.status}{why})"],
            f"continue it with 'flightctl campaign run {out / SPEC_FILE} --out {out} --resume'",
        )  # fmt: skip
    fields = {
        "integrity": doc.get("integrity") in (INTEGRITY, INTEGRITY_PARQUET),
        "fingerprint": isinstance(doc.get("fingerprint"), str) and bool(doc["fingerprint"]),
        "chunks": _count(doc.get("chunks")),
        "runs": _count(doc.get("runs")),
        "name": isinstance(doc.get("name"), str),
        "controllers": isinstance(doc.get("controllers"), list)
        and bool(doc["controllers"])
        and all(isinstance(c, str) for c in doc["controllers"]),
    }
    bad = [k for k, ok in fields.items() if not ok]
    if bad:
        what = "records no checksums" if "integrity" in bad else "damaged manifest"
        shown = ", ".join(f"{k} {str(doc.get(k))[:40]!r}" for k in bad)
        raise DamagedCampaign(out, [f"{MANIFEST}: {what} ({shown})"], again)
    damaged = damaged_files(out, doc["chunks"])
    if doc["integrity"] == INTEGRITY:
        why = verify_checked(out / SPEC_FILE)
        if why is not None:
            damaged.append(f"{SPEC_FILE}: {why}")
    if damaged:
        raise DamagedCampaign(out, damaged)
    meta = _spec_meta(out, doc)
    foreign = foreign_files(out, doc["chunks"], doc["runs"], doc["controllers"], doc["fingerprint"])
    if foreign:
        raise DamagedCampaign(
            out,
            foreign,
            f"delete it and recompute with 'flightctl campaign run {out / SPEC_FILE} --out {out} "
            "--resume'",
        )
    return meta


def _count(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 1


def _spec_meta(out: Path, doc: dict) -> dict:
    """The summary's campaign block: spec.toml's name, runs, seed and controllers (which must
    be the manifest's) and the manifest's fingerprint."""
    try:
        camp = read_toml(out / SPEC_FILE, "campaign spec").get("campaign")
    except ValueError as exc:
        raise DamagedCampaign(out, [f"{SPEC_FILE}: {exc}"]) from None
    if not isinstance(camp, dict):
        raise DamagedCampaign(out, [f"{SPEC_FILE}: no [campaign] table"])
    for key in ("name", "runs", "controllers"):
        if camp.get(key) != doc[key]:
            raise DamagedCampaign(
                out,
                [
                    f"{SPEC_FILE}: not this campaign's spec ({key} {str(camp.get(key))[:40]!r}, "
                    f"the manifest's {str(doc[key])[:40]!r})"
                ],
            )
    seed = camp.get("seed")
    if not isinstance(seed, int) or isinstance(seed, bool):
        raise DamagedCampaign(out, [f"{SPEC_FILE}: campaign.seed {str(seed)[:40]!r}"])
    return {
        "name": doc["name"],
        "runs": doc["runs"],
        "seed": seed,
        "controllers": list(doc["controllers"]),
        "fingerprint": doc["fingerprint"],
    }


def summarize(out: str | Path, figures: bool = True, notice=None) -> dict:
    """Verify campaign folder ``out`` (``verify``) and rebuild summary.json, summary.md and
    (``figures``) the figures and the interactive report.html from its metrics.parquet;
    returns the summary."""
    out = Path(out)
    if not (holds_campaign(out) or (out / RUN_MANIFEST).exists()):
        # the one-line error for a folder without results (or the writer still making them)
        check_unlocked(out, lambda: read_metrics(out))
    with FolderLock(out, command="campaign summarize", notice=notice):
        meta = verify(out, notice)
        df = read_metrics(out)
        summary = write_summary(out, df, meta=meta)
        if figures:
            write_figures(out, df)
            write_atomic(out / REPORT_FILE, campaign_page(summary, df))
    return summary


__all__ = ["FIGURE_DIR", "DamagedCampaign", "summarize", "verify", "write_figures"]
