"""Campaigns with a [sensors] table: a sample is ``simulate`` with its noise seed, quiet sensors
change no number, the noise follows from (seed, sample) alone whatever the chunking, workers or
backend, bad keys are one line (exit 2); and scenario.source takes a library scenario by name."""

from __future__ import annotations

import copy
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from flightctl.campaigns import batch, plan, runner
from flightctl.campaigns.columns import LYAPUNOV_COLUMNS, METRIC_COLUMNS, metric_row
from flightctl.campaigns.sampling import draw, noise_seed, sample_noise
from flightctl.campaigns.sensor_spec import LEVELS, SENSOR_KEYS
from flightctl.campaigns.spec import from_dict, from_text
from flightctl.cli import main
from flightctl.io import parse_toml
from flightctl.metrics.tracking import summary
from flightctl.model.actuators import Actuators
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import library_scenarios, scenario
from flightctl.sim.sensors import N_MEASURED, SensorLevels, Sensors, draw_noise
from flightctl.sim.simulate import simulate
from flightctl.validation import ParameterError

pytest.importorskip("pyarrow")

DURATION_S = 2.0

BASE = """
[campaign]
name = "sensed"
runs = 4
seed = 31
controllers = ["backstepping", "indi"]
chunk_runs = 2

[scenario]
source = "paper"
duration_s = 2.0

[plant]
actuators = true
"""
"""no [uncertainty]: a sample differs from the nominal run by its sensors only"""

SENSORS = """
[sensors]
delay_steps = 1
filtered = true
tau_s = { distribution = "uniform", low = 0.01, high = 0.03 }
noise_rates_dps_rthz = { distribution = "uniform", low = 0.0035, high = 0.021 }
bias_rates_dps = { distribution = "normal", std = 0.05 }
noise_attitude_deg_rthz = 0.0035
noise_air_angles_deg_rthz = { distribution = "uniform", low = 0.007, high = 0.014 }
bias_air_angles_deg = -0.1
noise_airspeed_fps_rthz = 0.14
noise_surfaces_deg_rthz = 0.007
"""
"""every kind of level (sampled, fixed, left to its default) on a delayed, filtered structure"""

UNCERTAINTY = """
[uncertainty]
mass_rel = { distribution = "normal", std = 0.03 }
alpha0_deg = { distribution = "normal", std = 0.5 }
aileron_loss_rel = { distribution = "uniform", low = 0.0, high = 0.1 }

[uncertainty.moment_factors]
distribution = "table1"
signs = "random"
magnitude = "uniform"
"""

QUIET = "\n[sensors]\ndelay_steps = 0\nfiltered = false\n" + "".join(
    f"{k} = 0.0\n" for k in LEVELS if k != "tau_s"
)
"""sensors that measure exactly: no noise, no bias, no delay, no filter"""

SAME = [c for c in METRIC_COLUMNS if c not in LYAPUNOV_COLUMNS]
"""the metrics compared run by run"""
DEG = math.pi / 180.0


def _metrics(out) -> pd.DataFrame:
    return pd.read_parquet(Path(out) / "metrics.parquet")


@pytest.fixture(scope="module")
def sensed(tmp_path_factory):
    spec = from_text(BASE + SENSORS, "sensed.toml")
    out = tmp_path_factory.mktemp("sensed") / "camp"
    runner.run_campaign(spec, out, workers=1, figures=False)
    return spec, out, _metrics(out)


def _levels_of(row) -> SensorLevels:
    """The row's recorded levels in SI, converted here (deg -> rad by hand)."""
    return SensorLevels(
        noise_rates=row["sensor_noise_rates_dps_rthz"] * DEG,
        noise_attitude=row["sensor_noise_attitude_deg_rthz"] * DEG,
        noise_air_angles=row["sensor_noise_air_angles_deg_rthz"] * DEG,
        noise_airspeed=row["sensor_noise_airspeed_fps_rthz"],
        noise_surfaces=row["sensor_noise_surfaces_deg_rthz"] * DEG,
        bias_rates=row["sensor_bias_rates_dps"] * DEG,
        bias_attitude=row["sensor_bias_attitude_deg"] * DEG,
        bias_air_angles=row["sensor_bias_air_angles_deg"] * DEG,
        bias_airspeed=row["sensor_bias_airspeed_fps"],
        bias_surfaces=row["sensor_bias_surfaces_deg"] * DEG,
        tau_s=row["sensor_tau_s"],
    )


