"""MathML-2 content markup (the ``calculation`` elements of DAVE-ML) compiled to CasADi.

``compile_math`` turns a ``<math>`` element into an expression of the values of the variables
it names (``<ci>``): arithmetic (plus, minus, times, divide, power, root, abs, floor, ceiling,
quotient, rem), exponentials and logarithms, trigonometry and its inverses, min and max,
comparisons and logic (true is 1, false 0), ``piecewise`` (the first piece whose condition
holds; ``otherwise`` else) and DAVE-ML's ``atan2`` csymbol. Anything else is a one-line
``DaveMLError`` naming the element.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import casadi as ca

from flightctl.model.daveml.errors import DaveMLError, local

ATAN2_URL = "http://daveml.org/function_spaces.html#atan2"
"""DAVE-ML's csymbol for the two-argument arctangent, atan2(y, x)"""

_UNARY: dict[str, Callable] = {
    "abs": ca.fabs,
    "exp": ca.exp,
    "ln": ca.log,
    "floor": ca.floor,
    "ceiling": ca.ceil,
    "sin": ca.sin,
    "cos": ca.cos,
    "tan": ca.tan,
    "sec": lambda x: 1.0 / ca.cos(x),
    "csc": lambda x: 1.0 / ca.sin(x),
    "cot": lambda x: 1.0 / ca.tan(x),
    "arcsin": ca.asin,
    "arccos": ca.acos,
    "arctan": ca.atan,
    "sinh": ca.sinh,
    "cosh": ca.cosh,
    "tanh": ca.tanh,
    "not": ca.logic_not,
}
_BINARY: dict[str, Callable] = {
    "divide": lambda a, b: a / b,
    "power": lambda a, b: a**b,
    "quotient": lambda a, b: ca.sign(a / b) * ca.floor(ca.fabs(a / b)),
    "rem": lambda a, b: a - b * ca.sign(a / b) * ca.floor(ca.fabs(a / b)),
    "neq": ca.ne,
}
_CHAIN: dict[str, Callable] = {
    "eq": ca.eq,
    "lt": ca.lt,
    "gt": ca.gt,
    "leq": ca.le,
    "geq": ca.ge,
}
_KNOWN = {
    *_UNARY, *_BINARY, *_CHAIN, "plus", "minus", "times", "max", "min", "and", "or", "xor",
    "root", "log",
}  # fmt: skip
_CONSTANTS = {"pi": math.pi, "exponentiale": math.e, "true": 1.0, "false": 0.0}


def compile_math(math_elem, value_of: Callable[[str], object], where: str):
    """The expression of a ``<math>`` element; ``value_of(varID)`` gives each ``<ci>``."""
    children = list(math_elem)
    if len(children) != 1:
        raise DaveMLError(where, f"<math> must hold one expression, found {len(children)}")
    return _expr(children[0], value_of, where)


def _number(text: str | None, where: str) -> float:
    try:
        return float((text or "").strip())
    except ValueError:
        raise DaveMLError(where, f"<cn> holds {text!r}, which is not a number") from None


def _cn(elem, where: str) -> float:
    kind = elem.get("type", "real")
    if kind in ("e-notation", "rational"):
        parts = [elem.text or ""] + [c.tail or "" for c in elem if local(c.tag) == "sep"]
        if len(parts) != 2:
            raise DaveMLError(where, f"<cn type='{kind}'> needs two parts separated by <sep/>")
        a, b = _number(parts[0], where), _number(parts[1], where)
        return a * 10.0**b if kind == "e-notation" else a / b
    if kind not in ("real", "integer", "double"):
        raise DaveMLError(where, f"<cn type='{kind}'> is not supported")
    return _number(elem.text, where)


def _expr(elem, value_of, where: str):
    tag = local(elem.tag)
    if tag == "cn":
        return _cn(elem, where)
    if tag == "ci":
        return value_of((elem.text or "").strip())
    if tag in _CONSTANTS:
        return _CONSTANTS[tag]
    if tag == "piecewise":
        return _piecewise(elem, value_of, where)
    if tag == "apply":
        return _apply(elem, value_of, where)
    raise DaveMLError(where, f"MathML element <{tag}> is not supported")


