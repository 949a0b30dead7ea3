"""The runner: identical numbers whatever the workers, chunking or backend; resume; refusals."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from flightctl.campaigns import batch, plan, runner
from flightctl.campaigns.sampling import draw
from flightctl.campaigns.spec import from_text
from flightctl.control.backstepping import Backstepping
from flightctl.control.registry import register, unregister

pytest.importorskip("pyarrow")


def _run(spec, out, **kw):
    kw.setdefault("figures", False)
    return runner.run_campaign(spec, out, **kw)


def _metrics(out) -> pd.DataFrame:
    return pd.read_parquet(Path(out) / "metrics.parquet")


@pytest.fixture(scope="module")
def ref(tmp_path_factory):
    from tests.campaigns.conftest import SMALL_SPEC

    spec = from_text(SMALL_SPEC, "small.toml")
    out = tmp_path_factory.mktemp("ref") / "camp"
    res = _run(spec, out, workers=1)
    return spec, out, res, _metrics(out)


def test_table_shape(ref):
    spec, out, res, df = ref
    assert len(df) == spec.runs * len(spec.controllers)
    assert list(df["sample"]) == [i for i in range(spec.runs) for _ in spec.controllers]
    assert list(df["controller"][:2]) == list(spec.controllers)
    assert not df.duplicated(["sample", "controller"]).any()
    for name in ("spec.toml", "versions.json", "summary.json", "summary.md", "campaign.json"):
        assert (out / name).exists(), name
    assert len(list((out / "chunks").glob("chunk-*.parquet"))) == 3
    assert res.chunks_computed == 3
    assert not (out / "figures").exists()  # figures are the report layer's, on request


def test_batch_cache_builds_each_function_once(ref):
    spec = ref[0]
    p = plan.prepare(spec)
    cache = batch.BatchCache()
    cfg, steps = p.configs["adaptive"], p.setups["adaptive"].steps
    first = cache.get(cfg, steps, 3, 1)
    assert cache.get(cfg, steps, 3, 1) is first and len(cache) == 1
    batch.warm(p, 1, cache)
    sizes = {stop - start for start, stop in p.chunks}
    assert len(cache) == len(p.configs) * len(sizes)


def test_two_workers_and_other_chunking_identical(ref, tmp_path):
    spec, _, _, df = ref
    _run(replace(spec, chunk_runs=5), tmp_path / "w2", workers=2)
    pd.testing.assert_frame_equal(_metrics(tmp_path / "w2"), df)


def test_dask_local_cluster_identical(ref, tmp_path):
    pytest.importorskip("dask.distributed")
    spec, _, _, df = ref
    _run(spec, tmp_path / "dask", backend="dask", dask_local=2, dask_processes=False)
    pd.testing.assert_frame_equal(_metrics(tmp_path / "dask"), df)


def test_a_row_equals_a_direct_simulation(ref):
    """Batched, sliced, mapped: the same numbers as one plain ``execute`` of the run."""
    from flightctl.metrics.tracking import summary
    from flightctl.sim.simulate import execute, to_trajectory

    spec, _, _, df = ref
    p = plan.prepare(spec)
    cols = draw(spec, [5], p.nominal_plant)
    for c in spec.controllers:
        _, _, _, per = batch.run_inputs(p, c, cols)
        z0, cmds, params = per[0]
        setup = replace(p.setups[c], z0=z0, commands=cmds, params=params)
        zs, outs, _ = execute(p.configs[c], setup)
        s = summary(to_trajectory(p.configs[c], setup, zs, outs))
        row = df[(df["sample"] == 5) & (df["controller"] == c)].iloc[0]
        for ch in ("alpha", "beta", "phi"):
            assert row[f"max_abs_error_{ch}_deg"] == s["max_abs_error_deg"][ch], (c, ch)
            assert row[f"rms_error_{ch}_deg"] == s["rms_error_deg"][ch], (c, ch)
        assert row["max_abs_deflection_rudder_deg"] == s["max_abs_deflection_deg"]["rudder"]
        assert bool(row["diverged"]) == s["diverged"]
        assert row["factor_Cm"] == params.moment_factors[5]


def test_resume_after_interruption_identical(ref, tmp_path):
    spec, _, _, df = ref
    out = tmp_path / "int"

    def stop(k):
        if k == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        _run(spec, out, on_chunk=stop)
    assert sorted(p.name for p in (out / "chunks").glob("chunk-*.parquet")) == [
        "chunk-00000.parquet",
        "chunk-00001.parquet",
    ]
    assert not (out / "metrics.parquet").exists()
    before = (out / "chunks" / "chunk-00000.parquet").stat().st_mtime_ns
    res = _run(spec, out, resume=True)
    assert (res.chunks_computed, res.chunks_reused) == (1, 2)
    assert (out / "chunks" / "chunk-00000.parquet").stat().st_mtime_ns == before
    pd.testing.assert_frame_equal(_metrics(out), df)


def test_resume_recomputes_a_deleted_chunk(ref, tmp_path):
    spec, _, _, df = ref
    out = tmp_path / "del"
    _run(spec, out)
    (out / "chunks" / "chunk-00001.parquet").unlink()
    (out / "chunks" / ".chunk-00002.parquet.junk.tmp").write_bytes(b"half")
    res = _run(spec, out, resume=True)
    assert res.chunks_computed == 1
    assert not list((out / "chunks").glob(".*.tmp"))
    pd.testing.assert_frame_equal(_metrics(out), df)


def _snapshot(folder: Path) -> dict:
    return {p.relative_to(folder): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_resume_with_a_different_spec_refused(ref):
    spec, out, _, _ = ref
    before = _snapshot(out)
    with pytest.raises(ValueError, match="different spec.*campaign.seed"):
        _run(replace(spec, seed=99), out, resume=True)
    with pytest.raises(ValueError, match="different spec.*campaign.runs"):
        _run(spec.with_runs(9), out, resume=True)
    assert _snapshot(out) == before


def test_existing_campaign_not_overwritten(ref):
    spec, out, _, _ = ref
    before = _snapshot(out)
    with pytest.raises(ValueError, match="already holds a campaign"):
        _run(spec, out)
    assert _snapshot(out) == before


def test_resume_on_empty_folder_refused(ref, tmp_path):
    spec = ref[0]
    with pytest.raises(ValueError, match="no campaign to resume"):
        _run(spec, tmp_path, resume=True)
    assert not any(tmp_path.iterdir())


@pytest.mark.parametrize(
    "old, new, message",
    [
        ("duration_s = 2.0\n", "[uncertainty.alpha_step_scale]\n", "alpha_step_scale.*envelope"),
        ("low = 0.5, high = 1.2", "low = 0.5, high = 2.0", "phi_step_scale.*90 deg"),
    ],
)
def test_command_outside_envelope_refused_before_writing(tmp_path, old, new, message):
    from tests.campaigns.conftest import SMALL_SPEC

    text = SMALL_SPEC.replace(old, "" if new.startswith("[") else new)
    if new.startswith("["):  # the whole 20 s paper scenario: alpha steps to -2 deg at 10 s
        text = text.replace(
            "[uncertainty]\n",
            "[uncertainty]\nalpha_step_scale = "
            '{ distribution = "uniform", low = 1.0, high = 3.0 }\n',
        )
    with pytest.raises(ValueError, match=message):
        _run(from_text(text), tmp_path / "x")
    assert not (tmp_path / "x").exists()


def test_wilson_and_quantiles_against_direct_computation(ref):
    from flightctl.campaigns.results import compute_summary

    _, _, _, df = ref
    # Make some runs count as diverged so the interval is not trivial.
    df = df.copy()
    df.loc[[0, 3, 5], "diverged"] = True
    s = compute_summary(df)
    z = 1.959963984540054
    for c, group in df.groupby("controller", sort=False):
        n, k = len(group), int(group["diverged"].sum())
        p = k / n
        lo = (p + z * z / (2 * n) - z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))) / (
            1 + z * z / n
        )
        hi = (p + z * z / (2 * n) + z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))) / (
            1 + z * z / n
        )
        got = s["controllers"][c]
        assert (got["runs"], got["diverged"]) == (n, k)
        assert got["divergence_rate"] == pytest.approx(p, abs=0, rel=1e-15)
        assert got["divergence_rate_wilson95"][0] == pytest.approx(
            max(lo, 0.0), rel=1e-12, abs=1e-15
        )
        assert got["divergence_rate_wilson95"][1] == pytest.approx(hi, rel=1e-12)
        good = group[~group["diverged"]]
        for m in ("max_abs_error_alpha_deg", "max_abs_deflection_aileron_deg"):
            v = np.sort(good[m].to_numpy())
            assert got["metrics"][m]["median"] == pytest.approx(float(np.median(v)), rel=1e-14)
            # 95th percentile, linear interpolation between order statistics (by hand).
            h = (len(v) - 1) * 0.95
            q = v[int(math.floor(h))] + (h - math.floor(h)) * (
                v[min(int(math.floor(h)) + 1, len(v) - 1)] - v[int(math.floor(h))]
            )
            assert got["metrics"][m]["p95"] == pytest.approx(q, rel=1e-12)


def test_wilson_known_values():
    from flightctl.campaigns.stats import wilson_interval

    # k = 0: upper bound z^2 / (n + z^2).
    z = 1.959963984540054
    lo, hi = wilson_interval(0, 10)
    assert lo == pytest.approx(0.0, abs=1e-15)
    assert hi == pytest.approx(z * z / (10 + z * z), rel=1e-12)
    lo, hi = wilson_interval(10, 10)
    assert hi == pytest.approx(1.0, rel=1e-15)
    assert lo == pytest.approx(10 / (10 + z * z), rel=1e-12)


def test_paired_statistics_use_only_samples_every_controller_completed(ref):
    from flightctl.campaigns.results import compute_summary

    _, _, _, df = ref
    df = df.copy()
    ctrls = list(dict.fromkeys(df["controller"]))
    # One controller "diverges" on one sample: that sample leaves the paired set for all.
    first = df.index[df["controller"] == ctrls[0]][0]
    dropped = int(df.loc[first, "sample"])
    df.loc[first, "diverged"] = True
    paired = compute_summary(df)["paired"]
    samples = sorted(set(df["sample"]) - {dropped})
    assert paired["samples_all_completed"] == len(samples)
    m = "max_abs_error_phi_deg"
    by = {
        c: df[(df["controller"] == c) & df["sample"].isin(samples)].set_index("sample")[m]
        for c in ctrls
    }
    for c in ctrls:
        assert paired["median"][m][c] == pytest.approx(float(np.median(by[c].to_numpy())))
    if len(ctrls) == 2:
        a, b = ctrls
        lower = sum(by[a][s] < by[b][s] for s in samples) / len(samples)
        assert paired["fraction_lower"][f"{a} < {b}"][m] == pytest.approx(lower)


def test_resume_after_a_code_change_refused(ref, monkeypatch):
    """Chunks made by other flightctl code (or other numerical libraries) are never mixed in."""
    import flightctl.sim.compile as compile_mod

    spec, out, _, _ = ref
    before = _snapshot(out)
    monkeypatch.setattr(compile_mod, "source_digest", lambda: "another-version")
    with pytest.raises(ValueError):
        _run(spec, out, resume=True)
    assert _snapshot(out) == before


NOMINAL_SPEC = """\
[campaign]
name = "nominal"
runs = 2
seed = 3
controllers = ["backstepping", "adaptive"]
chunk_runs = 2

