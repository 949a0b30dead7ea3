"""Read a DAVE-ML (AIAA S-119) file and compile it into CasADi expressions.

``read(path)`` parses a ``DAVEfunc`` file with the standard library's ElementTree (no DTD is
fetched) into a ``DaveModel``: its variable definitions, breakpoint sets, gridded and ungridded
tables, table functions and MathML calculations, and its ``checkData``. The model is a pure
function from its inputs to every variable: ``DaveModel.evaluate`` builds the SX expressions of
the variables asked for (``symbolic``), ``DaveModel.function`` wraps them as a
``casadi.Function`` that is evaluated, differentiated and generated to C like the built-in
models. Files ending in ``.gz`` are read through gzip.

Variables: an input (``isInput``) takes the value given, else its ``initialValue``; a variable
with a ``calculation`` is its MathML expression; the dependent variable of a ``function`` is its
table lookup; any other variable is the constant ``initialValue``. ``minValue``/``maxValue``
clamp a variable's value. A malformed file (a reference to nothing, a table whose size does not
match its breakpoints, a cycle, a unit that disagrees with the declaration) raises a one-line
``DaveMLError`` naming the file and the element.
"""

from __future__ import annotations

import gzip
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np

from flightctl.model.daveml.errors import DaveMLError, local
from flightctl.model.daveml.mathml import compile_math
from flightctl.model.daveml.tables import EXTRAPOLATE, INTERPOLATE, AxisRule, gridded, ungridded


@dataclass(frozen=True)
class Variable:
    """A ``variableDef``."""

    var_id: str
    """its ``varID`` (how calculations and functions name it)"""
    name: str
    """its ``name`` (how check cases and the AIAA standard name it)"""
    units: str
    """its declared unit (DAVE-ML spelling, ``flightctl.model.daveml.units``)"""
    sign: str | None = None
    """its declared sign convention, if any"""
    initial: float | None = None
    """``initialValue``: an input's default or a constant's value"""
    min_value: float | None = None
    """``minValue``: the value is clamped from below to it"""
    max_value: float | None = None
    """``maxValue``: the value is clamped from above to it"""
    is_input: bool = False
    """declared ``isInput``"""
    is_output: bool = False
    """declared ``isOutput``"""
    description: str = ""
    """its description, whitespace collapsed"""
    calculation: object = field(default=None, repr=False, compare=False)
    """the ``<math>`` element of its ``calculation`` (None: no calculation)"""


@dataclass(frozen=True)
class TableFunction:
    """A ``function``: a table of one or more inputs giving one variable."""

    name: str
    """the function's name"""
    inputs: tuple[str, ...]
    """varIDs of the independent variables, in the table's axis order"""
    rules: tuple[AxisRule, ...]
    """each input's clamping, extrapolation and interpolation rule"""
    output: str
    """varID of the dependent variable"""
    breakpoints: tuple[tuple[float, ...], ...] = ()
    """gridded: the breakpoints of each axis"""
    data: np.ndarray | None = field(default=None, repr=False, compare=False)
    """gridded: the table, one axis per input (last input fastest in the file)"""
    points: np.ndarray | None = field(default=None, repr=False, compare=False)
    """ungridded: one row per point, the inputs' values then the output's"""

    def lookup(self, values):
        """The output at the inputs ``values`` (expressions, in ``inputs`` order)."""
        if self.points is not None:
            return ungridded(values, self.points, self.rules)
        return gridded(values, self.breakpoints, self.data, self.rules)


@dataclass(frozen=True)
class Signal:
    """One value of a check case."""

    var_id: str
    """the variable it sets or checks"""
    value: float
    """its value, in the variable's declared unit"""
    tol: float | None = None
    """the check's tolerance (outputs); None for inputs and internal values"""


@dataclass(frozen=True)
class StaticShot:
    """One ``staticShot`` of ``checkData``: inputs and the outputs they must give."""

    name: str
    """the shot's name"""
    inputs: tuple[Signal, ...]
    """the ``checkInputs``"""
    outputs: tuple[Signal, ...]
    """the ``checkOutputs`` with their tolerances"""
    internal: tuple[Signal, ...] = ()
    """the ``internalValues`` (no tolerance of their own)"""


def _floats(text: str | None, where: str) -> list[float]:
    tokens = (text or "").replace(",", " ").split()
    try:
        return [float(t) for t in tokens]
    except ValueError as exc:
        raise DaveMLError(where, f"holds a value that is not a number ({exc})") from None


