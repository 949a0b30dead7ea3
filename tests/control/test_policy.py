"""The learned residual policy flown as a controller (``policy-residual``), without torch.

References: an independent NumPy float64 forward pass of the policy file, on an observation
computed here in NumPy from the closed-loop state (the environments' definition, written out
entry by entry); the base controller's own compiled step (the command the residual is added
to) and its own run (a zero network flies it number for number).
"""

from __future__ import annotations

import math
import re
from dataclasses import replace

import numpy as np
import pytest

from flightctl.control import registry
from flightctl.control.policy import PolicyResidual, read_policy
from flightctl.league.spec import from_text as league_from_text
from flightctl.model.actuators import surface_limits_rad
from flightctl.model.state import X
from flightctl.sim.closed_loop import ClosedLoopConfig, Layout, run_step
from flightctl.sim.modes import ControlMode
from flightctl.sim.observation import OBS_NAMES, OBS_SCALES
from flightctl.sim.scenario import paper_scenario
from flightctl.sim.simulate import execute, setup_run
from flightctl.uncertainty.modeling_error import paper
from tests.control._policy import SCALE_RAD, numpy_residual, random_policy

SHORT_S = 0.5


def _observation_numpy(cfg, z, cmd, v_ref, flown, total):
    """The observation of a loop without sensors and actuators, entry by entry (``OBS_NAMES``)."""
    lay = Layout.of(cfg)
    x = z[lay.plant]
    xf = z[lay.filter].reshape(3, 3)  # row j: channel j's [x1d, x1d_dot, x1d_ddot]
    x1 = np.array([x[X.ALPHA], x[X.BETA], x[X.PHI]])
    rho = float(cfg.atmosphere.density(float(x[X.ALT])))
    raw = np.concatenate([
        x1 - xf[:, 0], x1 - cmd, xf[:, 1], [x[X.P], x[X.Q], x[X.R]], [x[X.VT] - v_ref],
        [x[X.ALPHA], x[X.BETA], x[X.THETA]], [0.5 * rho * x[X.VT] ** 2], z[lay.u_last],
        [flown / max(total, 1.0)],
    ])  # fmt: skip
    assert raw.size == len(OBS_NAMES)
    return raw / np.asarray(OBS_SCALES)


@pytest.mark.parametrize("activation", ["tanh", "relu"])
def test_the_compiled_command_is_the_base_command_plus_the_numpy_policy(tmp_path, activation):
    path = random_policy(tmp_path / "p.npz", seed=3, activation=activation, out_gain=2.0)
    pol = ClosedLoopConfig(controller=registry.make("policy-residual", weights=str(path)))
    base = ClosedLoopConfig(controller=registry.make("backstepping"))
    scen = paper_scenario()
    sp, sb = setup_run(pol, scen, paper()), setup_run(base, scen, paper())
    step_p, step_b = run_step(pol), run_step(base)
    lay = Layout.of(pol)
    nb = Layout.of(base).size
    assert lay.size == nb + 4 and lay.policy == slice(nb, nb + 4)
    rng = np.random.default_rng(7)
    lim = np.asarray(surface_limits_rad())
    clipped = 0
    for k, flown in enumerate((0, 4, 8, 400, 1, 6)):
        z = sp.z0.copy()
        z[X.ALPHA] += math.radians(rng.uniform(-2, 2))
        z[X.BETA] += math.radians(rng.uniform(-1, 1))
        z[X.PHI] += math.radians(rng.uniform(-10, 10))
        z[[X.P, X.Q, X.R]] += np.radians(rng.uniform(-5, 5, 3))
        z[X.VT] += rng.uniform(-10, 10)
        z[lay.filter] += np.radians(rng.uniform(-1, 1, 9))
        held = np.radians(rng.uniform(-1, 1, 3))
        z[lay.policy] = [*held, flown]
        r = sp.commands[:, 100 * k]
        zn, out = (np.asarray(v).ravel() for v in step_p(z, r, sp.params.vector()))
        _, out_b = (np.asarray(v).ravel() for v in step_b(z[:nb], r, sb.params.vector()))
        if flown % 4 == 0:  # a sample instant of the policy: a new residual
            obs = _observation_numpy(pol, z, r, sp.params.v_ref_fps, flown, sp.steps)
            residual = numpy_residual(path, obs)
            clipped += int(np.sum(np.abs(residual) == SCALE_RAD))
        else:  # in between: the residual held
            residual = held
        want = out_b[:3] + residual
        assert np.all(np.abs(want) < lim), "the test's commands must stay inside the limits"
        np.testing.assert_allclose(out[:3], want, rtol=0, atol=1e-12)
        np.testing.assert_allclose(zn[lay.policy][:3], residual, rtol=0, atol=1e-12)
        assert zn[lay.policy][3] == flown + 1
        # the rest of the step's outputs are the base's (its diagnostics at the same state)
        np.testing.assert_array_equal(out[3:6], out_b[3:6])
    assert clipped > 0, "some action must reach the clip at +-1"