[scenario]
source = "paper"
duration_s = 2.0

[plant]
aero = "morelli"
"""


def test_campaign_without_uncertainty_equals_plain_simulate(tmp_path):
    """Independent of the campaign's own input construction: with nothing sampled, every row
    must be the summary of ``flightctl.simulate`` on the same scenario."""
    from flightctl.metrics.tracking import summary
    from flightctl.sim.closed_loop import ClosedLoopConfig
    from flightctl.sim.simulate import simulate

    spec = from_text(NOMINAL_SPEC, "nominal.toml")
    _run(spec, tmp_path / "c")
    df = _metrics(tmp_path / "c")
    for c in spec.controllers:
        s = summary(simulate(ClosedLoopConfig(controller=c), duration_s=2.0))
        rows = df[df["controller"] == c]
        assert len(rows) == 2
        for ch in ("alpha", "beta", "phi"):
            assert (rows[f"max_abs_error_{ch}_deg"] == s["max_abs_error_deg"][ch]).all(), (c, ch)
        for surf in ("elevator", "aileron", "rudder"):
            assert (
                rows[f"max_abs_deflection_{surf}_deg"] == s["max_abs_deflection_deg"][surf]
            ).all(), (c, surf)


@dataclass(frozen=True)
class _UserLaw(Backstepping):
    """A controller of the user's: backstepping as flightctl has it."""

    name = "test-campaign-user-law"

    def law(self, ctx, state, gains):
        return super().law(ctx, state, gains)


