"""Drawing campaign samples from the seed alone, one generator per sample index.

Sample ``i`` of a campaign with seed ``s`` uses ``numpy.random.default_rng([s, i])`` and draws a
fixed vector of ``N_SLOTS`` uniforms on [0, 1); every uncertain quantity owns one slot (or a
few) and turns its uniform into a value by its inverse CDF. So a sample's numbers depend on the
seed, the index and the spec only: not on the chunking, the number of workers, the backend,
nor on which other quantities are sampled.

The [gains], the [sensors] levels and the numbers of the [wind], [turbulence], [gusts] and
[failures] tables each have a stream of their own instead (``gain_uniforms``), and a spec with
sensors gives every sample one noise seed (``noise_seed``) from which the sensors' noise of its
whole run is drawn (``flightctl.sim.sensors.draw_noise``), one with turbulence one turbulence
seed (``turbulence_seed``, for ``flightctl.model.turbulence.draw_gusts``): the same on any
worker or backend, and the same noise and air for every controller that flies the sample.

``draw(spec, indices)`` returns the sampled columns (absolute truth values, named with units);
``flightctl.campaigns.batch.run_inputs`` turns them into the inputs (z0, R, P) of a structure's
compiled run.
"""

from __future__ import annotations

import zlib

import numpy as np
from scipy.special import ndtr, ndtri

from flightctl.campaigns.distributions import Distribution
from flightctl.campaigns.environment_spec import TURBULENCE_SEED_COLUMN
from flightctl.campaigns.environment_spec import varying as varying_environment
from flightctl.campaigns.spec import CampaignSpec
from flightctl.model.turbulence import TURBULENCE_STREAM
from flightctl.sim.sensors import NOISE_STREAM, draw_noise
from flightctl.uncertainty.modeling_error import MOMENT_COEFFICIENTS

N_SLOTS = 64
"""uniforms drawn per sample (room to add quantities without moving the existing slots)"""

_SLOT = {f"factor_{n}": j for j, n in enumerate(MOMENT_COEFFICIENTS)}
_SLOT.update({f"sign_{n}": 13 + j for j, n in enumerate(MOMENT_COEFFICIENTS)})
_SLOT.update(
    {
        "mass_rel": 26,
        "ixx_rel": 27,
        "iyy_rel": 28,
        "izz_rel": 29,
        "ixz_rel": 30,
        "xcg_shift_cbar": 31,
        "alpha0_deg": 32,
        "beta0_deg": 33,
        "phi0_deg": 34,
        "p0_dps": 35,
        "q0_dps": 36,
        "r0_dps": 37,
        "actuator_tau_s": 38,
        "elevator_loss_rel": 39,
        "aileron_loss_rel": 40,
        "rudder_loss_rel": 41,
        "alpha_step_scale": 42,
        "phi_step_scale": 43,
    }
)

PLANT_COLUMNS = ("mass_slug", "ixx_slug_ft2", "iyy_slug_ft2", "izz_slug_ft2", "ixz_slug_ft2", "xcg")
IC_COLUMNS = ("alpha0_deg", "beta0_deg", "phi0_deg", "p0_dps", "q0_dps", "r0_dps")
EFFECTIVENESS_COLUMNS = ("elevator_effectiveness", "aileron_effectiveness", "rudder_effectiveness")
PARAM_COLUMNS = (
    *(f"factor_{n}" for n in MOMENT_COEFFICIENTS),
    *PLANT_COLUMNS,
    *IC_COLUMNS,
    "actuator_tau_s",
    *EFFECTIVENESS_COLUMNS,
    "alpha_step_scale",
    "phi_step_scale",
)
"""the sampled parameters, one column each in metrics.parquet"""


def uniforms(seed: int, indices) -> np.ndarray:
    """(len(indices), N_SLOTS) uniforms on [0, 1): row k from ``default_rng([seed, i_k])``."""
    idx = [int(i) for i in indices]
    out = np.empty((len(idx), N_SLOTS))
    for k, i in enumerate(idx):
        out[k] = np.random.default_rng([int(seed), i]).random(N_SLOTS)
    return out


def transform(d: Distribution, u: np.ndarray) -> np.ndarray:
    """Values of distribution ``d`` (not table1) at uniforms ``u`` (inverse CDF)."""
    if d.kind == "none":
        return np.zeros_like(u)
    if d.kind == "fixed":
        return np.full_like(u, d.value)
    if d.kind == "uniform":
        return d.low + u * (d.high - d.low)
    if d.kind == "normal":
        if d.std == 0:
            return np.full_like(u, d.mean)
        lo, hi = ndtr(-d.clip_sigma), ndtr(d.clip_sigma)
        z = ndtri(lo + u * (hi - lo))
        return d.mean + d.std * np.clip(z, -d.clip_sigma, d.clip_sigma)
    raise ValueError(f"distribution {d.kind!r} needs a coefficient (table1)")