def test_a_zero_policy_flies_its_base_bit_for_bit(tmp_path):
    path = random_policy(tmp_path / "zero.npz", zero=True)
    for base in ("backstepping", "adaptive"):
        b = ClosedLoopConfig(controller=registry.make(base))
        p = ClosedLoopConfig(controller=registry.make("policy-residual", base=base,
                                                     weights=str(path)))  # fmt: skip
        zb, ob, _ = execute(b, setup_run(b, paper_scenario(), paper(), duration_s=SHORT_S))
        zp, op, _ = execute(p, setup_run(p, paper_scenario(), paper(), duration_s=SHORT_S))
        n = zb.shape[0]
        assert np.array_equal(zp[:n], zb), base
        assert np.array_equal(op, ob), base
        steps = zp.shape[1]
        np.testing.assert_array_equal(zp[n + 3], np.arange(1, steps + 1))  # steps flown
    # and a random one does not (the comparison above can fail)
    q = ClosedLoopConfig(controller=registry.make("policy-residual",
                                                  weights=str(random_policy(tmp_path / "r.npz"))))  # fmt: skip
    zq, _, _ = execute(q, setup_run(q, paper_scenario(), paper(), duration_s=SHORT_S))
    assert not np.array_equal(zq[:n], zb)


def test_the_family_is_the_base_controllers_with_the_residual_unchanged(tmp_path):
    path = str(random_policy(tmp_path / "p.npz"))
    for base in ("backstepping", "indi", "command-filtered"):
        ctrl = registry.make("policy-residual", base=base, weights=path)
        own = registry.make(base)
        assert ctrl.bandwidth_gains == type(own).bandwidth_gains
        assert type(ctrl.gains) is type(own.gains)
        hot = ctrl.at_aggressiveness(2.0)
        assert hot.gains == own.at_aggressiveness(2.0).gains
        assert hot.residual_policy() == ctrl.residual_policy()
        assert hot.structure() == ctrl.structure()  # one compiled run for the whole front
    desc = {d["name"]: d for d in registry.describe()}["policy-residual"]
    assert desc["options"] == {"base": "backstepping", "weights": ""}
    assert "base" in desc["family"]["why"] and "residual is unchanged" in desc["family"]["why"]


def test_the_weights_are_part_of_the_compiled_runs_key(tmp_path):
    a = registry.make("policy-residual", weights=str(random_policy(tmp_path / "p.npz", seed=1)))
    b = registry.make("policy-residual", weights=str(random_policy(tmp_path / "p.npz", seed=2)))
    assert a.digest != b.digest and a != b and repr(a) != repr(b)


def _one_line(exc) -> str:
    text = str(exc.value)
    assert "\n" not in text and "Traceback" not in text
    return text


def _bad(tmp_path, name, **arrays):
    good = np.load(random_policy(tmp_path / "good.npz"))
    doc = {k: good[k] for k in good.files}
    for k, v in arrays.items():
        if v is None:
            doc.pop(k)
        else:
            doc[k] = v
    path = tmp_path / name
    np.savez(path, **doc)
    return path


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"weight_1": None}, "entry 'weight_1' is missing"),
        ({"weight_2": np.zeros((4, 16)), "bias_2": np.zeros(4)}, "the last layer has 4 outputs"),
        ({"weight_1": np.zeros((16, 5))}, r"entry 'weight_1' has shape \(16, 5\)"),
        ({"bias_0": np.full(16, np.nan)}, "entry 'bias_0' holds a NaN"),
        ({"activation": np.array("sigmoid")}, "activation 'sigmoid'"),
        ({"format": np.array("something")}, "format 'something'"),
        ({"agent_steps": np.array(0)}, "agent_steps = 0"),
        ({"action_scale_rad": np.array([0.1, -0.1, 0.1])}, "action_scale_rad must be >= 0"),
        ({"obs_names": np.array(["a", "b"])}, "obs_names must name the network's 21 inputs"),
    ],
)
def test_bad_policy_files_are_one_line_errors(tmp_path, change, message):
    path = _bad(tmp_path, "bad.npz", **change)
    with pytest.raises(ValueError) as exc:
        read_policy(path)
    text = _one_line(exc)
    assert text.startswith(f"{path}: not a valid policy file: ")
    assert re.search(message, text), text


def test_unreadable_policy_files_are_one_line_errors(tmp_path):
    with pytest.raises(ValueError) as exc:
        registry.make("policy-residual", weights=str(tmp_path / "none.npz"))
    assert _one_line(exc) == f"{tmp_path / 'none.npz'}: policy file not found"
    text = tmp_path / "text.npz"
    text.write_text("not an archive")
    with pytest.raises(ValueError) as exc:
        read_policy(text)
    assert _one_line(exc).endswith("it is not a NumPy .npz archive (a zip file of arrays)")
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"PK\x03\x04" + b"\0" * 40)
    with pytest.raises(ValueError) as exc:
        read_policy(broken)
    assert "does not read as a NumPy .npz archive" in _one_line(exc)


