"""Parquet files of a campaign: one per finished chunk, and ``metrics.parquet`` from them all.

A chunk file ``DIR/chunks/chunk-0000k.parquet`` is written atomically (readers see no file or
the whole file) and carries the spec's fingerprint in its schema metadata, so a resume reuses
only the chunks of the same spec and code. Next to it, ``chunk-0000k.parquet.sha256`` records
the SHA-256 of its bytes (``flightctl.io.write_checked``; ``sha256sum -c`` reads it too): a
resume reuses only the chunks that match their checksum, and names and recomputes the others
(damaged, unreadable, or without a checksum because the writer stopped in between).
A resume also checks that a chunk's rows are its own: its samples, each flown by every
controller in order (and, in a league, its cell). ``assemble`` concatenates the chunks in order
into ``DIR/metrics.parquet`` (checksummed the same way): the same table whatever the chunking,
the workers or the backend. ``damaged_files`` lists every file of a finished folder that fails
its checksum, and ``foreign_files`` every one that is not this campaign's: another fingerprint,
chunks whose samples do not follow each other from 0 to the last, or a metrics.parquet that is
not the chunks' rows in order (``campaign summarize``).

pyarrow (the optional ``campaign`` extra) is imported inside the functions.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from flightctl.campaigns.columns import CONTRACTION_COLUMN, METRIC_COLUMNS, POINT_COLUMN
from flightctl.campaigns.manifest import CHUNK_DIR, METRICS_FILE
from flightctl.campaigns.plan import Plan
from flightctl.campaigns.sampling import GAIN_PREFIX, PARAM_COLUMNS
from flightctl.io import verify_checked, write_checked

FINGERPRINT_KEY = b"flightctl_campaign_fingerprint"
"""schema-metadata key of the spec's fingerprint"""


def chunk_path(out: Path, k: int) -> Path:
    return Path(out) / CHUNK_DIR / f"chunk-{k:05d}.parquet"


def _table(columns: dict, fingerprint: str):
    import pyarrow as pa

    fields = [pa.field("sample", pa.int64()), pa.field("controller", pa.string())]
    if POINT_COLUMN in columns:
        fields.append(pa.field(POINT_COLUMN, pa.float64()))
    fields += [pa.field(c, pa.float64()) for c in PARAM_COLUMNS]
    types = {"diverged": pa.bool_(), "reason": pa.string(), "steps": pa.int64()}
    fields += [pa.field(c, types.get(c, pa.float64())) for c in METRIC_COLUMNS]
    fields.append(pa.field(CONTRACTION_COLUMN, pa.float64()))
    # The gains each run flew with (every gain of every controller of the spec).
    fields += [pa.field(c, pa.float64()) for c in columns if c.startswith(GAIN_PREFIX)]
    # Columns of a caller's own (``compute_chunk``'s run_metrics: the league's), typed by pyarrow.
    named = {f.name for f in fields}
    fields += [pa.field(c, pa.array(columns[c]).type) for c in columns if c not in named]
    schema = pa.schema(fields, metadata={FINGERPRINT_KEY: fingerprint.encode()})
    return pa.table({f.name: pa.array(columns[f.name], type=f.type) for f in fields}, schema=schema)


def _parquet_bytes(table) -> bytes:
    import pyarrow as pa
    import pyarrow.parquet as pq

    sink = pa.BufferOutputStream()
    pq.write_table(table, sink)
    return sink.getvalue().to_pybytes()


def write_chunk(out: Path, k: int, columns: dict, fingerprint: str) -> Path:
    """Write chunk ``k`` atomically (readers see no file or the whole file), then its
    checksum."""
    path = chunk_path(out, k)
    write_checked(path, _parquet_bytes(_table(columns, fingerprint)))
    return path


