"""Exact linearisation of the F-16 about a trim, from CasADi Jacobians.

``A = df/dx``, ``B = df/du`` and, for named outputs, ``C = dy/dx``, ``D = dy/du``. Outputs are any
state name or one of the derived outputs below (normal and lateral load factors).

A ``LinearModel`` saves itself (``save``: ``.npz`` or ``.json``, written atomically) and loads
back (``LinearModel.load``) with every field equal.
"""

from __future__ import annotations

import io
import json
import zipfile
from dataclasses import dataclass, field, fields
from pathlib import Path

import casadi as ca
import numpy as np

from flightctl.display import html_matrix, html_table
from flightctl.io import read_bytes, read_text, write_atomic
from flightctl.model.dynamics import F16
from flightctl.model.state import INPUT_NAMES, INPUT_UNITS, NU, NX, STATE_NAMES, STATE_UNITS, X

DERIVED_OUTPUTS = {
    "nz": "g",  # normal load factor, positive up (pilot's g)
    "ny": "g",  # lateral load factor, positive right
}


def check_outputs(names) -> tuple[str, ...]:
    """``names`` as a tuple, each a state name or a derived output; ``ValueError`` otherwise."""
    names = tuple(names)
    for name in names:
        if name not in STATE_NAMES and name not in DERIVED_OUTPUTS:
            raise ValueError(
                f"unknown output {name!r}; accepted: {', '.join((*STATE_NAMES, *DERIVED_OUTPUTS))}"
            )
    return names


def outputs(plant: F16, x, u, names) -> list:
    """The named outputs at (x, u) as CasADi expressions."""
    out = []
    for name in check_outputs(names):
        if name in STATE_NAMES:
            out.append(x[STATE_NAMES.index(name)])
            continue
        p = plant.params
        co = plant.coefficients(x, u)
        qbar = plant.air_data(x[X.VT], x[X.ALT]).qbar
        weight = p.mass_slug * p.g_ft_s2
        force = co.cz if name == "nz" else co.cy
        sign = -1.0 if name == "nz" else 1.0
        out.append(sign * qbar * p.s_ft2 * force / weight)
    return out


FILE_SUFFIXES = (".npz", ".json")
"""the file formats of ``LinearModel.save`` / ``LinearModel.load``, by suffix"""
_ARRAYS = {"a": "A", "b": "B", "c": "C", "d": "D", "x0": "x0", "u0": "u0"}
"""array fields -> their key in the files"""
_NAMES = (
    "state_names",
    "state_units",
    "input_names",
    "input_units",
    "output_names",
    "output_units",
)
_RESERVED = {*_ARRAYS.values(), *_NAMES, "file", "allow_pickle"}
"""keys a ``meta`` record may not take (the files' own, and ``numpy.savez``'s arguments)"""


def file_format(path: str | Path) -> str:
    """``"npz"`` or ``"json"`` from the suffix of ``path``; ``ValueError`` for any other."""
    suffix = Path(path).suffix
    if suffix.lower() not in FILE_SUFFIXES:
        found = f"not {suffix!r}" if suffix else "it has no suffix"
        raise ValueError(
            f"{path}: a LinearModel file must end in {' or '.join(FILE_SUFFIXES)} ({found})"
        )
    return suffix[1:].lower()


