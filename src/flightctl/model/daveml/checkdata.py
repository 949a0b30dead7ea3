"""Run a DAVE-ML file's own static check cases (``checkData``) against the compiled model."""

from __future__ import annotations

from dataclasses import dataclass

from flightctl.model.daveml.reader import DaveModel


@dataclass(frozen=True)
class CheckResult:
    """One checked value of one check case."""

    shot: str
    """the staticShot's name"""
    var_id: str
    """the variable checked"""
    got: float
    """the compiled model's value"""
    want: float
    """the file's value"""
    tol: float
    """the allowed |got - want|: the signal's ``tol``; for an internal value, the largest
    output tolerance of its shot (internal values carry none of their own)"""
    internal: bool
    """an ``internalValues`` entry (not a declared output)"""

    @property
    def passed(self) -> bool:
        """|got - want| <= tol"""
        return abs(self.got - self.want) <= self.tol


def run_checks(model: DaveModel, internal: bool = True) -> list[CheckResult]:
    """Every output (and, with ``internal``, every internal value) of every static shot."""
    fn = model.check_function
    names = list(model.variables)
    out = []
    for shot in model.checks:
        given = {s.var_id: s.value for s in shot.inputs}
        args = []
        for k in model.inputs:
            v = model.variables[k]
            args.append(given[k] if k in given else v.initial)
        res = fn(*args)
        values = dict(zip(names, [float(r) for r in (res if isinstance(res, tuple) else [res])]))
        tols = [s.tol for s in shot.outputs]
        shot_tol = max(tols) if tols else 0.0
        for s in shot.outputs:
            out.append(CheckResult(shot.name, s.var_id, values[s.var_id], s.value, s.tol, False))
        if internal:
            for s in shot.internal:
                out.append(
                    CheckResult(shot.name, s.var_id, values[s.var_id], s.value, shot_tol, True)
                )
    return out
