"""The controller interface is real: a controller written here, outside the library, flies."""

from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np
import pytest

from flightctl.control.backstepping import BacksteppingGains
from flightctl.control.base import ControlContext, Controller, ControlOutput
from flightctl.control.gains import GainSet, gain
from flightctl.control.linalg import solve3
from flightctl.control.registry import make, names, register, unregister
from flightctl.metrics.tracking import summary
from flightctl.model.state import X
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.simulate import simulate
from flightctl.uncertainty.modeling_error import paper

DURATION_S = 3.0
"""long enough for the bank command's error to grow (the paper's manoeuvre, cut short)"""


@dataclass(frozen=True)
class RateGains(GainSet):
    k_att: float = gain(2.0, "1/s", "attitude error -> rate command")
    k_rate: float = gain(6.0, "1/s", "rate error -> angular acceleration")
    k_i: float = gain(0.5, "1/s^2", "integral of the rate error")


@dataclass(frozen=True)
class RatePD(Controller):
    """A fixed outer loop (rate command from the attitude error) and a PI rate loop with a
    model-based effectiveness inverse: deliberately not a law of the paper."""

    name = "test-rate-pd"
    description = "PD/PI rate loop for the interface test"
    diagnostic_names = ("rate_error_norm",)
    gains: RateGains = field(default_factory=RateGains)

    def state_size(self) -> int:
        return 3  # integral of the rate error

    def law(self, ctx: ControlContext, state, gains) -> ControlOutput:
        from flightctl.analysis.affine import split_terms

        x = ctx.x
        x1 = ca.vertcat(x[X.ALPHA], x[X.BETA], x[X.PHI])
        x2 = ca.vertcat(x[X.P], x[X.Q], x[X.R])
        sp = split_terms(ctx.model, x, ctx.thrust)  # the model carries its error
        # outer loop: invert the kinematics for a rate command
        x2c = solve3(sp.g1, ctx.ref.x1d_dot - gains.k_att * (x1 - ctx.ref.x1d) - sp.f1 - sp.f1g)
        e = x2 - x2c
        nu = -gains.k_rate * e - gains.k_i * state - sp.f2 - sp.f2a @ x2
        return ControlOutput(
            u=solve3(sp.g2, nu), state_rate=e, diagnostics={"rate_error_norm": ca.norm_2(e)}
        )


@pytest.fixture
def registered():
    register(RatePD)
    yield
    unregister(RatePD.name)


def test_a_controller_written_outside_the_library_flies(registered):
    assert RatePD.name in names()
    cfg = ClosedLoopConfig(controller=make(RatePD.name))
    traj = simulate(cfg, duration_s=12.0)
    assert not traj.diverged, traj.reason
    assert set(traj.diagnostics) == {"rate_error_norm"}
    assert traj.controller == RatePD.name
    # It follows the paper's 10-deg alpha and 50-deg bank commands (loosely: a plain PD).
    s = summary(traj)
    assert s["max_abs_error_deg"]["alpha"] < 2.0 and s["max_abs_error_deg"]["phi"] < 5.0
    assert np.degrees(traj.x1[:, 2].max()) > 45.0
    # Its internal state is really integrated: the integral of the rate error is not zero.
    assert np.any(np.abs(traj.diagnostics["rate_error_norm"]) > 1e-3)


def test_the_new_controllers_gains_are_run_inputs(registered):
    cfg = ClosedLoopConfig(controller=make(RatePD.name))
    a = simulate(cfg, duration_s=3.0)
    b = simulate(cfg.with_gains({"k_rate": 12.0}), duration_s=3.0)
    assert np.max(np.abs(a.states - b.states)) > 1e-4
    assert cfg.structure() == cfg.with_gains({"k_rate": 12.0}).structure()


def test_a_law_with_wrong_shapes_is_refused_with_its_name(registered):
    @dataclass(frozen=True)
    class Broken(RatePD):
        name = "test-broken"

        def law(self, ctx, state, gains):
            out = super().law(ctx, state, gains)
            return ControlOutput(
                u=out.u, state_rate=out.state_rate[:2], diagnostics=out.diagnostics
            )

    with pytest.raises(ValueError, match="test-broken.*state_rate has 2 entries"):
        simulate(ClosedLoopConfig(controller=Broken()), duration_s=0.1)