GAIN_PREFIX = "gain_"
"""metrics.parquet column of a gain: ``gain_<name>``"""
SENSOR_PREFIX = "sensor_"
"""metrics.parquet column of a sensor level: ``sensor_<key of [sensors]>``"""
NOISE_SEED_COLUMN = "sensor_noise_seed"
"""metrics.parquet column of a sample's noise seed (an int; ``simulate(noise_seed=...)``)"""


def gain_uniforms(seed: int, indices, name: str) -> np.ndarray:
    """Uniforms on [0, 1) of the quantity ``name`` (a gain's name, or a sensor level's
    ``sensor_<key>``) for samples ``indices``: a stream of its own per name, so adding a gain
    or a level to a spec moves no other draw."""
    key = zlib.crc32(name.encode())
    return np.array([np.random.default_rng([int(seed), int(i), key]).random() for i in indices])


def stream_seed(seed: int, sample: int, stream: int) -> int:
    """A seed of sample ``sample`` of a campaign of seed ``seed`` for the random stream
    ``stream``: an int in [0, 2**63) from (seed, sample, stream) alone."""
    ss = np.random.SeedSequence([int(seed), int(sample), int(stream)])
    return int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))


def noise_seed(seed: int, sample: int) -> int:
    """The sensors' noise seed of sample ``sample`` of a campaign of seed ``seed``."""
    return stream_seed(seed, sample, NOISE_STREAM)


def turbulence_seed(seed: int, sample: int) -> int:
    """The turbulence seed of sample ``sample`` of a campaign of seed ``seed``."""
    return stream_seed(seed, sample, TURBULENCE_STREAM)


def draw_environment(spec: CampaignSpec, indices) -> dict[str, np.ndarray]:
    """The numbers of the spec's environment tables (one column each, the key's units:
    ``wind_<key>``, ``turbulence_<key>``, ``gust_<name>_<key>``, ``failure_<name>_<key>``)
    and, with turbulence, the turbulence seeds (``TURBULENCE_SEED_COLUMN``) of samples
    ``indices``; empty without tables."""
    env = spec.environment
    cols = {
        name: transform(d, gain_uniforms(spec.seed, indices, name)) for name, d in env.quantities()
    }
    if env.turbulence is not None:
        cols[TURBULENCE_SEED_COLUMN] = np.array(
            [turbulence_seed(spec.seed, i) for i in indices], dtype=np.int64
        )
    return cols


def sample_noise(cols: dict, steps: int) -> list[np.ndarray]:
    """The sensors' standard normals (N_MEASURED x ``steps``) of every sample of ``cols``, from
    its noise seed (``draw(...)[NOISE_SEED_COLUMN]``)."""
    return [draw_noise(int(s), steps) for s in cols[NOISE_SEED_COLUMN]]


def draw_sensors(spec: CampaignSpec, indices) -> dict[str, np.ndarray]:
    """The [sensors] levels (``sensor_<key>``, the key's units) and the noise seeds
    (``NOISE_SEED_COLUMN``) of samples ``indices``; empty without a [sensors] table."""
    if spec.sensors is None:
        return {}
    cols = {
        f"{SENSOR_PREFIX}{n}": transform(d, gain_uniforms(spec.seed, indices, SENSOR_PREFIX + n))
        for n, d in spec.sensors.levels
    }
    cols[NOISE_SEED_COLUMN] = np.array([noise_seed(spec.seed, i) for i in indices], np.int64)
    return cols


def draw_gains(spec: CampaignSpec, indices) -> dict[str, np.ndarray]:
    """The spec's [gains] values of samples ``indices``: ``gain_<name>`` -> values."""
    return {
        f"{GAIN_PREFIX}{n}": transform(d, gain_uniforms(spec.seed, indices, n))
        for n, d in spec.gains
    }