# ----------------------------------------------------------------------------- the numbers
def test_the_levels_are_recorded_and_drawn_from_their_distributions(sensed):
    spec, _, df = sensed
    assert df["sensor_noise_seed"].dtype == np.int64
    per_sample = df.groupby("sample")
    # one noise seed and one set of levels per sample, whichever controller flies it
    for col in [c for c in df if c.startswith("sensor_")]:
        assert per_sample[col].nunique().eq(1).all(), col
    first = df.drop_duplicates("sample")
    assert first["sensor_noise_seed"].nunique() == spec.runs
    assert first["sensor_tau_s"].between(0.01, 0.03).all() and first["sensor_tau_s"].nunique() == 4
    assert first["sensor_noise_rates_dps_rthz"].between(0.0035, 0.021).all()
    assert (first["sensor_bias_rates_dps"].abs() <= 3 * 0.05).all()
    assert (first["sensor_noise_airspeed_fps_rthz"] == 0.14).all()
    assert (first["sensor_bias_air_angles_deg"] == -0.1).all()
    # left out: the league's typical levels (league.md), as SensorLevels has them
    assert (first["sensor_bias_surfaces_deg"] == 0.0).all()
    typical = SensorLevels()
    for name, level in LEVELS.items():  # every default the spec states is the model's own
        assert math.isclose(level.default * level.to_si, getattr(typical, level.field)), name


def test_a_sample_is_simulate_with_its_noise_seed(sensed):
    """Row by row: the row's levels and noise seed give ``simulate`` the row's metrics,
    exactly."""
    _, _, df = sensed
    for _, row in df.iterrows():
        cfg = ClosedLoopConfig(
            controller=row["controller"],
            actuators=Actuators(),
            sensors=Sensors(delay_steps=1, filtered=True),
            sensor_levels=_levels_of(row),
        )
        seed = int(row["sensor_noise_seed"])
        traj = simulate(cfg, scenario("paper"), duration_s=DURATION_S, noise_seed=seed)
        got = metric_row(summary(traj))
        for c in SAME:
            same = got[c] == row[c] or (got[c] != got[c] and row[c] != row[c])  # nan == nan
            assert same, (row["sample"], row["controller"], c, got[c], row[c])
    # The noise mattered: another seed gives other numbers.
    other = simulate(cfg, scenario("paper"), duration_s=DURATION_S, noise_seed=seed + 1)
    assert metric_row(summary(other))["rms_error_alpha_deg"] != row["rms_error_alpha_deg"]


def test_the_noise_depends_on_seed_and_sample_alone():
    seeds = [noise_seed(31, i) for i in range(6)]
    assert len(set(seeds)) == 6 and all(0 <= s < 2**63 for s in seeds)
    assert noise_seed(31, 4) == seeds[4] and noise_seed(32, 4) != seeds[4]
    spec = from_text(BASE + SENSORS, "sensed.toml")
    # samples 2 and 3 drawn alone or among others: the same noise seeds, the same noise
    alone = draw(spec, [3, 2], (1.0,) * 6)
    among = draw(spec, range(6), (1.0,) * 6)
    assert list(alone["sensor_noise_seed"]) == [seeds[3], seeds[2]]
    assert list(among["sensor_noise_seed"]) == seeds
    noise = sample_noise(alone, 400)
    assert noise[0].shape == (N_MEASURED, 400)
    np.testing.assert_array_equal(noise[0], draw_noise(seeds[3], 400))
    np.testing.assert_array_equal(sample_noise(among, 100)[3], noise[0][:, :100])


