"""Tuning on a spec with [sensors]: each training/validation sample is the campaign's sample,
noise included, and flies exactly like ``simulate`` with that sample's levels and noise seed."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from flightctl.analysis.components import MOMENT_COEFFICIENTS
from flightctl.campaigns.sampling import NOISE_SEED_COLUMN, SENSOR_PREFIX
from flightctl.campaigns.sensor_spec import LEVELS, sensor_levels
from flightctl.campaigns.spec import from_text
from flightctl.metrics.tracking import summary
from flightctl.sim.scenario import paper_scenario
from flightctl.sim.simulate import simulate
from flightctl.tuning.samples import draw_samples, loop_config
from flightctl.tuning.validate import validate
from flightctl.uncertainty.modeling_error import ModelingError
from tests.tuning.conftest import SHORT_SPEC

SENSORS = """
[sensors]
delay_steps = 1
filtered = true
tau_s = 0.01
noise_rates_dps_rthz = { distribution = "uniform", low = 0.007, high = 0.021 }
"""


def test_validation_samples_with_sensors_fly_like_simulate():
    spec = from_text(SHORT_SPEC + SENSORS, "short-sensors.toml")
    cfg = loop_config(spec, "backstepping")
    assert cfg.sensors is not None
    samples = draw_samples(spec, cfg, 2)
    assert samples.commands.shape[0] > 3  # the noise rows ride with the commands
    val = validate(cfg, samples, workers=1)
    cols = samples.columns
    for i in range(samples.size):
        levels = sensor_levels({name: float(cols[f"{SENSOR_PREFIX}{name}"][i]) for name in LEVELS})
        error = ModelingError(
            tuple(float(cols[f"factor_{m}"][i]) for m in MOMENT_COEFFICIENTS), "sample"
        )
        traj = simulate(
            replace(cfg, sensor_levels=levels),
            paper_scenario(),
            error,
            duration_s=spec.duration_s,
            noise_seed=int(cols[NOISE_SEED_COLUMN][i]),
        )
        s = summary(traj)
        for c in ("alpha", "beta", "phi"):
            np.testing.assert_allclose(
                val.metrics[f"max_abs_error_{c}_deg"][i], s["max_abs_error_deg"][c], rtol=1e-12
            )
    # the two samples' noise differs, so their errors do
    assert val.metrics["rms_error_phi_deg"][0] != val.metrics["rms_error_phi_deg"][1]