def _opt_float(elem, attr: str, where: str) -> float | None:
    text = elem.get(attr)
    if text is None or not text.strip():
        return None
    try:
        return float(text)
    except ValueError:
        raise DaveMLError(where, f"{attr}={text!r} is not a number") from None


def _children(elem, tag: str) -> list:
    return [c for c in elem if local(c.tag) == tag]


def _child(elem, tag: str):
    found = _children(elem, tag)
    return found[0] if found else None


def _describe(elem) -> str:
    d = _child(elem, "description")
    return " ".join("".join(d.itertext()).split()) if d is not None else ""


class DaveModel:
    """A parsed DAVE-ML model: variables, table functions and check cases."""

    def __init__(self, source: str, variables: dict, functions: list, checks: list, header: str):
        self.source = source
        """the file's name (used in every message)"""
        self.variables: dict[str, Variable] = variables
        """varID -> definition, in file order"""
        self.functions: dict[str, TableFunction] = {f.output: f for f in functions}
        """varID of a dependent variable -> its table function"""
        self.checks: tuple[StaticShot, ...] = tuple(checks)
        """the file's static check cases"""
        self.title = header
        """the ``fileHeader`` name"""
        self._by_name = {v.name: v.var_id for v in variables.values()}

    def __repr__(self) -> str:
        return f"DaveModel({self.source!r})"

    # -- names ------------------------------------------------------------------------------
    @property
    def inputs(self) -> tuple[str, ...]:
        """varIDs of the declared inputs, in file order."""
        return tuple(k for k, v in self.variables.items() if v.is_input)

    @property
    def outputs(self) -> tuple[str, ...]:
        """varIDs of the declared outputs, in file order."""
        return tuple(k for k, v in self.variables.items() if v.is_output)

    def var_id(self, key: str) -> str:
        """The varID of a variable given by its varID or its name."""
        if key in self.variables:
            return key
        if key in self._by_name:
            return self._by_name[key]
        raise DaveMLError(self.source, f"no variableDef has varID or name {key!r}")

    def variable(self, key: str) -> Variable:
        """The definition of a variable given by its varID or its name."""
        return self.variables[self.var_id(key)]

    # -- expressions -----------------------------------------------------------------------
    def symbolic(self, given: dict, wanted=None) -> dict:
        """The expressions of ``wanted`` variables (varIDs or names; None: every variable) when
        the variables in ``given`` (varID or name -> expression or number) take those values;
        inputs not given take their ``initialValue``."""
        values = {self.var_id(k): v for k, v in given.items()}
        keys = list(self.variables) if wanted is None else [self.var_id(k) for k in wanted]
        done: dict = {}
        for k in keys:
            self._value(k, values, done, ())
        return {k: done[k] for k in keys}

    def _value(self, key: str, given: dict, done: dict, path: tuple):
        if key in done:
            return done[key]
        if key in path:
            cycle = " -> ".join((*path[path.index(key) :], key))
            raise DaveMLError(
                f"{self.source}: <variableDef varID='{key}'>", f"depends on itself ({cycle})"
            )
        v = self.variables[key]
        where = f"{self.source}: <variableDef varID='{key}'>"
        path = (*path, key)

        def value_of(ref: str):
            if ref not in self.variables:
                raise DaveMLError(where, f"<ci>{ref}</ci> names no variableDef")
            return self._value(ref, given, done, path)

        if key in given:
            out = given[key]
        elif v.calculation is not None:
            out = compile_math(v.calculation, value_of, where)
        elif key in self.functions:
            fn = self.functions[key]
            out = fn.lookup([value_of(i) for i in fn.inputs])
        elif v.initial is not None:
            out = v.initial
        elif v.is_input:
            raise DaveMLError(where, "is an input with no initialValue: give it a value")
        else:
            raise DaveMLError(
                where, "has no calculation, no function and no initialValue: it has no value"
            )
        if v.min_value is not None:
            out = ca.fmax(out, v.min_value)
        if v.max_value is not None:
            out = ca.fmin(out, v.max_value)
        done[key] = out
        return out

    def function(self, inputs=None, outputs=None, name: str | None = None) -> ca.Function:
        """``f(inputs...) -> outputs...`` (varIDs or names; defaults: the declared inputs and
        outputs) as a CasADi SX function, one scalar per argument."""
        ins = [self.var_id(k) for k in (self.inputs if inputs is None else inputs)]
        outs = [self.var_id(k) for k in (self.outputs if outputs is None else outputs)]
        syms = [ca.SX.sym(k) for k in ins]
        exprs = self.symbolic(dict(zip(ins, syms)), outs)
        return ca.Function(
            name or _identifier(Path(self.source).stem),
            syms,
            [ca.SX(exprs[k]) for k in outs],
            ins,
            outs,
            {"allow_duplicate_io_names": True},  # an input may also be asked for as an output
        )

    def evaluate(self, given: dict, wanted=None) -> dict[str, float]:
        """Numbers of ``wanted`` variables (None: all) at the numbers in ``given``."""
        keys = [self.var_id(k) for k in given]
        want = list(self.variables) if wanted is None else [self.var_id(k) for k in wanted]
        fn = self.function(keys, want, name="evaluate")
        res = fn(*[float(given[k]) for k in given])
        res = res if isinstance(res, (list, tuple)) else [res]
        return {k: float(r) for k, r in zip(want, res)}

    @cached_property
    def check_function(self) -> ca.Function:
        """Every variable as a function of the declared inputs (for the check cases)."""
        return self.function(self.inputs, list(self.variables), name="check")


