"""Parquet files of a campaign: one per finished chunk, and ``metrics.parquet`` from them all.

A chunk file ``DIR/chunks/chunk-0000k.parquet`` is written atomically (readers see no file or
the whole file) and carries the spec's fingerprint in its schema metadata, so a resume reuses
only the chunks of the same spec and code. ``assemble`` concatenates the chunks in order into
``DIR/metrics.parquet``: the same table whatever the chunking, the workers or the backend.

pyarrow (the optional ``campaign`` extra) is imported inside the functions.
"""

from __future__ import annotations

from pathlib import Path

from flightctl.campaigns.columns import CONTRACTION_COLUMN, METRIC_COLUMNS
from flightctl.campaigns.manifest import CHUNK_DIR, METRICS_FILE
from flightctl.campaigns.plan import Plan
from flightctl.campaigns.sampling import GAIN_PREFIX, PARAM_COLUMNS
from flightctl.io import write_atomic

FINGERPRINT_KEY = b"flightctl_campaign_fingerprint"
"""schema-metadata key of the spec's fingerprint"""


def chunk_path(out: Path, k: int) -> Path:
    return Path(out) / CHUNK_DIR / f"chunk-{k:05d}.parquet"


def _table(columns: dict, fingerprint: str):
    import pyarrow as pa

    fields = [pa.field("sample", pa.int64()), pa.field("controller", pa.string())]
    fields += [pa.field(c, pa.float64()) for c in PARAM_COLUMNS]
    types = {"diverged": pa.bool_(), "reason": pa.string(), "steps": pa.int64()}
    fields += [pa.field(c, types.get(c, pa.float64())) for c in METRIC_COLUMNS]
    fields.append(pa.field(CONTRACTION_COLUMN, pa.float64()))
    # The gains each run flew with (every gain of every controller of the spec).
    fields += [pa.field(c, pa.float64()) for c in columns if c.startswith(GAIN_PREFIX)]
    schema = pa.schema(fields, metadata={FINGERPRINT_KEY: fingerprint.encode()})
    return pa.table({f.name: pa.array(columns[f.name], type=f.type) for f in fields}, schema=schema)


def _parquet_bytes(table) -> bytes:
    import pyarrow as pa
    import pyarrow.parquet as pq

    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return sink.getvalue().to_pybytes()


def write_chunk(out: Path, k: int, columns: dict, fingerprint: str) -> Path:
    """Write chunk ``k`` atomically (readers see no file or the whole file)."""
    path = chunk_path(out, k)
    write_atomic(path, _parquet_bytes(_table(columns, fingerprint)))
    return path


def remove_partial(out: Path) -> None:
    """Delete the temporary files of chunk writes that were interrupted."""
    folder = Path(out) / CHUNK_DIR
    if folder.exists():
        for stale in folder.glob(".chunk-*.tmp"):
            stale.unlink(missing_ok=True)


def finished_chunks(out: Path, plan: Plan) -> set[int]:
    """Indices of the chunk files that are complete and belong to this plan."""
    import pyarrow.parquet as pq

    done = set()
    for k, (start, stop) in enumerate(plan.chunks):
        path = chunk_path(out, k)
        if not path.exists():
            continue
        try:
            meta = pq.read_schema(path).metadata or {}
            rows = pq.read_metadata(path).num_rows
        except Exception:  # unreadable: recompute it
            continue
        if meta.get(FINGERPRINT_KEY, b"").decode() != plan.fingerprint:
            raise ValueError(
                f"{path} belongs to a different campaign spec; use a fresh output folder"
            )
        if rows == (stop - start) * len(plan.configs):
            done.add(k)
    return done


def assemble(out: Path, plan: Plan):
    """metrics.parquet from the chunk files, in chunk order (a pandas DataFrame)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    tables = [pq.read_table(chunk_path(out, k)) for k in range(len(plan.chunks))]
    table = pa.concat_tables(tables)
    table = table.replace_schema_metadata({FINGERPRINT_KEY: plan.fingerprint.encode()})
    write_atomic(Path(out) / METRICS_FILE, _parquet_bytes(table))
    return table.to_pandas()


__all__ = [
    "FINGERPRINT_KEY",
    "assemble",
    "chunk_path",
    "finished_chunks",
    "remove_partial",
    "write_chunk",
]