def draw(spec: CampaignSpec, indices, nominal_plant: tuple) -> dict[str, np.ndarray]:
    """The sampled parameters (``PARAM_COLUMNS``) of samples ``indices``, plus ``sample``."""
    idx = np.asarray([int(i) for i in indices], dtype=np.int64)
    u = uniforms(spec.seed, idx)
    cols: dict[str, np.ndarray] = {"sample": idx}
    fs = spec.factors
    for n in MOMENT_COEFFICIENTS:
        d = fs.of(n)
        uj = u[:, _SLOT[f"factor_{n}"]]
        if d.kind == "table1":
            mag = fs.table1_magnitude(n)
            val = mag * (uj if d.magnitude == "uniform" else np.ones_like(uj))
            if fs.random_sign(n):
                val = np.where(u[:, _SLOT[f"sign_{n}"]] < 0.5, -val, val)
        else:
            val = transform(d, uj)
        cols[f"factor_{n}"] = val
    nom = dict(zip(PLANT_COLUMNS, nominal_plant))
    mass = transform(spec.scalar("mass_rel"), u[:, _SLOT["mass_rel"]])
    cols["mass_slug"] = nom["mass_slug"] * (1.0 + mass)
    inertia = spec.scalar("inertia_rel")
    for c in ("ixx", "iyy", "izz", "ixz"):
        cols[f"{c}_slug_ft2"] = nom[f"{c}_slug_ft2"] * (
            1.0 + transform(inertia, u[:, _SLOT[f"{c}_rel"]])
        )
    cols["xcg"] = nom["xcg"] + transform(
        spec.scalar("xcg_shift_cbar"), u[:, _SLOT["xcg_shift_cbar"]]
    )
    for c in IC_COLUMNS:
        cols[c] = transform(spec.scalar(c), u[:, _SLOT[c]])
    cols["actuator_tau_s"] = transform(spec.scalar("actuator_tau_s"), u[:, _SLOT["actuator_tau_s"]])
    for c, s in zip(EFFECTIVENESS_COLUMNS, ("elevator", "aileron", "rudder")):
        cols[c] = 1.0 - transform(spec.scalar(f"{s}_loss_rel"), u[:, _SLOT[f"{s}_loss_rel"]])
    for c in ("alpha_step_scale", "phi_step_scale"):
        cols[c] = transform(spec.scalar(c), u[:, _SLOT[c]])
    cols.update(draw_gains(spec, idx))
    cols.update(draw_sensors(spec, idx))
    cols.update(draw_environment(spec, idx))
    return cols


def varying_columns(spec: CampaignSpec) -> list[str]:
    """The ``PARAM_COLUMNS`` that actually vary under ``spec``."""
    out = []
    for n in MOMENT_COEFFICIENTS:
        d = spec.factors.of(n)
        if d.kind == "table1":
            if d.magnitude == "uniform" or spec.factors.random_sign(n):
                out.append(f"factor_{n}")
        elif d.varies():
            out.append(f"factor_{n}")
    pairs = [
        ("mass_rel", ("mass_slug",)),
        ("inertia_rel", ("ixx_slug_ft2", "iyy_slug_ft2", "izz_slug_ft2", "ixz_slug_ft2")),
        ("xcg_shift_cbar", ("xcg",)),
        *((c, (c,)) for c in IC_COLUMNS),
        ("actuator_tau_s", ("actuator_tau_s",)),
        *((f"{s}_loss_rel", (f"{s}_effectiveness",)) for s in ("elevator", "aileron", "rudder")),
        ("alpha_step_scale", ("alpha_step_scale",)),
        ("phi_step_scale", ("phi_step_scale",)),
    ]
    for name, columns in pairs:
        if spec.scalar(name).varies():
            out.extend(columns)
    out.extend(f"{GAIN_PREFIX}{n}" for n, d in spec.gains if d.varies())
    if spec.sensors is not None:
        out.extend(f"{SENSOR_PREFIX}{n}" for n, d in spec.sensors.levels if d.varies())
        if any(d.support() != (0.0, 0.0) for n, d in spec.sensors.levels if n.startswith("noise_")):
            out.append(NOISE_SEED_COLUMN)
    out.extend(varying_environment(spec.environment))
    return out


def scaled_commands(
    base: np.ndarray, alpha_trim_rad: float, alpha_scale: float, phi_scale: float
) -> np.ndarray:
    """Scenario commands (3 x steps) with the alpha step and the bank-angle step scaled."""
    out = np.array(base, dtype=float, copy=True)
    if alpha_scale != 1.0:  # scale 1 leaves the scenario's commands bit for bit
        out[0] = alpha_trim_rad + alpha_scale * (out[0] - alpha_trim_rad)
    if phi_scale != 1.0:
        out[2] = phi_scale * out[2]
    return out


__all__ = [
    "GAIN_PREFIX",
    "NOISE_SEED_COLUMN",
    "SENSOR_PREFIX",
    "draw_environment",
    "draw_sensors",
    "noise_seed",
    "stream_seed",
    "turbulence_seed",
    "sample_noise",
    "N_SLOTS",
    "draw_gains",
    "PARAM_COLUMNS",
    "draw",
    "scaled_commands",
    "transform",
    "uniforms",
    "varying_columns",
]