def test_registry_refuses_duplicates_and_lists_names():
    with pytest.raises(ValueError, match="registered already"):

        @dataclass(frozen=True)
        class Impostor(RatePD):
            name = "backstepping"

        register(Impostor)
    with pytest.raises(ValueError, match="use one of backstepping, adaptive, two-timescale"):
        make("no-such-controller")
    with pytest.raises(ValueError, match="has no option.*hidden"):
        make("backstepping", hidden=5)
    with pytest.raises(ValueError, match="unknown adaptive option form 'R3'.*R1, R2, literal"):
        make("adaptive", form="R3")


@dataclass(frozen=True)
class SplitOnly(Controller):
    """The two-timescale inversion of Fig. 1 written the way the tutorial suggests, on
    ``split_terms(ctx.model, ...)`` alone: it never mentions the modeling error."""

    name = "test-split-only"
    gains: BacksteppingGains = field(default_factory=BacksteppingGains)

    def law(self, ctx: ControlContext, state, gains) -> ControlOutput:
        from flightctl.analysis.affine import split_terms

        x = ctx.x
        x1 = ca.vertcat(x[X.ALPHA], x[X.BETA], x[X.PHI])
        x2 = ca.vertcat(x[X.P], x[X.Q], x[X.R])
        sp = split_terms(ctx.model, x, ctx.thrust)
        x2d = solve3(sp.g1, -gains.k1 * (x1 - ctx.ref.x1d) - sp.f1 - sp.f1g + ctx.ref.x1d_dot)
        return ControlOutput(u=solve3(sp.g2, -gains.k2 * (x2 - x2d) - sp.f2 - sp.f2a @ x2))


def test_a_law_on_the_contexts_model_flies_with_the_modeling_error():
    """Issue 16: the context's model is the controller's, Table 1's error applied. A law that
    only splits ``ctx.model`` must fly differently with and without the error, and exactly as
    the library's two-timescale law (which is the same law) under it."""
    mine = ClosedLoopConfig(controller=SplitOnly())
    exact = simulate(mine, duration_s=DURATION_S)
    erroneous = simulate(mine, modeling_error=paper(), duration_s=DURATION_S)
    assert not exact.diverged and not erroneous.diverged
    assert np.max(np.abs(erroneous.states - exact.states)) > 1e-3
    library = simulate(
        ClosedLoopConfig(controller=make("two-timescale")),
        modeling_error=paper(),
        duration_s=DURATION_S,
    )
    np.testing.assert_allclose(erroneous.states, library.states, rtol=1e-12, atol=1e-12)


@dataclass(frozen=True)
class CountingThrottle(Controller):
    """A law with a discrete update (it counts the steps in its first state and holds the
    step's surfaces) and a throttle of its own: the two interface hooks of issue 21."""

    name = "test-counting-throttle"
    commands_throttle = True
    gains: RateGains = field(default_factory=RateGains)

    def state_size(self) -> int:
        return 2  # [steps so far, a continuous integrator of 1]

    def discrete_update(self, ctx, state, gains, step_s):
        return ca.vertcat(state[0] + 1.0, state[1])

    def law(self, ctx: ControlContext, state, gains) -> ControlOutput:
        return ControlOutput(
            u=ca.vertcat(-0.05, 0.0, 0.0),
            throttle=0.2 + 0.01 * state[0],
            state_rate=ca.vertcat(0.0, 1.0),
        )


def test_discrete_update_and_controller_throttle():
    dt = 0.01
    cfg = ClosedLoopConfig(controller=CountingThrottle(), speed_mode="controller",
                           control_mode="continuous", dt_s=dt)  # fmt: skip
    traj = simulate(cfg, duration_s=0.5)
    n = len(traj.time_s)
    # the update runs before each step's stages: the state after step k has counted k + 1
    np.testing.assert_array_equal(traj.controller_state[:, 0], np.arange(n))
    # the continuous entry is integrated by RK4 as before (exactly: its rate is 1)
    np.testing.assert_allclose(traj.controller_state[:, 1], traj.time_s, atol=1e-12)
    # the throttle of step k is the law's, with the counted state of that step (k + 1)
    np.testing.assert_allclose(traj.throttle[:-1], 0.2 + 0.01 * (np.arange(n - 1) + 1))
    fixed = simulate(replace(cfg, speed_mode="fixed_throttle"), duration_s=0.5)
    assert np.ptp(fixed.throttle) == 0.0  # under another speed mode the loop's throttle
    sampled = simulate(replace(cfg, control_mode="sampled"), duration_s=0.5)
    np.testing.assert_array_equal(sampled.controller_state[:, 0], np.arange(n))
