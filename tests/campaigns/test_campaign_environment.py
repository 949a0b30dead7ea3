"""Campaigns with [wind], [turbulence], [gusts.NAME] and [failures.NAME]: every drawn number a
column, a row is ``simulate`` with the row's numbers and turbulence seed, and chunking, worker
count and backend change no number."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from flightctl.campaigns import runner
from flightctl.campaigns.columns import LYAPUNOV_COLUMNS, METRIC_COLUMNS, metric_row
from flightctl.campaigns.environment_spec import TURBULENCE_SEED_COLUMN
from flightctl.campaigns.sampling import draw, turbulence_seed, varying_columns
from flightctl.campaigns.spec import from_text
from flightctl.cli import main
from flightctl.metrics.tracking import summary
from flightctl.model.actuators import Actuators
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.environment import environment, with_environment
from flightctl.sim.scenario import scenario
from flightctl.sim.simulate import simulate

BASE = """
[campaign]
name = "air"
runs = 4
seed = 13
controllers = ["backstepping"]
chunk_runs = 2

[scenario]
source = "paper"
duration_s = 2.0

[plant]
actuators = true
"""

TABLES = """
[wind]
speed_fps = { distribution = "uniform", low = 0.0, high = 60.0 }
from_deg = 250.0
shear = "linear"
shear_fps_per_kft = { distribution = "normal", std = 2.0 }
reference_altitude_ft = 10000.0

[turbulence]
level = "moderate"
scale = { distribution = "uniform", low = 0.5, high = 1.5 }

[gusts.up]
axis = "w"
amplitude_fps = -15.0
length_ft = 300.0
start_s = 0.5
shape = "pulse"

[failures.stab]
surface = "elevator"
kind = "loss"
time_s = { distribution = "uniform", low = 0.5, high = 1.5 }
loss_rel = 0.5