def test_a_policy_flies_only_the_loop_it_was_trained_for(tmp_path):
    names = np.array([*OBS_NAMES[:-1], "elapsed"])
    other = str(_bad(tmp_path, "obs.npz", obs_names=names))
    with pytest.raises(ValueError, match="reads another observation") as exc:
        ClosedLoopConfig(controller=registry.make("policy-residual", weights=other))
    _one_line(exc)
    scales = np.array([*OBS_SCALES[:-1], 2.0])
    other = str(_bad(tmp_path, "scales.npz", obs_scales=scales))
    with pytest.raises(ValueError, match="reads another observation"):
        ClosedLoopConfig(controller=registry.make("policy-residual", weights=other))
    path = str(random_policy(tmp_path / "p.npz", agent_steps=4))
    ctrl = registry.make("policy-residual", weights=path)
    with pytest.raises(ValueError, match="trained at a step of 0.005 s") as exc:
        ClosedLoopConfig(controller=ctrl, dt_s=0.01)
    _one_line(exc)
    with pytest.raises(ValueError, match="not a whole number of control periods of 3"):
        ClosedLoopConfig(controller=ctrl, control_mode=ControlMode.SAMPLED, control_period_steps=3)
    ClosedLoopConfig(controller=ctrl, control_period_steps=2)  # 4 = 2 x 2: accepted
    from flightctl.model.turbulence import Turbulence

    with pytest.raises(ValueError, match="still air without failures"):
        ClosedLoopConfig(controller=ctrl, turbulence=Turbulence())
    with pytest.raises(ValueError, match="base 'gcas' makes its own references"):
        registry.make("policy-residual", base="gcas", weights=path)
    # without a file it lists its gains, but its law is never built (it would fly the base)
    bare = ClosedLoopConfig(controller=registry.make("policy-residual"))
    assert bare.gain_names()[:2] == ("k1", "k2")
    with pytest.raises(ValueError, match="needs option weights = a policy file") as exc:
        run_step(bare)
    _one_line(exc)
    with pytest.raises(ValueError, match="base must be another controller"):
        PolicyResidual(base="policy-residual")
    with pytest.raises(ValueError, match="gains of BacksteppingGains, but base 'indi'"):
        replace(registry.make("policy-residual"), base="indi")


LEAGUE = """
[league]
name = "p"
samples = 2
seed = 1
chunk_runs = 2
controllers = ["mine"]
scenarios = ["paper"]
points = [1.0]
[controller.mine]
type = "policy-residual"
options = {options}
[conditions]
speed_fps = [500.0]
altitude_ft = [10000.0]
[plant]
actuators = false
"""


def test_a_league_entry_reads_its_policy_relative_to_the_spec(tmp_path):
    random_policy(tmp_path / "p.npz")
    spec = league_from_text(LEAGUE.format(options='{ weights = "p.npz" }'), "l.toml", tmp_path)
    (entry,) = spec.entries
    assert dict(entry.options)["weights"] == str((tmp_path / "p.npz").resolve())
    # the policy's content is part of the league's fingerprint (no resume mixes two policies)
    before = spec.fingerprint()
    random_policy(tmp_path / "p.npz", seed=9)
    assert spec.fingerprint() != before
    with pytest.raises(ValueError) as exc:
        league_from_text(LEAGUE.format(options="{ base = 'backstepping' }"), "l.toml", tmp_path)
    assert "controller.mine.options.weights" in _one_line(exc)
    with pytest.raises(ValueError) as exc:
        league_from_text(LEAGUE.format(options='{ weights = "no.npz" }'), "l.toml", tmp_path)
    assert "policy file not found" in _one_line(exc)


def test_a_league_takes_a_policy_file_past_the_spec_files_size_limit(tmp_path):
    # a policy may be up to MAX_POLICY_BYTES, more than a spec file's MAX_INPUT_BYTES: the
    # league's fingerprint refused a policy its controller had read (the spec's limit)
    from flightctl.control.policy import MAX_POLICY_BYTES
    from flightctl.io import MAX_INPUT_BYTES

    path = random_policy(tmp_path / "p.npz", hidden=(1500, 1500))
    assert MAX_INPUT_BYTES < path.stat().st_size < MAX_POLICY_BYTES
    spec = league_from_text(LEAGUE.format(options='{ weights = "p.npz" }'), "l.toml", tmp_path)
    before = spec.fingerprint()
    random_policy(tmp_path / "p.npz", seed=9, hidden=(1500, 1500))
    assert spec.fingerprint() != before
