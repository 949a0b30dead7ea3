"""A league with a [sensors] table: every cell flies on the same sensors, a sample's noise and
levels are the same in every cell and for every controller, a cell is the campaign with those
sensors, and a resumed league equals an uninterrupted one. The default league has actuators and
sensors on at league.md's levels."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pandas as pd
import pytest

from flightctl.campaigns import batch as campaign_batch
from flightctl.campaigns import plan as campaign_plan
from flightctl.campaigns.columns import LYAPUNOV_COLUMNS, METRIC_COLUMNS
from flightctl.campaigns.sampling import PARAM_COLUMNS
from flightctl.campaigns.spec import from_text as campaign_from_text
from flightctl.cli import main
from flightctl.league import plan as league_plan
from flightctl.league.runner import MANIFEST, run_league
from flightctl.league.spec import example_spec, from_text
from flightctl.sim.sensors import Sensors
from tests.league.test_league import SMALL, UNCERTAINTY

pytest.importorskip("pyarrow")

SENSORS = """
[sensors]
delay_steps = 1
filtered = true
tau_s = { distribution = "uniform", low = 0.01, high = 0.03 }
noise_rates_dps_rthz = { distribution = "uniform", low = 0.0035, high = 0.021 }
bias_rates_dps = { distribution = "normal", std = 0.05 }
noise_air_angles_deg_rthz = 0.0106
"""

SENSED = SMALL + SENSORS
"""the league tests' small league (2 x 2 x 2 x 5, 2-s flights) with sensors"""


def _metrics(out) -> pd.DataFrame:
    return pd.read_parquet(Path(out) / "metrics.parquet")


def _results(out) -> dict:
    return json.loads((Path(out) / "league.json").read_text())


@pytest.fixture(scope="module")
def sensed(tmp_path_factory):
    spec = from_text(SENSED, "sensed.toml")
    out = tmp_path_factory.mktemp("league-sensors") / "ref"
    run_league(spec, out, workers=1, figures=False)
    return spec, out, _metrics(out)


def test_every_cell_flies_the_sensors(sensed):
    spec, _, df = sensed
    plan = league_plan.prepare(spec)
    structure = Sensors(delay_steps=1, filtered=True)
    assert all(cfg.sensors == structure for cfg in plan.configs.values())
    for cell in plan.cells:
        assert all(cfg.sensors == structure for cfg in cell.plan.configs.values())
    assert len(df) == 2 * 2 * 2 * 5
    # common random numbers: one noise seed and one set of levels per sample, in every cell
    # and for every controller
    for col in ("sensor_noise_seed", "sensor_tau_s", "sensor_noise_rates_dps_rthz"):
        assert df.groupby("sample")[col].nunique().eq(1).all(), col
    assert df.drop_duplicates("sample")["sensor_noise_seed"].nunique() == 5
    assert (df["sensor_noise_air_angles_deg_rthz"] == 0.0106).all()


def test_a_cell_is_the_campaign_with_those_sensors(sensed):
    """The paper at its own condition (500 ft/s, 10,000 ft): the league's cell has the numbers
    of a campaign of the same seed, uncertainty, plant and sensors."""
    df = sensed[2]
    camp = campaign_from_text(
        """
[campaign]
runs = 5
seed = 11
controllers = ["backstepping", "indi"]
chunk_runs = 5
[scenario]
source = "paper"
duration_s = 2.0
[plant]
actuators = true
"""
        + UNCERTAINTY
        + SENSORS,
        "camp.toml",
    )
    plan = campaign_plan.prepare(camp)
    cdf = pd.DataFrame(campaign_batch.compute_chunk(plan, 0, 1, campaign_batch.BatchCache()))
    cell = df[(df["scenario"] == "paper") & (df["condition"] == "V500-h10000-cg0.35")]
    sensor_cols = [c for c in cdf if c.startswith("sensor_")]
    assert len(sensor_cols) == 12
    same = [c for c in (*PARAM_COLUMNS, *METRIC_COLUMNS) if c not in LYAPUNOV_COLUMNS]
    cols = ["sample", "controller", *same, *sensor_cols]
    pd.testing.assert_frame_equal(
        cell[cols].reset_index(drop=True), cdf[cols].reset_index(drop=True), check_dtype=False
    )


