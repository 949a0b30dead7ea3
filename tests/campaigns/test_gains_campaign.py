"""Gains in campaigns: fixed or sampled from [gains], recorded per run, one compilation."""

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from flightctl.campaigns.runner import run_campaign
from flightctl.campaigns.spec import from_text
from flightctl.control.registry import make, register, unregister
from flightctl.metrics.tracking import summary
from flightctl.sim import compile as compile_mod
from flightctl.sim import simulate as simulate_mod
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.simulate import simulate

K2_SWEEP = """\
[campaign]
name = "k2-sweep"
runs = 20
seed = 3
controllers = ["backstepping"]
chunk_runs = 10

[scenario]
duration_s = 2.0

[gains]
k1 = 3.5
k2 = { distribution = "uniform", low = 5.0, high = 40.0 }
"""


@pytest.fixture
def count_builds(tmp_path, monkeypatch):
    monkeypatch.setenv("FLIGHTCTL_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(simulate_mod, "_RUNS", {})
    monkeypatch.setattr(compile_mod, "_LOADED", {})
    builds = []
    real = compile_mod._build
    monkeypatch.setattr(compile_mod, "_build", lambda *a, **k: builds.append(a[1]) or real(*a, **k))
    return builds


def test_a_k2_sweep_compiles_once_and_records_the_gains(tmp_path, count_builds):
    if compile_mod.c_compiler() is None:
        pytest.skip("no C compiler")
    spec = from_text(K2_SWEEP, "sweep.toml")
    run_campaign(spec, tmp_path / "out", workers=2)
    assert len(count_builds) == 1, count_builds
    df = pd.read_parquet(tmp_path / "out" / "metrics.parquet")
    assert len(df) == 20 and df["gain_k2"].nunique() == 20
    assert df["gain_k2"].between(5.0, 40.0).all() and (df["gain_k1"] == 3.5).all()
    # Each row is the run of a config built with that row's gains.
    row = df.iloc[7]
    cfg = ClosedLoopConfig(controller=make("backstepping", gains={"k1": 3.5, "k2": row["gain_k2"]}))
    want = summary(simulate(cfg, duration_s=2.0))
    assert row["max_abs_error_phi_deg"] == pytest.approx(
        want["max_abs_error_deg"]["phi"], rel=1e-12
    )
    # The spec written back names the gains.
    assert "k2" in (tmp_path / "out" / "spec.toml").read_text()


@pytest.mark.parametrize(
    "gains, message",
    [
        ("k9 = 1.0", "gains.k9"),
        ("k2 = -1.0", "gains.k2"),
        ('k2 = { distribution = "uniform", low = -1.0, high = 2.0 }', "gains.k2"),
        ("gamma_w = 10.0", "gains.gamma_w"),  # no controller of the spec has it
        ('k2 = "x"', "gains.k2"),
    ],
)
def test_bad_gains_in_a_spec_name_the_key(gains, message):
    text = K2_SWEEP.split("[gains]")[0] + "[gains]\n" + gains + "\n"
    with pytest.raises(ValueError, match=message.replace(".", r"\.")):
        from_text(text, "bad.toml")


def test_a_controller_written_in_a_test_flies_a_campaign(tmp_path):
    from tests.control.test_interface import RatePD

    register(RatePD)
    try:
        text = K2_SWEEP.replace('["backstepping"]', f'["backstepping", "{RatePD.name}"]')
        text = text.replace("runs = 20", "runs = 4").split("[gains]")[0]
        text += '[gains]\nk_rate = { distribution = "uniform", low = 4.0, high = 8.0 }\n'
        res = run_campaign(from_text(text, "pd.toml"), tmp_path / "out", workers=1)
        df = pd.read_parquet(tmp_path / "out" / "metrics.parquet")
        pd_rows = df[df["controller"] == RatePD.name]
        assert len(pd_rows) == 4 and not pd_rows["diverged"].any()
        assert pd_rows["gain_k_rate"].between(4.0, 8.0).all()
        # backstepping has no k_rate: its rows say so with NaN
        assert df[df["controller"] == "backstepping"]["gain_k_rate"].isna().all()
        assert json.loads((tmp_path / "out" / "summary.json").read_text())
        assert res.runs == 4 and set(res.controllers) == {"backstepping", RatePD.name}
    finally:
        unregister(RatePD.name)


def test_the_table1_campaign_repeats_main_at_65350ae(tmp_path):
    """No result moves: 200 samples of examples/campaign_table1.toml equal the recorded ones."""
    root = Path(__file__).parents[2]
    base = json.loads((root / "tests/regression/baseline_65350ae.json").read_text())
    rec = base["campaign_table1_200"]
    text = (root / "examples/campaign_table1.toml").read_text().replace("runs = 1000", "runs = 200")
    run_campaign(from_text(text, "t1.toml"), tmp_path / "out", workers=2)
    df = pd.read_parquet(tmp_path / "out" / "metrics.parquet")
    assert len(df) == rec["rows"] and df["controller"].tolist() == rec["controller"]
    for col, values in rec["columns"].items():
        got, want = df[col].astype(float).to_numpy(), np.array(values, dtype=float)
        err = np.nanmax(np.abs(got - want) / np.maximum(1.0, np.abs(want)), initial=0.0)
        assert err <= 1e-9 and np.array_equal(np.isnan(got), np.isnan(want)), (col, err)