def remove_partial(out: Path) -> None:
    """Delete the temporary files of chunk writes that were interrupted."""
    folder = Path(out) / CHUNK_DIR
    if folder.exists():
        for stale in folder.glob(".chunk-*.tmp"):
            stale.unlink(missing_ok=True)


def _relative(out: Path, path: Path) -> str:
    return str(Path(path).relative_to(out)) if Path(path).is_relative_to(out) else str(path)


def _rows(samples: range, controllers, points=(1.0,)) -> tuple[list, list, list]:
    """The (sample, controller, point) columns of a chunk of ``samples``: sample-major, each
    sample flown by every controller in order, each at every point in order."""
    controllers, points = list(controllers), [float(p) for p in points]
    return (
        [i for i in samples for _ in controllers for _ in points],
        [c for _ in samples for c in controllers for _ in points],
        [p for _ in samples for _ in controllers for p in points],
    )


def _span(samples: list) -> str:
    return f"{min(samples)}..{max(samples)}" if samples else "none"


def _read_keys(path: Path, cell: bool = False):
    """(fingerprint, sample column, controller column, cell column or None, point column or
    None) of a Parquet file of a campaign; pyarrow's exceptions for a file that does not
    read."""
    import pyarrow.parquet as pq

    schema = pq.read_schema(path)
    meta = schema.metadata or {}
    pointed = POINT_COLUMN in schema.names
    cols = ["sample", "controller", *(["cell"] if cell else []), *([POINT_COLUMN] * pointed)]
    table = pq.read_table(path, columns=cols)
    return (
        meta.get(FINGERPRINT_KEY, b"").decode("utf-8", "replace"),
        table.column("sample").to_pylist(),
        table.column("controller").to_pylist(),
        table.column("cell").to_pylist() if cell else None,
        table.column(POINT_COLUMN).to_pylist() if pointed else None,
    )


def finished_chunks(out: Path, plan: Plan, notice: Callable[[str], None] | None = None) -> set[int]:
    """Indices of the chunk files that are complete, intact and belong to this plan.

    A chunk that fails its checksum, has none, cannot be read, or whose rows are not its own
    (its samples, each flown by every controller of the plan in order; in a league, of its
    cell) is left out (to be recomputed) and named to ``notice``. A chunk of another campaign
    (another fingerprint, intact) is a ``ValueError``: the folder is not this campaign's.
    """
    out = Path(out)
    cells = getattr(plan, "chunk_cells", None)  # a league's plan: each chunk has its cell
    done = set()
    for k, (start, stop) in enumerate(plan.chunks):
        path = chunk_path(out, k)
        if not path.exists():
            continue
        why = verify_checked(path)
        if why is None:
            try:
                keys = _read_keys(path, cells is not None)
                fingerprint, samples, controllers, cell, points = keys
            except Exception as exc:  # pyarrow raises several types
                why = f"unreadable ({type(exc).__name__})"
        if why is None and fingerprint != plan.fingerprint:
            raise ValueError(
                f"{path} belongs to another campaign (another spec or code); resume it with "
                "the spec and code it was made with, or use a fresh output folder"
            )
        if why is None:
            want_samples, want_controllers, want_points = _rows(
                range(start, stop), plan.configs, plan.points
            )
            if len(samples) != len(want_samples):
                why = f"{len(samples)} rows instead of {len(want_samples)}"
            elif samples != want_samples:
                why = f"its samples are {_span(samples)}, not chunk {k}'s {start}..{stop - 1}"
            elif controllers != want_controllers:
                why = f"its controllers are not {', '.join(plan.configs)} in order"
            elif points is None or points != want_points:
                why = f"its front points are not {', '.join(f'{p:g}' for p in plan.points)}"
            elif cell is not None and set(cell) != {cells[k]}:
                why = f"its rows are not of cell {cells[k]}"
        if why is not None:
            if notice:
                notice(f"{_relative(out, path)}: {why}; recomputing it")
            continue
        done.add(k)
    return done