def _identifier(text: str) -> str:
    out = "".join(c if c.isalnum() else "_" for c in text)
    return out if out and out[0].isalpha() else f"m_{out}"


# ------------------------------------------------------------------------------------ parsing
def read(path: str | Path) -> DaveModel:
    """Parse the DAVE-ML file at ``path`` (``.gz`` read through gzip)."""
    path = Path(path)
    source = path.name
    try:
        raw = gzip.decompress(path.read_bytes()) if path.suffix == ".gz" else path.read_bytes()
    except OSError as exc:
        raise DaveMLError(source, f"cannot be read ({exc.strerror or exc})") from None
    return parse(raw, source.removesuffix(".gz"))


def parse(text: bytes | str, source: str = "<string>") -> DaveModel:
    """Parse DAVE-ML ``text``; ``source`` names it in messages."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise DaveMLError(source, f"is not well-formed XML ({exc})") from None
    if local(root.tag) != "DAVEfunc":
        raise DaveMLError(source, f"root element is <{local(root.tag)}>, not <DAVEfunc>")
    header = _child(root, "fileHeader")
    title = header.get("name", "") if header is not None else ""
    variables = _variables(root, source)
    bps = _breakpoints(root, source)
    gtables = {
        t.get("gtID"): t for t in _children(root, "griddedTableDef") if t.get("gtID") is not None
    }
    utables = {
        t.get("utID"): t for t in _children(root, "ungriddedTableDef") if t.get("utID") is not None
    }
    functions = [
        _function(f, source, variables, bps, gtables, utables) for f in _children(root, "function")
    ]
    seen: dict[str, str] = {}
    for fn in functions:
        where = f"{source}: <function name='{fn.name}'>"
        if fn.output in seen:
            raise DaveMLError(where, f"sets {fn.output!r}, which function {seen[fn.output]!r} sets")
        if variables[fn.output].calculation is not None:
            raise DaveMLError(where, f"sets {fn.output!r}, which has a calculation of its own")
        seen[fn.output] = fn.name
    checks = _checks(root, source, variables)
    return DaveModel(source, variables, functions, checks, title)


def _variables(root, source: str) -> dict[str, Variable]:
    out: dict[str, Variable] = {}
    for elem in _children(root, "variableDef"):
        vid = elem.get("varID")
        where = f"{source}: <variableDef name='{elem.get('name', '?')}'>"
        if not vid:
            raise DaveMLError(where, "has no varID")
        where = f"{source}: <variableDef varID='{vid}'>"
        if vid in out:
            raise DaveMLError(where, "is defined twice")
        if elem.get("units") is None:
            raise DaveMLError(where, "has no units attribute (S-119 requires one)")
        calc = _child(elem, "calculation")
        math_elem = None
        if calc is not None:
            math_elem = _child(calc, "math")
            if math_elem is None:
                raise DaveMLError(where, "<calculation> holds no <math> element")
        out[vid] = Variable(
            var_id=vid,
            name=elem.get("name", vid),
            units=elem.get("units", ""),
            sign=elem.get("sign"),
            initial=_opt_float(elem, "initialValue", where),
            min_value=_opt_float(elem, "minValue", where),
            max_value=_opt_float(elem, "maxValue", where),
            is_input=_child(elem, "isInput") is not None,
            is_output=_child(elem, "isOutput") is not None,
            description=_describe(elem),
            calculation=math_elem,
        )
    return out


def _breakpoints(root, source: str) -> dict[str, tuple[str, tuple[float, ...]]]:
    out = {}
    for elem in _children(root, "breakpointDef"):
        bid = elem.get("bpID")
        where = f"{source}: <breakpointDef bpID='{bid}'>"
        if not bid:
            raise DaveMLError(
                f"{source}: <breakpointDef name='{elem.get('name', '?')}'>", "no bpID"
            )
        vals_elem = _child(elem, "bpVals")
        if vals_elem is None:
            raise DaveMLError(where, "has no <bpVals>")
        vals = _floats("".join(vals_elem.itertext()), where)
        _check_axis(vals, where)
        out[bid] = (elem.get("units", ""), tuple(vals))
    return out


def _check_axis(vals, where: str) -> None:
    if len(vals) < 2:
        raise DaveMLError(where, f"needs at least two breakpoints, has {len(vals)}")
    if any(b <= a for a, b in zip(vals, vals[1:])):
        raise DaveMLError(where, "breakpoints must increase strictly")


def _rule(ref, where: str) -> AxisRule:
    extrapolate = ref.get("extrapolate", "neither")
    interpolate = ref.get("interpolate", "linear")
    if extrapolate not in EXTRAPOLATE:
        raise DaveMLError(
            where, f"extrapolate={extrapolate!r}; use one of {', '.join(EXTRAPOLATE)}"
        )
    if interpolate not in INTERPOLATE:
        raise DaveMLError(
            where,
            f"interpolate={interpolate!r} is not supported (supported: {', '.join(INTERPOLATE)})",
        )
    lo, hi = _opt_float(ref, "min", where), _opt_float(ref, "max", where)
    if lo is not None and hi is not None and lo > hi:
        raise DaveMLError(where, f"min={lo:g} is above max={hi:g}")
    return AxisRule(extrapolate, interpolate, lo, hi)


def _function(elem, source, variables, bps, gtables, utables) -> TableFunction:
    name = elem.get("name", "?")
    where = f"{source}: <function name='{name}'>"

    def known(vid, what):
        if vid not in variables:
            raise DaveMLError(where, f"{what} varID {vid!r} names no variableDef")
        return vid

    dep = _child(elem, "dependentVarRef")
    pts = _children(elem, "independentVarPts")
    if pts:  # the simple form: breakpoints and values inline
        dvp = _child(elem, "dependentVarPts")
        if dvp is None:
            raise DaveMLError(where, "has <independentVarPts> but no <dependentVarPts>")
        inputs = tuple(known(p.get("varID"), "<independentVarPts>") for p in pts)
        axes = []
        for p in pts:
            vals = _floats("".join(p.itertext()), where)
            _check_axis(vals, f"{where} <independentVarPts varID='{p.get('varID')}'>")
            axes.append(tuple(vals))
        data = _floats("".join(dvp.itertext()), where)
        out = known(dvp.get("varID"), "<dependentVarPts>")
        return TableFunction(
            name, inputs, tuple(_rule(p, where) for p in pts), out, tuple(axes),
            _shaped(data, axes, where),
        )  # fmt: skip
    refs = _children(elem, "independentVarRef")
    if dep is None or not refs:
        raise DaveMLError(where, "needs <independentVarRef>s and a <dependentVarRef>")
    inputs = tuple(known(r.get("varID"), "<independentVarRef>") for r in refs)
    rules = tuple(_rule(r, f"{where} <independentVarRef varID='{r.get('varID')}'>") for r in refs)
    out = known(dep.get("varID"), "<dependentVarRef>")
    defn = _child(elem, "functionDefn")
    if defn is None:
        raise DaveMLError(where, "has no <functionDefn>")
    table = None
    for kind in ("griddedTableDef", "griddedTableRef", "ungriddedTableDef", "ungriddedTableRef"):
        found = _child(defn, kind)
        if found is None:
            continue
        if kind == "griddedTableRef":
            gid = found.get("gtID")
            if gid not in gtables:
                raise DaveMLError(where, f"<griddedTableRef gtID='{gid}'> names no griddedTableDef")
            found, kind = gtables[gid], "griddedTableDef"
        elif kind == "ungriddedTableRef":
            uid = found.get("utID")
            if uid not in utables:
                raise DaveMLError(
                    where, f"<ungriddedTableRef utID='{uid}'> names no ungriddedTableDef"
                )
            found, kind = utables[uid], "ungriddedTableDef"
        table = (kind, found)
        break
    if table is None:
        raise DaveMLError(where, "<functionDefn> holds no table (gridded or ungridded)")
    kind, t = table
    if kind == "ungriddedTableDef":
        tw = f"{source}: <ungriddedTableDef utID='{t.get('utID', '?')}'>"
        rows = [_floats("".join(p.itertext()), tw) for p in _children(t, "dataPoint")]
        if len(rows) < len(inputs) + 1:
            raise DaveMLError(tw, f"needs at least {len(inputs) + 1} dataPoints, has {len(rows)}")
        bad = [i for i, r in enumerate(rows) if len(r) != len(inputs) + 1]
        if bad:
            raise DaveMLError(
                tw,
                f"dataPoint {bad[0] + 1} has {len(rows[bad[0]])} numbers; each needs "
                f"{len(inputs) + 1} ({len(inputs)} inputs and the value)",
            )
        return TableFunction(name, inputs, rules, out, points=np.array(rows))
    tw = f"{source}: <griddedTableDef gtID='{t.get('gtID', '?')}'>"
    brefs = _child(t, "breakpointRefs")
    if brefs is None:
        raise DaveMLError(tw, "has no <breakpointRefs>")
    axes = []
    for b in _children(brefs, "bpRef"):
        bid = b.get("bpID")
        if bid not in bps:
            raise DaveMLError(tw, f"<bpRef bpID='{bid}'> names no breakpointDef")
        axes.append(bid)
    if len(axes) != len(inputs):
        raise DaveMLError(
            where, f"has {len(inputs)} independentVarRefs but its table has {len(axes)} axes"
        )
    for vid, bid in zip(inputs, axes):
        bp_units, var_units = bps[bid][0], variables[vid].units
        if bp_units and var_units and bp_units != var_units:
            raise DaveMLError(
                where,
                f"breakpoints {bid!r} are in {bp_units!r} but input {vid!r} is in {var_units!r}",
            )
    dt = _child(t, "dataTable")
    if dt is None:
        raise DaveMLError(tw, "has no <dataTable>")
    values = [bps[b][1] for b in axes]
    return TableFunction(
        name, inputs, rules, out, tuple(values),
        _shaped(_floats("".join(dt.itertext()), tw), values, tw),
    )  # fmt: skip


def _shaped(data: list[float], axes, where: str) -> np.ndarray:
    shape = tuple(len(a) for a in axes)
    if len(data) != math.prod(shape):
        raise DaveMLError(
            where,
            f"holds {len(data)} values; its breakpoints ({' x '.join(map(str, shape))}) need "
            f"{math.prod(shape)}",
        )
    return np.array(data, dtype=float).reshape(shape)  # last breakpoint fastest (S-119)


def _checks(root, source: str, variables: dict) -> list[StaticShot]:
    cd = _child(root, "checkData")
    if cd is None:
        return []
    by_name = {v.name: k for k, v in variables.items()}
    shots = []
    for shot in _children(cd, "staticShot"):
        sname = shot.get("name", "?")
        where = f"{source}: <staticShot name='{sname}'>"

        def signals(group, with_tol, where=where):
            out = []
            if group is None:
                return out
            for s in _children(group, "signal"):
                key = (s.findtext("{*}varID") or s.findtext("{*}signalID") or "").strip()
                sname_ = (s.findtext("{*}signalName") or "").strip()
                vid = key or by_name.get(sname_)
                if vid not in variables:
                    raise DaveMLError(
                        where, f"signal {(key or sname_)!r} names no variableDef (varID or name)"
                    )
                units = s.findtext("{*}signalUnits")
                if units is not None and units.strip() != variables[vid].units:
                    raise DaveMLError(
                        where,
                        f"signal {(sname_ or vid)!r} is given in {units.strip()!r} but its "
                        f"variableDef declares {variables[vid].units!r}",
                    )
                value = _floats(s.findtext("{*}signalValue"), where)
                if len(value) != 1:
                    raise DaveMLError(where, f"signal {(sname_ or vid)!r} needs one signalValue")
                tol = None
                if with_tol:
                    t = s.findtext("{*}tol")
                    if t is None:
                        raise DaveMLError(where, f"output {(sname_ or vid)!r} has no <tol>")
                    tol = _floats(t, where)[0]
                out.append(Signal(vid, value[0], tol))
            return out

        shots.append(
            StaticShot(
                name=sname,
                inputs=tuple(signals(_child(shot, "checkInputs"), False)),
                outputs=tuple(signals(_child(shot, "checkOutputs"), True)),
                internal=tuple(signals(_child(shot, "internalValues"), False)),
            )
        )
    return shots