def test_the_noise_rows_sit_under_the_commands(sensed):
    spec = sensed[0]
    p = plan.prepare(spec)
    cols = draw(spec, [1, 2], p.nominal_plant)
    z0s, rs, ps, per = batch.run_inputs(p, "indi", cols)
    steps = p.setups["indi"].steps
    assert rs.shape == (3 + N_MEASURED, 2 * steps)
    for i in range(2):
        block = rs[:, i * steps : (i + 1) * steps]
        np.testing.assert_array_equal(block[:3], per[i][1])
        np.testing.assert_array_equal(
            block[3:], draw_noise(int(cols["sensor_noise_seed"][i]), steps)
        )
        assert per[i][2].sensor_levels[-1] == cols["sensor_tau_s"][i]


def test_quiet_sensors_reproduce_the_sensors_off_campaign(tmp_path):
    """Sensors with zero noise and bias, no delay and no filter: every number of the campaign
    without sensors, under sampled model errors and dispersions."""
    off = from_text(BASE + UNCERTAINTY, "off.toml")
    quiet = from_text(BASE + UNCERTAINTY + QUIET, "quiet.toml")
    runner.run_campaign(off, tmp_path / "off", figures=False)
    runner.run_campaign(quiet, tmp_path / "quiet", figures=False)
    a, b = _metrics(tmp_path / "off"), _metrics(tmp_path / "quiet")
    assert b["sensor_noise_rates_dps_rthz"].eq(0.0).all() and "sensor_noise_seed" not in a
    assert b["mass_slug"].nunique() == quiet.runs  # the dispersions were sampled
    shared = [c for c in a.columns]
    pd.testing.assert_frame_equal(a[shared], b[shared])


def test_chunking_workers_and_dask_change_no_number(sensed, tmp_path):
    spec, _, df = sensed
    runner.run_campaign(replace(spec, chunk_runs=4), tmp_path / "w2", workers=2, figures=False)
    pd.testing.assert_frame_equal(_metrics(tmp_path / "w2"), df)
    runner.run_campaign(replace(spec, chunk_runs=1), tmp_path / "c1", figures=False)
    pd.testing.assert_frame_equal(_metrics(tmp_path / "c1"), df)
    pytest.importorskip("dask.distributed")
    runner.run_campaign(
        spec, tmp_path / "dask", backend="dask", dask_local=1, dask_processes=False, figures=False
    )
    pd.testing.assert_frame_equal(_metrics(tmp_path / "dask"), df)


# ----------------------------------------------------------------------------- the spec
def test_the_sensors_table_round_trips_and_changes_the_fingerprint():
    spec = from_text(BASE + SENSORS, "sensed.toml")
    assert from_text(spec.to_toml(), "again.toml") == spec
    assert spec.sensors.structure() == Sensors(delay_steps=1, filtered=True)
    assert plan.configs_of(spec)["indi"].sensors == Sensors(delay_steps=1, filtered=True)
    assert from_text(BASE, "off.toml").sensors is None
    assert plan.configs_of(from_text(BASE, "off.toml"))["indi"].sensors is None
    other = from_text(
        BASE + SENSORS.replace("noise_airspeed_fps_rthz = 0.14", "noise_airspeed_fps_rthz = 0.21"),
        "o",
    )
    assert other.fingerprint() != spec.fingerprint()


def _doc(sensors: dict) -> dict:
    doc = parse_toml(BASE, "base.toml")
    doc["sensors"] = copy.deepcopy(sensors)
    return doc


def _bad_sensor_documents():
    """(field, document) with a bad value of every declared [sensors] key, and of the keys of
    a distribution given as a level."""
    for key, decl in SENSOR_KEYS.items():
        yield f"sensors.{key}", _doc({"filtered": True, key: decl.constraint.invalid()})
    yield "sensors", _doc({"colour": 1})
    key = "noise_rates_dps_rthz"
    yield f"sensors.{key}.std", _doc({key: {"distribution": "normal"}})
    yield f"sensors.{key}.distribution", _doc({key: {"distribution": "beta"}})
    yield "sensors.std_rates_dps", _doc({"std_rates_dps": 0.1})  # the earlier per-sample sigma
    yield (
        "sensors.tau_s.high",
        _doc({"filtered": True, "tau_s": {"distribution": "uniform", "low": 0.02, "high": 0.01}}),
    )


BAD = list(_bad_sensor_documents())