def test_the_sensors_change_the_numbers(sensed):
    """The same league without sensors: other tracking errors in every cell (a league that
    dropped its [sensors] table would pass the tests above on its own)."""
    _, _, df = sensed
    plain = from_text(SMALL.replace("samples = 5", "samples = 2"), "plain.toml")
    out = Path(sensed[1]).parent / "plain"
    run_league(plain, out, workers=1, figures=False)
    off = _metrics(out)
    on = df[df["sample"] < 2].reset_index(drop=True)
    assert list(on["controller"]) == list(off["controller"])
    assert (on["rms_error_alpha_deg"] != off["rms_error_alpha_deg"]).all()


def test_resumed_league_with_sensors_equals_uninterrupted(sensed, tmp_path):
    spec, ref_out, df = sensed
    out = tmp_path / "resumed"

    def stop(k):
        if k == 6:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_league(spec, out, on_chunk=stop, figures=False)
    assert json.loads((out / MANIFEST).read_text())["status"] == "interrupted"
    res = run_league(spec, out, resume=True, workers=2, figures=False)
    assert res.chunks_reused == 7 and res.chunks_computed == 5
    pd.testing.assert_frame_equal(_metrics(out), df)
    assert _results(out) == _results(ref_out)


def test_a_league_with_other_sensors_is_not_resumed(sensed, tmp_path, capsys):
    spec, ref_out, _ = sensed
    other = from_text(SENSED.replace("delay_steps = 1", "delay_steps = 2"), "other.toml")
    assert other.fingerprint() != spec.fingerprint()
    assert from_text(spec.to_toml(), "again.toml") == spec
    path = tmp_path / "other.toml"
    path.write_text(other.to_toml())
    before = (ref_out / "metrics.parquet").read_bytes()
    assert main(["league", "--spec", str(path), "--out", str(ref_out), "--resume"]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert (ref_out / "metrics.parquet").read_bytes() == before


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ("delay_steps = -1", "sensors.delay_steps must be an int in [0, 200]; got -1."),
        ("noise_rates_dps_rthz = 20.0", "sensors.noise_rates_dps_rthz must be a number in [0, 1]"),
        ("std_rates_dps = 0.1", "sensors.std_rates_dps must be given as sensors.noise_rates_dps"),
        ("tau_s = 0.02", "sensors.filtered must be true when sensors.tau_s is given"),
        ("noise = 1", "sensors must be a table with only the keys"),
    ],
)
def test_bad_sensors_of_a_league_exit_2(tmp_path, capsys, table, message):
    spec = tmp_path / "bad.toml"
    spec.write_text(SMALL + "\n[sensors]\n" + table + "\n")
    out = tmp_path / "out"
    assert main(["league", "--spec", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert not out.exists()


def test_the_default_league_has_actuators_and_sensors_on():
    spec = from_text(example_spec(), "default.toml")
    t = spec.template
    assert t.actuators and t.sensors is not None
    assert t.sensors.structure() == Sensors(delay_steps=2, filtered=True)
    assert t.sensors.level("tau_s").value == 0.01
    # league.md's one-sigma levels of a 5-ms sample (deg, deg/s, ft/s), as noise densities
    lv = dict(t.sensors.levels)
    root = math.sqrt(0.005)

    def sigma(key):
        return lv[key].value / root

    assert sigma("noise_rates_dps_rthz") == pytest.approx(0.1, rel=1e-15)
    assert lv["bias_rates_dps"].kind == "normal" and lv["bias_rates_dps"].std == 0.05
    assert sigma("noise_attitude_deg_rthz") == pytest.approx(0.05, rel=1e-15)
    low, high = lv["noise_air_angles_deg_rthz"].support()
    assert (low / root, high / root) == pytest.approx((0.1, 0.2), rel=1e-15)
    assert sigma("noise_airspeed_fps_rthz") == pytest.approx(1.0, rel=1e-15)
    assert sigma("noise_surfaces_deg_rthz") == pytest.approx(0.05, rel=1e-15)
    assert all(cfg.sensors is not None for cfg in spec.configs().values())
    assert math.isclose(spec.configs()["indi"].dt_s * 2, 0.01)  # 10 ms of delay