@dataclass(frozen=True, eq=False)
class LinearModel:
    """x_dot = A dx + B du, y = C dx + D du about (x0, u0); dx = x - x0, du = u - u0."""

    a: np.ndarray
    """A = df/dx, (n_states, n_states), package units (per state's unit, per second)"""
    b: np.ndarray
    """B = df/du, (n_states, n_inputs)"""
    c: np.ndarray
    """C = dy/dx, (n_outputs, n_states)"""
    d: np.ndarray
    """D = dy/du, (n_outputs, n_inputs)"""
    x0: np.ndarray
    """state of the operating point, (n_states,), Stevens & Lewis order and units"""
    u0: np.ndarray
    """input of the operating point, (n_inputs,): throttle 0..1, surfaces [rad]"""
    state_names: tuple = STATE_NAMES
    """names of the states, in the order of the rows of A"""
    state_units: tuple = STATE_UNITS
    """unit of each state"""
    input_names: tuple = INPUT_NAMES
    """names of the inputs, in the order of the columns of B"""
    input_units: tuple = INPUT_UNITS
    """unit of each input"""
    output_names: tuple = ()
    """names of the outputs, in the order of the rows of C"""
    output_units: tuple = ()
    """unit of each output"""
    meta: dict = field(default_factory=dict)
    """JSON-ready records saved beside the matrices (e.g. ``{"trim": ...}``); keys must not be
    those of the matrices and names (``A``, ``state_names``, ...)"""

    # A, B, C, D as the docs, the saved files and python-control write them
    @property
    def A(self) -> np.ndarray:  # noqa: N802 (the matrix's name)
        """``a``: A = df/dx"""
        return self.a

    @property
    def B(self) -> np.ndarray:  # noqa: N802
        """``b``: B = df/du"""
        return self.b

    @property
    def C(self) -> np.ndarray:  # noqa: N802
        """``c``: C = dy/dx"""
        return self.c

    @property
    def D(self) -> np.ndarray:  # noqa: N802
        """``d``: D = dy/du"""
        return self.d

    def __post_init__(self) -> None:
        clash = set(self.meta) & _RESERVED
        if clash:
            raise ValueError(f"meta: key {sorted(clash)[0]!r} is reserved for the linear model")

    def _repr_html_(self) -> str:
        """A notebook's view: the operating point, the eigenvalues of A and the matrices."""
        eig = np.linalg.eigvals(self.a) if self.a.size else np.array([])
        op = [
            (f"{n} [{u}]", float(v)) for n, u, v in zip(self.state_names, self.state_units, self.x0)
        ]
        op += [
            (f"{n} [{u}]", float(v)) for n, u, v in zip(self.input_names, self.input_units, self.u0)
        ]
        eigs = ", ".join(f"{z.real:.4g}{z.imag:+.4g}j" if z.imag else f"{z.real:.4g}" for z in eig)
        head = html_table(
            f"LinearModel: {len(self.state_names)} states, {len(self.input_names)} inputs, "
            f"{len(self.output_names)} outputs",
            [("eigenvalues of A [1/s]", eigs or "-"),
             ("unstable (Re > 0)", int(np.sum(eig.real > 0)))] + op,
        )  # fmt: skip
        parts = [head, html_matrix("A", self.state_names, self.state_names, self.a),
                 html_matrix("B", self.state_names, self.input_names, self.b)]  # fmt: skip
        if len(self.output_names):
            parts.append(html_matrix("C", self.output_names, self.state_names, self.c))
            parts.append(html_matrix("D", self.output_names, self.input_names, self.d))
        return "".join(parts)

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
        """JSON-ready dictionary (lists of floats); the ``meta`` records at the top level."""
        out = {key: getattr(self, f).tolist() for f, key in _ARRAYS.items()}
        out.update({n: list(getattr(self, n)) for n in _NAMES})
        out.update(self.meta)
        return out

    @classmethod
    def from_dict(cls, data: dict, source: str = "linear model") -> LinearModel:
        """The inverse of ``to_dict``: keys other than the matrices and names become ``meta``."""
        missing = [k for k in (*_ARRAYS.values(), *_NAMES) if k not in data]
        if missing:
            raise ValueError(f"{source}: not a linear model (no {missing[0]!r})")
        names = {n: tuple(str(v) for v in data[n]) for n in _NAMES}
        for kind in ("state", "input", "output"):
            if len(names[f"{kind}_units"]) != len(names[f"{kind}_names"]):
                raise ValueError(f"{source}: {kind}_units and {kind}_names differ in length")
        ns, ni, no = (len(names[k]) for k in ("state_names", "input_names", "output_names"))
        shapes = {"a": (ns, ns), "b": (ns, ni), "c": (no, ns), "d": (no, ni), "x0": (ns,)}
        shapes["u0"] = (ni,)
        arrays = {}
        for f, key in _ARRAYS.items():
            a = np.asarray(data[key], dtype=float)
            if a.size != int(np.prod(shapes[f])):
                raise ValueError(
                    f"{source}: {key} has {a.size} numbers, expected the shape {shapes[f]} "
                    "of the names"
                )
            arrays[f] = a.reshape(shapes[f])
        meta = {k: v for k, v in data.items() if k not in _RESERVED}
        return cls(**arrays, **names, meta=meta)

    def save(self, path: str | Path) -> None:
        """Write the model to ``path``, atomically: ``.npz`` (arrays ``A B C D x0 u0``, the names
        and units as string arrays, each ``meta`` record as a JSON string) or ``.json``
        (``to_dict``)."""
        if file_format(path) == "json":
            write_atomic(path, json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n")
            return
        arrays = {key: getattr(self, f) for f, key in _ARRAYS.items()}
        arrays.update({n: np.array(getattr(self, n), dtype=str) for n in _NAMES})
        arrays.update({k: np.array(json.dumps(v, allow_nan=False)) for k, v in self.meta.items()})
        buf = io.BytesIO()
        np.savez(buf, allow_pickle=False, **arrays)
        write_atomic(path, buf.getvalue())

    @classmethod
    def load(cls, path: str | Path) -> LinearModel:
        """A model written by ``save`` (or by ``flightctl linearize --out``)."""
        path = Path(path)
        fmt = file_format(path)
        if fmt == "json":
            try:
                data = json.loads(read_text(path, "linear model file"))
            except json.JSONDecodeError as exc:
                raise ValueError(f"{path}: not valid JSON ({exc})") from None
            if not isinstance(data, dict):
                raise ValueError(f"{path}: not a linear model (expected a JSON object)")
            return cls.from_dict(data, str(path))
        raw = read_bytes(path, "linear model file")
        try:
            with np.load(io.BytesIO(raw), allow_pickle=False) as npz:
                data = {key: npz[key] for key in npz.files}
        except (OSError, ValueError, zipfile.BadZipFile) as exc:
            raise ValueError(f"{path}: not a readable .npz file ({exc})") from None
        for key, v in data.items():
            if key in _NAMES:
                data[key] = v.tolist()
            elif key not in _ARRAYS.values():  # a meta record, stored as a JSON string
                data[key] = (
                    json.loads(str(v)) if v.dtype.kind == "U" and v.ndim == 0 else v.tolist()
                )
        return cls.from_dict(data, str(path))

    def __eq__(self, other) -> bool:
        """Every field equal (arrays element by element, with their shapes)."""
        if not isinstance(other, LinearModel):
            return NotImplemented
        return all(
            np.array_equal(getattr(self, f.name), getattr(other, f.name))
            if f.name in _ARRAYS
            else getattr(self, f.name) == getattr(other, f.name)
            for f in fields(self)
        )

    __hash__ = None  # arrays and a dict: not hashable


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
