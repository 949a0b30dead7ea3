"""A learned residual policy flown as a controller: base command + residual(MLP(observation)).

A policy file (NumPy ``.npz``, ``POLICY_FORMAT``) holds a multilayer perceptron's weights in
float64 and what the policy was trained with: its activation (``tanh`` or ``relu``, the hidden
layers'; the last layer is linear), the residual per unit action [rad] of each surface, the
agent's step [plant steps], the plant step [s] and the observation's names and scales. Its
action is the network's output clipped to [-1, 1] (stable-baselines3's deterministic action of
a Gaussian policy, and the clip ``flightctl.envs`` applies); its residual is the action times
the scales, added to the base controller's surface command before the loop's position clip,
exactly as an environment adds an agent's action (``flightctl.envs.task``).

``PolicyResidual`` (registered as ``policy-residual``, options ``base`` and ``weights``) flies
it in the compiled closed loop. The loop computes the policy's observation with the
environments' own definition (``flightctl.sim.observation``) and holds the residual over the
agent's step (``Controller.residual_policy``; ``flightctl.sim.closed_loop.Layout.policy``);
everything else (the law, its state, its gains, its bandwidth family) is the base
controller's, so a zero network flies the base controller number for number.
"""

from __future__ import annotations

import io
import math
import zipfile
from dataclasses import dataclass, field, replace
from functools import partial
from pathlib import Path

import casadi as ca
import numpy as np

from flightctl.control.backstepping import Backstepping
from flightctl.control.base import ControlContext, Controller, ControlOutput
from flightctl.control.gains import GainSet
from flightctl.control.registry import make
from flightctl.io import read_bytes, sha256_bytes, write_atomic

POLICY_FORMAT = "flightctl-residual-policy-1"
"""the ``format`` entry of a policy file"""
ACTIVATIONS = ("tanh", "relu")
"""the hidden layers' activations a policy file may name"""
N_ACTIONS = 3
"""elevator, aileron and rudder residuals"""
MAX_POLICY_BYTES = 64 * 2**20
"""the largest policy file read"""