@dataclass(frozen=True)
class _UserLawEdited(Backstepping):
    """The same controller after its author edited the law (surface commands scaled)."""

    name = "test-campaign-user-law"

    def law(self, ctx, state, gains):
        out = super().law(ctx, state, gains)
        return replace(out, u=0.9 * out.u)


def test_resume_after_an_edit_of_the_users_law_refused(tmp_path):
    """flightctl's source digest does not cover a user's law: its step's graph joins the
    fingerprint, so a resume after the law was edited (a notebook cell run again with
    ``register(replace=True)``) is refused, and a resume with the law unchanged is not."""
    from flightctl.sim import simulate as simulate_mod

    text = NOMINAL_SPEC.replace('["backstepping", "adaptive"]', f'["{_UserLaw.name}"]')
    register(_UserLaw, replace=True)
    try:
        spec = from_text(text, "user.toml")
        out = tmp_path / "camp"
        _run(spec, out, workers=1)
        info = spec.build_info()
        assert set(info["user_code"]) == {_UserLaw.name}
        simulate_mod._user_code_digest.cache_clear()  # the digest of a graph built again
        _run(spec, out, resume=True)
        before = _snapshot(out)
        register(_UserLawEdited, replace=True)
        assert spec.build_info()["user_code"] != info["user_code"]
        with pytest.raises(ValueError, match="cannot resume.*user_code"):
            _run(spec, out, resume=True)
        assert _snapshot(out) == before
    finally:
        unregister(_UserLaw.name)


def test_flightctls_own_laws_add_no_user_code(ref):
    assert "user_code" not in ref[0].build_info()
