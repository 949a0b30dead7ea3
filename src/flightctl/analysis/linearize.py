"""Exact linearisation of the F-16 about a trim, from CasADi Jacobians.

``A = df/dx``, ``B = df/du`` and, for named outputs, ``C = dy/dx``, ``D = dy/du``. Outputs are any
state name or one of the derived outputs below (normal and lateral load factors).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from flightctl.model.dynamics import F16
from flightctl.model.state import INPUT_NAMES, INPUT_UNITS, NU, NX, STATE_NAMES, STATE_UNITS, X

DERIVED_OUTPUTS = {
    "nz": "g",  # normal load factor, positive up (pilot's g)
    "ny": "g",  # lateral load factor, positive right
}


def outputs(plant: F16, x, u, names) -> list:
    """The named outputs at (x, u) as CasADi expressions."""
    out = []
    for name in names:
        if name in STATE_NAMES:
            out.append(x[STATE_NAMES.index(name)])
            continue
        if name not in DERIVED_OUTPUTS:
            raise ValueError(
                f"unknown output {name!r}: use a state name or one of {', '.join(DERIVED_OUTPUTS)}"
            )
        p = plant.params
        co = plant.coefficients(x, u)
        qbar = plant.air_data(x[X.VT], x[X.ALT]).qbar
        weight = p.mass_slug * p.g_ft_s2
        force = co.cz if name == "nz" else co.cy
        sign = -1.0 if name == "nz" else 1.0
        out.append(sign * qbar * p.s_ft2 * force / weight)
    return out


@dataclass(frozen=True)
class LinearModel:
    """x_dot = A dx + B du, y = C dx + D du about (x0, u0)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    state_names: tuple = STATE_NAMES
    state_units: tuple = STATE_UNITS
    input_names: tuple = INPUT_NAMES
    input_units: tuple = INPUT_UNITS
    output_names: tuple = ()
    output_units: tuple = ()

    def to_statespace(self):
        """A python-control ``StateSpace``.

        Needs the optional extra: ``pip install 'flightctl[control]'``."""
        try:
            import control
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError(
                "to_statespace() needs python-control: pip install 'flightctl[control]'"
            ) from exc
        return control.ss(
            self.a,
            self.b,
            self.c,
            self.d,
            inputs=list(self.input_names),
            states=list(self.state_names),
            outputs=list(self.output_names),
        )

    def to_dict(self) -> dict:
        """JSON-ready dictionary (lists of floats)."""
        return {
            "A": self.a.tolist(),
            "B": self.b.tolist(),
            "C": self.c.tolist(),
            "D": self.d.tolist(),
            "x0": self.x0.tolist(),
            "u0": self.u0.tolist(),
            "state_names": list(self.state_names),
            "state_units": list(self.state_units),
            "input_names": list(self.input_names),
            "input_units": list(self.input_units),
            "output_names": list(self.output_names),
            "output_units": list(self.output_units),
        }


def linearize(plant: F16, x0, u0, output_names=("nz",)) -> LinearModel:
    """Exact Jacobians of the plant (and of the named outputs) at (x0, u0)."""
    x = ca.SX.sym("x", NX)
    u = ca.SX.sym("u", NU)
    f = plant.derivative(x, u)
    y = ca.vertcat(*outputs(plant, x, u, output_names)) if output_names else ca.SX(0, 1)
    jac = ca.Function(
        "lin", [x, u], [ca.jacobian(f, x), ca.jacobian(f, u), ca.jacobian(y, x), ca.jacobian(y, u)]
    )
    a, b, c, d = (np.asarray(m, dtype=float).reshape(m.shape) for m in jac(x0, u0))
    units = tuple(
        STATE_UNITS[STATE_NAMES.index(n)] if n in STATE_NAMES else DERIVED_OUTPUTS[n]
        for n in output_names
    )
    return LinearModel(
        a=a,
        b=b,
        c=c.reshape(len(output_names), NX),
        d=d.reshape(len(output_names), NU),
        x0=np.asarray(x0, float).ravel(),
        u0=np.asarray(u0, float).ravel(),
        output_names=tuple(output_names),
        output_units=units,
    )