def _piecewise(elem, value_of, where: str):
    pieces, otherwise = [], None
    for child in elem:
        kind = local(child.tag)
        if kind == "piece":
            parts = list(child)
            if len(parts) != 2:
                raise DaveMLError(where, "<piece> must hold a value and a condition")
            pieces.append(parts)
        elif kind == "otherwise":
            parts = list(child)
            if len(parts) != 1:
                raise DaveMLError(where, "<otherwise> must hold one value")
            otherwise = parts[0]
        else:
            raise DaveMLError(where, f"<piecewise> may hold <piece> and <otherwise>, not <{kind}>")
    if not pieces:
        raise DaveMLError(where, "<piecewise> has no <piece>")
    # MathML leaves the value undefined when no condition holds and there is no otherwise.
    result = _expr(otherwise, value_of, where) if otherwise is not None else math.nan
    for value, cond in reversed(pieces):
        result = ca.if_else(_expr(cond, value_of, where), _expr(value, value_of, where), result)
    return result


def _apply(elem, value_of, where: str):
    children = list(elem)
    if not children:
        raise DaveMLError(where, "<apply> is empty")
    op_elem, arg_elems = children[0], children[1:]
    op = local(op_elem.tag)
    if op == "piecewise" and not arg_elems:
        return _piecewise(op_elem, value_of, where)  # <apply><piecewise/></apply>, as files write
    if op not in _KNOWN and op != "csymbol":
        raise DaveMLError(where, f"MathML operator <{op}> is not supported")
    qualifiers = {"degree", "logbase"}
    quals = {local(c.tag): c for c in arg_elems if local(c.tag) in qualifiers}
    args = [_expr(c, value_of, where) for c in arg_elems if local(c.tag) not in qualifiers]

    def need(n: int):
        if len(args) != n:
            raise DaveMLError(where, f"<{op}> takes {n} argument(s), got {len(args)}")

    if op == "csymbol":
        url = op_elem.get("definitionURL", "")
        if url != ATAN2_URL and (op_elem.text or "").strip() != "atan2":
            raise DaveMLError(where, f"csymbol {url or op_elem.text!r} is not supported")
        need(2)
        return ca.atan2(args[0], args[1])
    if op == "plus":
        return _sum(args) if args else 0.0
    if op == "minus":
        if len(args) == 1:
            return -args[0]
        need(2)
        return args[0] - args[1]
    if op == "times":
        out = 1.0
        for a in args:
            out = out * a
        return out
    if op in ("max", "min"):
        if not args:
            raise DaveMLError(where, f"<{op}> needs at least one argument")
        fn = ca.fmax if op == "max" else ca.fmin
        out = args[0]
        for a in args[1:]:
            out = fn(out, a)
        return out
    if op in ("and", "or", "xor"):
        if len(args) < 2:
            raise DaveMLError(where, f"<{op}> needs at least two arguments")
        out = args[0]
        for a in args[1:]:
            if op == "and":
                out = ca.logic_and(out, a)
            elif op == "or":
                out = ca.logic_or(out, a)
            else:
                out = ca.ne(ca.ne(out, 0), ca.ne(a, 0))
        return out
    if op in _CHAIN:
        if len(args) < 2:
            raise DaveMLError(where, f"<{op}> needs at least two arguments")
        out = _CHAIN[op](args[0], args[1])
        for a, b in zip(args[1:], args[2:]):
            out = ca.logic_and(out, _CHAIN[op](a, b))
        return out
    if op == "root":
        need(1)
        degree = _degree(quals.get("degree"), value_of, where, default=2.0)
        return args[0] ** (1.0 / degree)
    if op == "log":
        need(1)
        base = _degree(quals.get("logbase"), value_of, where, default=10.0)
        return ca.log(args[0]) / ca.log(base)
    if op in _UNARY:
        need(1)
        return _UNARY[op](args[0])
    if op in _BINARY:
        need(2)
        return _BINARY[op](args[0], args[1])
    raise DaveMLError(where, f"MathML operator <{op}> is not supported")


def _degree(qual, value_of, where: str, default: float):
    if qual is None:
        return default
    parts = list(qual)
    if len(parts) != 1:
        raise DaveMLError(where, f"<{local(qual.tag)}> must hold one value")
    return _expr(parts[0], value_of, where)


def _sum(args):
    out = args[0]
    for a in args[1:]:
        out = out + a
    return out