@dataclass(frozen=True, eq=False)
class ResidualPolicy:
    """A policy file's contents (module docstring); compared by ``digest``."""

    weights: tuple
    """per layer, its weight matrix (outputs x inputs) [float64]"""
    biases: tuple
    """per layer, its bias vector (outputs) [float64]"""
    activation: str
    """the hidden layers' activation (``ACTIVATIONS``)"""
    action_scale_rad: tuple[float, float, float]
    """the residual at |action| = 1 of elevator, aileron, rudder [rad]"""
    agent_steps: int
    """plant steps the action is held over"""
    dt_s: float
    """the plant step the policy was trained at [s]"""
    obs_names: tuple[str, ...]
    """the observation's entries the network reads, in order (``flightctl.sim.observation``)"""
    obs_scales: tuple[float, ...]
    """each entry's scale (the observation is the entry divided by it)"""
    trained_base: str = ""
    """the base controller the policy was trained on (informative)"""
    digest: str = ""
    """SHA-256 of the file's bytes"""

    def __eq__(self, other) -> bool:
        return isinstance(other, ResidualPolicy) and other.digest == self.digest

    def __hash__(self) -> int:
        return hash(self.digest)

    def action_expr(self, obs):
        """The deterministic action (the network's output clipped to [-1, 1]) at ``obs``."""
        h = ca.reshape(obs, obs.numel(), 1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = ca.mtimes(ca.DM(w), h) + ca.DM(b)
            if i < last:
                h = ca.tanh(h) if self.activation == "tanh" else ca.fmax(h, 0.0)
        return ca.fmin(ca.fmax(h, -1.0), 1.0)

    def residual_expr(self, obs):
        """The surface residual [de, da, dr] [rad] at ``obs``: the action times its scales."""
        a = self.action_expr(obs)
        return ca.vertcat(*[a[i] * self.action_scale_rad[i] for i in range(N_ACTIONS)])


def write_policy(
    path: str | Path,
    weights,
    biases,
    activation: str,
    action_scale_rad,
    agent_steps: int,
    dt_s: float,
    obs_names,
    obs_scales,
    trained_base: str = "",
) -> ResidualPolicy:
    """Write a policy file atomically (float64); returns the policy as read back."""
    arrays = {"format": np.array(POLICY_FORMAT), "n_layers": np.array(len(weights))}
    for i, (w, b) in enumerate(zip(weights, biases, strict=True)):
        arrays[f"weight_{i}"] = np.asarray(w, dtype=np.float64)
        arrays[f"bias_{i}"] = np.asarray(b, dtype=np.float64)
    arrays.update(
        activation=np.array(str(activation)),
        action_scale_rad=np.asarray(action_scale_rad, dtype=np.float64),
        agent_steps=np.array(int(agent_steps)),
        dt_s=np.array(float(dt_s)),
        obs_names=np.array([str(n) for n in obs_names]),
        obs_scales=np.asarray(obs_scales, dtype=np.float64),
        trained_base=np.array(str(trained_base)),
    )
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    data = buf.getvalue()
    policy = parse_policy(data, str(path))
    write_atomic(path, data)
    return policy


_READ: dict[str, ResidualPolicy] = {}
"""digest -> policy: a file read once per content"""


def read_policy(path: str | Path) -> ResidualPolicy:
    """The policy of file ``path``; anything wrong with it is one ``ValueError`` line naming
    the file and the entry."""
    data = read_bytes(path, "policy file", MAX_POLICY_BYTES)
    digest = sha256_bytes(data)
    if digest not in _READ:
        _READ[digest] = parse_policy(data, str(path))
    return _READ[digest]


def parse_policy(data: bytes, where: str) -> ResidualPolicy:
    """The policy in a policy file's bytes (``where`` names it in errors)."""

    def bad(what: str) -> ValueError:
        return ValueError(f"{where}: not a valid policy file: {what}")

    if not data.startswith(b"PK"):  # np.load would try a pickle or a single array
        raise bad("it is not a NumPy .npz archive (a zip file of arrays)")
    try:
        npz = np.load(io.BytesIO(data), allow_pickle=False)
        doc = {k: npz[k] for k in npz.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise bad(f"it does not read as a NumPy .npz archive ({first})") from None

    def entry(name: str) -> np.ndarray:
        if name not in doc:
            raise bad(f"entry {name!r} is missing (write it with flightctl.envs.sb3.export_policy)")
        return doc[name]

    def text(name: str) -> str:
        v = entry(name)
        if v.shape != () or v.dtype.kind != "U":
            raise bad(f"entry {name!r} must be a string")
        return str(v)

    def number(name: str, kind: str) -> float:
        v = entry(name)
        if v.shape != () or v.dtype.kind not in kind:
            raise bad(f"entry {name!r} must be a single number")
        return v.item()

    def floats(name: str, shape: tuple) -> np.ndarray:
        v = entry(name)
        if v.dtype.kind not in "fiu" or v.shape != shape:
            raise bad(f"entry {name!r} has shape {v.shape} and type {v.dtype}; expected {shape}")
        v = np.asarray(v, dtype=np.float64)
        if not np.all(np.isfinite(v)):
            raise bad(f"entry {name!r} holds a NaN or an infinity")
        return v

    if text("format") != POLICY_FORMAT:
        raise bad(f"format {text('format')!r}, expected {POLICY_FORMAT!r}")
    n = number("n_layers", "iu")
    if not 1 <= n <= 64:
        raise bad(f"n_layers = {n} must be between 1 and 64")
    weights, biases, width = [], [], None
    for i in range(int(n)):
        w = entry(f"weight_{i}")
        if w.ndim != 2 or (width is not None and w.shape[1] != width):
            want = f"(outputs, {width})" if width is not None else "(outputs, inputs)"
            raise bad(f"entry 'weight_{i}' has shape {w.shape}; expected {want}")
        w = floats(f"weight_{i}", w.shape)
        b = floats(f"bias_{i}", (w.shape[0],))
        weights.append(w)
        biases.append(b)
        width = w.shape[0]
    if width != N_ACTIONS:
        raise bad(f"the last layer has {width} outputs; a residual policy has {N_ACTIONS}")
    activation = text("activation")
    if activation not in ACTIVATIONS:
        raise bad(f"activation {activation!r}; use one of {', '.join(ACTIVATIONS)}")
    scale = floats("action_scale_rad", (N_ACTIONS,))
    if np.any(scale < 0):
        raise bad("action_scale_rad must be >= 0 [rad]")
    steps = number("agent_steps", "iu")
    if steps < 1:
        raise bad(f"agent_steps = {steps} must be a whole number >= 1")
    dt = float(number("dt_s", "f"))
    if not (dt > 0 and math.isfinite(dt)):
        raise bad(f"dt_s = {dt} must be a positive number of seconds")
    names = entry("obs_names")
    if names.ndim != 1 or names.dtype.kind != "U" or names.size != weights[0].shape[1]:
        raise bad(
            f"obs_names must name the network's {weights[0].shape[1]} inputs, got {names.size}"
        )
    obs_scales = floats("obs_scales", (names.size,))
    return ResidualPolicy(
        weights=tuple(weights),
        biases=tuple(biases),
        activation=activation,
        action_scale_rad=tuple(float(s) for s in scale),
        agent_steps=int(steps),
        dt_s=dt,
        obs_names=tuple(str(s) for s in names),
        obs_scales=tuple(float(s) for s in obs_scales),
        trained_base=text("trained_base") if "trained_base" in doc else "",
        digest=sha256_bytes(data),
    )


_MIRRORED = (
    "diagnostic_names", "requires_actuators", "tracks_commands", "mode_diagnostic",
    "mode_names", "commands_throttle", "adapts", "saturation_protection",
    "requires_navigation", "command_names", "bandwidth_gains",
)  # fmt: skip
"""the base controller's declarations a policy controller carries as its own"""


class _BaseFamily:
    """``family_gains`` of a policy controller: an instance's is its base controller's; the
    class's (``type(ctrl).family_gains``) the default base's, backstepping's."""

    def __get__(self, obj, owner):
        if obj is None:
            return partial(Controller.family_gains.__func__, owner)
        return obj._base.family_gains


@dataclass(frozen=True)
class PolicyResidual(Controller):
    """The base controller's law plus a learned residual (module docstring)."""

    name = "policy-residual"
    description = (
        "a learned residual policy (a stable-baselines3 MLP, weights file) added to a "
        "registered base controller's command, held over the agent's step"
    )
    family_doc = (
        "its base controller's family (option base; the default's, backstepping's, is listed): "
        "the base's gains scale with s, the learned residual is unchanged"
    )

    file_options = ("weights",)
    bandwidth_gains = Backstepping.bandwidth_gains  # the default base's; an instance's: its base's
    family_gains = _BaseFamily()

    base: str = "backstepping"
    """the registered controller the residual is added to (its default options)"""
    weights: str = ""
    """the policy file (``write_policy``; ``flightctl.envs.sb3.export_policy``)"""
    gains: GainSet | None = None
    """the base controller's gains (its gain set; None: its defaults)"""
    digest: str = field(init=False, default="")
    """SHA-256 of the policy file (set from the file: part of the compiled run's key)"""

    def __post_init__(self) -> None:
        if self.base == self.name:
            raise ValueError("controller policy-residual: base must be another controller")
        base = make(self.base)
        if not base.tracks_commands:
            raise ValueError(
                f"controller policy-residual: base {self.base!r} makes its own references; a "
                "learned policy observes the alpha, beta, phi tracking of a base that tracks them"
            )
        gains = self.gains if self.gains is not None else base.gains
        if type(gains) is not type(base.gains):
            raise ValueError(
                f"controller policy-residual: gains of {type(gains).__name__}, but base "
                f"{self.base!r} takes {type(base.gains).__name__}"
            )
        object.__setattr__(self, "gains", gains)
        object.__setattr__(self, "_base", replace(base, gains=gains))
        policy = read_policy(self.weights) if self.weights else None
        object.__setattr__(self, "_policy", policy)
        object.__setattr__(self, "digest", policy.digest if policy is not None else "")
        for name in _MIRRORED:
            object.__setattr__(self, name, getattr(base, name))

    @classmethod
    def option_names(cls) -> tuple[str, ...]:
        return ("base", "weights")

    def residual_policy(self) -> ResidualPolicy | None:
        # None without weights: a loop of it can still list its gains (spec checks), and its
        # law refuses to be built, so nothing flies it as if it were the base alone
        return self._policy

    def protects_adaptation(self) -> bool:
        return self._base.protects_adaptation()

    def state_size(self) -> int:
        return self._base.state_size()

    def command_defaults(self, x0, u0, throttle0: float, model) -> np.ndarray:
        return self._base.command_defaults(x0, u0, throttle0, model)

    def initial_state(self, x0=None, u0=None) -> np.ndarray:
        return self._base.initial_state(x0, u0)

    def law(self, ctx: ControlContext, state, gains) -> ControlOutput:
        if self._policy is None:
            raise ValueError(
                "controller policy-residual needs option weights = a policy file (write one "
                "with flightctl.envs.sb3.export_policy)"
            )
        return self._base.law(ctx, state, gains)

    def discrete_update(self, ctx: ControlContext, state, gains, step_s: float):
        return self._base.discrete_update(ctx, state, gains, step_s)

    def sampled_increment(self, state, out: ControlOutput, period_s: float):
        return self._base.sampled_increment(state, out, period_s)


__all__ = [
    "ACTIVATIONS",
    "POLICY_FORMAT",
    "PolicyResidual",
    "ResidualPolicy",
    "parse_policy",
    "read_policy",
    "write_policy",
]