def foreign_files(
    out: Path, chunks: int, runs: int, controllers: list[str], fingerprint: str
) -> list[str]:
    """Every file of finished campaign folder ``out`` that is not this campaign's, as ``"name:
    why"`` (empty: all are): a chunk or metrics.parquet of another fingerprint, chunks
    ``0 .. chunks - 1`` whose samples do not follow each other from 0 to ``runs - 1`` (each
    flown by every one of ``controllers`` in order), a metrics.parquet that is not the chunks'
    rows in order. Checksums are ``damaged_files``' part: call it first."""
    out = Path(out)
    bad: list[str] = []
    rows_s: list[int] = []
    rows_c: list[str] = []
    following = 0
    for k in range(chunks):
        path = chunk_path(out, k)
        name = _relative(out, path)
        try:
            fp, samples, ctrls, _, _ = _read_keys(path)
        except Exception as exc:  # pyarrow raises several types
            bad.append(f"{name}: unreadable ({type(exc).__name__})")
            continue
        if fp != fingerprint:
            bad.append(f"{name}: belongs to another campaign (fingerprint {fp or 'none'}, not "
                       f"this campaign's {fingerprint})")  # fmt: skip
            continue
        n = len(samples) // max(len(controllers), 1)
        want_s, want_c, _ = _rows(range(following, following + n), controllers)
        if n < 1 or (samples, ctrls) != (want_s, want_c):
            bad.append(
                f"{name}: its samples ({_span(samples)}) are not chunk {k}'s (the {n} samples "
                f"from {following}, each flown by {', '.join(controllers)})"
            )
            following = max(samples) + 1 if samples else following
            continue
        following += n
        rows_s += samples
        rows_c += ctrls
    if not bad and following != runs:
        bad.append(f"{CHUNK_DIR}: the chunks hold {following} samples, the campaign {runs}")
    path = out / METRICS_FILE
    try:
        fp, samples, ctrls, _, _ = _read_keys(path)
    except Exception as exc:  # pyarrow raises several types
        bad.append(f"{METRICS_FILE}: unreadable ({type(exc).__name__})")
        return bad
    if fp != fingerprint:
        bad.append(f"{METRICS_FILE}: belongs to another campaign (fingerprint {fp or 'none'}, "
                   f"not this campaign's {fingerprint})")  # fmt: skip
    elif not bad and (samples, ctrls) != (rows_s, rows_c):
        bad.append(f"{METRICS_FILE}: its rows are not the chunks' rows in order")
    return bad


def damaged_files(out: Path, chunks: int | None) -> list[str]:
    """Every campaign file of folder ``out`` that fails its checksum, as ``"name: why"``
    (empty: all intact): the chunks ``0 .. chunks - 1`` (every chunk file present when
    ``chunks`` is None) and metrics.parquet."""
    out = Path(out)
    if chunks is None:
        paths = sorted((out / CHUNK_DIR).glob("chunk-*.parquet"))
    else:
        paths = [chunk_path(out, k) for k in range(chunks)]
    paths.append(out / METRICS_FILE)
    bad = []
    for path in paths:
        why = verify_checked(path)
        if why is not None:
            bad.append(f"{_relative(out, path)}: {why}")
    return bad


def assemble(out: Path, plan: Plan):
    """metrics.parquet from the chunk files, in chunk order (a pandas DataFrame)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    tables = [pq.read_table(chunk_path(out, k)) for k in range(len(plan.chunks))]
    table = pa.concat_tables(tables)
    table = table.replace_schema_metadata({FINGERPRINT_KEY: plan.fingerprint.encode()})
    write_checked(Path(out) / METRICS_FILE, _parquet_bytes(table))
    return table.to_pandas()


__all__ = [
    "FINGERPRINT_KEY",
    "assemble",
    "chunk_path",
    "damaged_files",
    "finished_chunks",
    "foreign_files",
    "remove_partial",
    "write_chunk",
]