@pytest.mark.parametrize("field, doc", BAD, ids=[f for f, _ in BAD])
def test_bad_sensor_key_names_it_in_one_line(field, doc):
    with pytest.raises(ParameterError) as info:
        from_dict(doc)
    text = str(info.value)
    assert info.value.field == field, text
    assert text.startswith(f"{field} must be ") and "; got " in text and "\n" not in text


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ("delay_steps = 1.5", "sensors.delay_steps must be an int in [0, 200]; got 1.5."),
        ("delay_steps = 201", "sensors.delay_steps must be an int in [0, 200]; got 201."),
        ("filtered = 1", "sensors.filtered must be true or false; got 1."),
        (
            "noise_rates_dps_rthz = -0.1",
            "sensors.noise_rates_dps_rthz must be a number in [0, 1] or",
        ),
        (
            "std_rates_dps = 0.1",
            "sensors.std_rates_dps must be given as "
            "sensors.noise_rates_dps_rthz, the noise's spectral density",
        ),
        ("bias_airspeed_fps = 60.0", "sensors.bias_airspeed_fps must be a number in [-50, 50]"),
        (
            'noise_air_angles_deg_rthz = { distribution = "normal", mean = 0.1, std = 0.1 }',
            "sensors.noise_air_angles_deg_rthz must be a distribution with values in [0, 0.5]; "
            "got one that can give -0.2..0.4.",
        ),
        ("tau_s = 0.05", "sensors.filtered must be true when sensors.tau_s is given"),
        ("filtered = true\ntau_s = 0.0", "sensors.tau_s must be a number in (0, 1]"),
        ("nois = 1.0", "sensors must be a table with only the keys delay_steps, filtered,"),
    ],
)
def test_bad_sensors_exit_2_in_one_line(tmp_path, capsys, table, message):
    spec = tmp_path / "bad.toml"
    spec.write_text(BASE + "\n[sensors]\n" + table + "\n")
    out = tmp_path / "out"
    assert main(["campaign", "run", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert not out.exists()


def test_sensors_need_sampled_control(tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    text = BASE.replace('controllers = ["backstepping", "indi"]', 'controllers = ["backstepping"]')
    spec.write_text(text + 'control_mode = "continuous"\n' + QUIET)
    assert main(["campaign", "check", str(spec)]) == 2
    err = capsys.readouterr().err
    assert 'plant.control_mode must be "sampled" with a [sensors] table' in err
    assert err.count("\n") == 1


# ----------------------------------------------------------------------------- scenario.source
def test_scenario_source_takes_a_library_name():
    for name in library_scenarios():
        spec = from_text(BASE.replace('source = "paper"', f'source = "{name}"'), "lib.toml")
        assert spec.scenario_source == name
        assert plan.prepare(spec.with_runs(1)).scenario == scenario(name)
    a = from_text(BASE.replace('source = "paper"', 'source = "bank-to-bank"'), "a.toml")
    b = from_text(BASE.replace('source = "paper"', 'source = "alpha-doublets"'), "b.toml")
    assert a.fingerprint() != b.fingerprint()
    assert from_text(a.to_toml(), "again.toml") == a


def test_an_unknown_scenario_name_is_one_line_exit_2(tmp_path, capsys):
    spec = tmp_path / "bad.toml"
    spec.write_text(BASE.replace('source = "paper"', 'source = "barrel-roll"'))
    assert main(["campaign", "check", str(spec)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and 'scenario.source must be one of "paper", ' in err, err
    assert '"bank-to-bank"' in err and "or a .toml file" in err and '"barrel-roll"' in err


def test_sampled_sensor_levels_count_as_varying_parameters_but_the_noise_seed_does_not():
    import pandas as pd

    from flightctl.campaigns.stats import varying_parameters

    df = pd.DataFrame(
        {
            "factor_Cl": [0.1, 0.2, 0.3],
            "sensor_noise_rates_dps_rthz": [0.1, 0.15, 0.2],
            "sensor_bias_rates_dps": [0.05, 0.05, 0.05],
            "sensor_noise_seed": [11, 12, 13],
        }
    )
    assert varying_parameters(df) == ["factor_Cl", "sensor_noise_rates_dps_rthz"]