[failures.gyro]
sensor = "q"
kind = "bias"
time_s = 1.0
bias_dps = { distribution = "normal", std = 0.5 }
"""
SAME = [c for c in METRIC_COLUMNS if c not in LYAPUNOV_COLUMNS]


def _metrics(out) -> pd.DataFrame:
    return pd.read_parquet(Path(out) / "metrics.parquet")


@pytest.fixture(scope="module")
def windy(tmp_path_factory):
    spec = from_text(BASE + TABLES, "air.toml")
    out = tmp_path_factory.mktemp("air") / "camp"
    runner.run_campaign(spec, out, workers=1, figures=False)
    return spec, out, _metrics(out)


def test_every_drawn_number_is_a_column(windy):
    spec, _, df = windy
    want = {
        "wind_speed_fps",
        "wind_from_deg",
        "wind_shear_fps_per_kft",
        "wind_reference_altitude_ft",
        "turbulence_scale",
        "gust_up_amplitude_fps",
        "gust_up_length_ft",
        "gust_up_start_s",
        "failure_stab_time_s",
        "failure_stab_loss_rel",
        "failure_gyro_time_s",
        "failure_gyro_bias_dps",
        TURBULENCE_SEED_COLUMN,
    }
    assert want <= set(df.columns)
    assert df[TURBULENCE_SEED_COLUMN].dtype == np.int64
    assert list(df[TURBULENCE_SEED_COLUMN]) == [turbulence_seed(13, i) for i in range(4)]
    assert df["wind_speed_fps"].between(0.0, 60.0).all() and df["wind_speed_fps"].nunique() == 4
    assert df["failure_stab_time_s"].between(0.5, 1.5).all()
    assert (df["wind_from_deg"] == 250.0).all() and (df["gust_up_amplitude_fps"] == -15.0).all()
    assert set(varying_columns(spec)) >= {
        "wind_speed_fps",
        "wind_shear_fps_per_kft",
        "turbulence_scale",
        "failure_stab_time_s",
        "failure_gyro_bias_dps",
        TURBULENCE_SEED_COLUMN,
    }
    # a number's draw does not move when another table joins the spec
    alone = draw(from_text(BASE + TABLES.split("[turbulence]")[0], "w.toml"), range(4), (1.0,) * 6)
    np.testing.assert_array_equal(alone["wind_speed_fps"], df["wind_speed_fps"])


def test_a_row_is_simulate_with_its_numbers_and_turbulence_seed(windy):
    spec, _, df = windy
    for _, row in df.iterrows():
        env = environment(spec.environment.map_values(lambda column, _, r=row: float(r[column])))
        cfg = with_environment(
            ClosedLoopConfig(controller=row["controller"], actuators=Actuators()), env
        )
        seed = int(row[TURBULENCE_SEED_COLUMN])
        traj = simulate(cfg, scenario("paper"), duration_s=2.0, turbulence_seed=seed)
        got = metric_row(summary(traj))
        for c in SAME:
            assert got[c] == row[c] or (got[c] != got[c] and row[c] != row[c]), (row["sample"], c)
    other = simulate(cfg, scenario("paper"), duration_s=2.0, turbulence_seed=seed + 1)
    assert metric_row(summary(other))["rms_error_alpha_deg"] != row["rms_error_alpha_deg"]


def test_chunking_workers_and_dask_change_no_number(windy, tmp_path):
    spec, _, df = windy
    runner.run_campaign(replace(spec, chunk_runs=4), tmp_path / "w2", workers=2, figures=False)
    pd.testing.assert_frame_equal(_metrics(tmp_path / "w2"), df)
    pytest.importorskip("dask.distributed")
    runner.run_campaign(
        spec, tmp_path / "dask", backend="dask", dask_local=1, dask_processes=False, figures=False
    )
    pd.testing.assert_frame_equal(_metrics(tmp_path / "dask"), df)


def test_the_tables_round_trip_and_change_the_fingerprint():
    spec = from_text(BASE + TABLES, "air.toml")
    assert from_text(spec.to_toml(), "again.toml") == spec
    calm = from_text(BASE, "calm.toml")
    assert spec.fingerprint() != calm.fingerprint()
    assert (
        from_text(BASE + TABLES.replace("-15.0", "-16.0"), "b.toml").fingerprint()
        != spec.fingerprint()
    )


def test_a_scenarios_own_turbulence_flies_in_a_campaign(tmp_path):
    spec = from_text(BASE.replace('source = "paper"', 'source = "moderate-turbulence"'), "t.toml")
    runner.run_campaign(replace(spec, runs=2), tmp_path / "t", figures=False)
    df = _metrics(tmp_path / "t")
    assert TURBULENCE_SEED_COLUMN in df and (df["turbulence_scale"] == 1.0).all()
    # the spec's own table replaces the scenario's
    calm = from_text(
        BASE.replace('source = "paper"', 'source = "moderate-turbulence"')
        + '[turbulence]\nlevel = "light"\nscale = 0.0\n',
        "c.toml",
    )
    runner.run_campaign(replace(calm, runs=2), tmp_path / "c", figures=False)
    assert (_metrics(tmp_path / "c")["turbulence_scale"] == 0.0).all()


@pytest.mark.parametrize(
    "extra, message",
    [
        (
            '[wind]\nspeed_fps = { distribution = "uniform", low = 0, high = 400 }\n',
            "wind.speed_fps must be a distribution with values in [0, 300]",
        ),
        (
            '[failures.f]\nsurface = "rudder"\nkind = "slow"\nrate_limit_rel = 0.5\n',
            "plant.actuators must be true: failures.f slows an actuator",
        ),
        ('[failures.f]\nsurface = "rudder"\nkind = "lost"\n', "failures.f.kind must be one of"),
        ('[gusts]\naxis = "w"\n', "gusts.axis must be a table"),
    ],
)
def test_bad_tables_exit_2_in_one_line(tmp_path, capsys, extra, message):
    doc = BASE.replace("actuators = true", "actuators = false") if "slow" in extra else BASE
    path = tmp_path / "bad.toml"
    path.write_text(doc + extra)
    assert main(["campaign", "check", str(path)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err


def test_failures_need_sampled_control(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(
        BASE + 'control_mode = "continuous"\n[failures.f]\nsurface = "rudder"\nkind = "loss"\n'
    )
    assert main(["campaign", "check", str(path)]) == 2
    assert 'plant.control_mode must be "sampled" with a [failures] table' in capsys.readouterr().err


ROUND = """
[campaign]
name = "air-round"
runs = 2
seed = 13
controllers = ["backstepping"]
chunk_runs = 2

[scenario]
source = "paper"
duration_s = 1.0

[plant]
plant = "round-earth"
actuators = true

[wind]
speed_fps = { distribution = "uniform", low = 0.0, high = 60.0 }
from_deg = { distribution = "uniform", low = 0.0, high = 360.0 }
shear = "linear"
shear_fps_per_kft = { distribution = "normal", std = 2.0 }
reference_altitude_ft = 10000.0

[turbulence]
level = "moderate"

[failures.stab]
surface = "elevator"
kind = "loss"
time_s = 0.5
loss_rel = 0.5
"""


def test_a_round_earth_row_is_simulate_with_its_numbers_and_turbulence_seed(tmp_path):
    """Over the round Earth each sample starts trimmed in its own wind: the campaign's row is
    still ``simulate`` of the row's numbers, which trims in that wind itself."""
    spec = from_text(ROUND, "round.toml")
    runner.run_campaign(spec, tmp_path / "camp", workers=1, figures=False)
    df = _metrics(tmp_path / "camp")
    assert df["wind_speed_fps"].nunique() == 2
    for _, row in df.iterrows():
        env = environment(spec.environment.map_values(lambda column, _, r=row: float(r[column])))
        cfg = with_environment(
            ClosedLoopConfig(controller="backstepping", actuators=Actuators(), plant="round-earth"),
            env,
        )
        seed = int(row[TURBULENCE_SEED_COLUMN])
        traj = simulate(cfg, scenario("paper"), duration_s=1.0, turbulence_seed=seed)
        assert not traj.diverged, traj.reason
        got = metric_row(summary(traj))
        for c in SAME:
            assert got[c] == row[c] or (got[c] != got[c] and row[c] != row[c]), (row["sample"], c)
