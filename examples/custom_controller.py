"""Write a controller of your own against the interface, register it, and fly it.

A controller is a frozen dataclass deriving from ``flightctl.Controller``: a ``name``, its
gains (a ``GainSet``: run inputs, so changing them does not recompile), optional internal
state, the names of its diagnostics, and its law, written in CasADi expressions of the
``ControlContext``. ``register_controller`` makes it known to ``simulate``, campaign and league
specs and the CLI of this process; the class is registered when the module is imported, so the
command line flies it too: ``flightctl simulate --import examples/custom_controller.py
--controller two-loop-inversion``.

The law here is a plain two-loop dynamic inversion, deliberately simpler than the paper's:
the attitude loop asks for the body rates that make (alpha, beta, phi) approach the filtered
reference at rate ``k_att``; the rate loop inverts the model's angular-acceleration map so the
rates approach that request at rate ``k_rate``, with an integral of the rate error against the
modeling error.

Run: ``python examples/custom_controller.py``. With ``FLIGHTCTL_EXAMPLE_QUICK=1`` (the tests)
the paper's manoeuvre is cut to 3 s.
"""

import os
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from flightctl import (
    ClosedLoopConfig,
    Controller,
    ControlOutput,
    GainSet,
    X,
    controller,
    controller_names,
    gain,
    paper_modeling_error,
    register_controller,
    simulate,
    solve3,
    split_terms,
)
from flightctl import summary as run_summary

QUICK = os.environ.get("FLIGHTCTL_EXAMPLE_QUICK") == "1"


@dataclass(frozen=True)
class InversionGains(GainSet):
    k_att: float = gain(2.5, "1/s", "attitude error -> body-rate request")
    k_rate: float = gain(8.0, "1/s", "rate error -> angular-acceleration command")
    k_int: float = gain(1.0, "1/s^2", "integral of the rate error")


@register_controller
@dataclass(frozen=True)
class TwoLoopInversion(Controller):
    """Two-loop dynamic inversion with an integral rate loop (an example, not a paper's law)."""

    name = "two-loop-inversion"
    description = "two-loop dynamic inversion with integral rate loop (tutorial example)"
    diagnostic_names = ("rate_error_norm",)
    gains: InversionGains = field(default_factory=InversionGains)

    def state_size(self) -> int:
        return 3  # the integral of the rate error, one per axis

    def law(self, ctx, state, gains):
        x = ctx.x
        x1 = ca.vertcat(x[X.ALPHA], x[X.BETA], x[X.PHI])
        x2 = ca.vertcat(x[X.P], x[X.Q], x[X.R])
        # The controller's model (its modeling error already in it), split as in Eqs. 10-15.
        m = split_terms(ctx.model, x, ctx.thrust)
        wanted_x1_dot = ctx.ref.x1d_dot - gains.k_att * (x1 - ctx.ref.x1d)
        x2_request = solve3(m.g1, wanted_x1_dot - m.f1 - m.f1g)
        e = x2 - x2_request
        wanted_x2_dot = -gains.k_rate * e - gains.k_int * state
        u = solve3(m.g2, wanted_x2_dot - m.f2 - m.f2a @ x2)
        return ControlOutput(u=u, state_rate=e, diagnostics={"rate_error_norm": ca.norm_2(e)})


def main() -> None:
    print("registered controllers:", ", ".join(controller_names()))
    duration = 3.0 if QUICK else None  # None: the paper's 20 s
    for gains in ({}, {"k_rate": 16.0}):
        cfg = ClosedLoopConfig(controller=controller("two-loop-inversion", gains=gains))
        traj = simulate(cfg, modeling_error=paper_modeling_error(), duration_s=duration)
        s = run_summary(traj)
        err = s["max_abs_error_deg"]
        peak = float(np.degrees(traj.diagnostics["rate_error_norm"].max()))
        print(
            f"gains {cfg.controller.gains}: {'diverged' if s['diverged'] else 'ok'}, max |error| "
            f"alpha {err['alpha']:.3f} beta {err['beta']:.3f} phi {err['phi']:.3f} deg; "
            f"peak rate error {peak:.2f} deg/s"
        )


if __name__ == "__main__":
    main()
