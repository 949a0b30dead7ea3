"""Distributions of a campaign spec: the records, their declared keys and their parsing.

A distribution is an inline table of the spec::

    { distribution = "fixed",   value = 0.0 }
    { distribution = "uniform", low = -0.1, high = 0.1 }
    { distribution = "normal",  mean = 0.0, std = 0.05, clip_sigma = 3.0 }   # truncated

and the 13 moment-coefficient factors also accept ``distribution = "table1"`` (Table 1
magnitudes, optionally scaled, with random or positive signs) and ``"none"``, with
per-coefficient sub-tables that replace the distribution for one coefficient. The keys of each
kind are declared once (``DISTRIBUTION_KEYS``) and checked by ``flightctl.validation``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from flightctl.data import load
from flightctl.uncertainty.modeling_error import (
    CONTROL_DERIVATIVES,
    MOMENT_COEFFICIENTS,
    check_factor,
)
from flightctl.validation import (
    MISSING,
    Interval,
    Key,
    Options,
    Table,
    check,
    check_table,
    fail,
    show,
)

KINDS = ("fixed", "uniform", "normal")
"""distribution kinds of a scalar uncertainty"""
FACTOR_KINDS = ("none", *KINDS, "table1")
"""distribution kinds of the moment-coefficient factors"""
SIGNS = ("random", "positive")
MAGNITUDES = ("exact", "uniform")

_NUMBER = Interval(float)
_POSITIVE = Interval(float, 0, None, closed="neither")

DISTRIBUTION_KEYS: dict[str, dict[str, Key]] = {
    "none": {},
    "fixed": {"value": Key(_NUMBER)},
    "uniform": {"low": Key(_NUMBER), "high": Key(_NUMBER)},
    "normal": {
        "mean": Key(_NUMBER, 0.0),
        "std": Key(Interval(float, 0, None)),
        "clip_sigma": Key(_POSITIVE, 3.0),
    },
    "table1": {
        "scale": Key(_POSITIVE, 1.0),
        "signs": Key(Options(SIGNS), "random"),
        "magnitude": Key(Options(MAGNITUDES), "exact"),
    },
}
"""the keys of each distribution kind, besides ``distribution`` itself"""

DISTRIBUTION = Table('a distribution table such as { distribution = "normal", std = 0.1 }')
"""the constraint of a key whose value is a distribution"""

MOMENT_FACTOR_KEYS = {name: Key(DISTRIBUTION, None) for name in MOMENT_COEFFICIENTS}
"""[uncertainty.moment_factors]: besides a distribution's keys, a sub-table per coefficient
whose distribution replaces that of the table for that coefficient"""


@dataclass(frozen=True)
class Distribution:
    """One scalar distribution (the ``table1`` kind only for moment factors)."""

    kind: str
    """"fixed", "uniform", "normal" (truncated at ``clip_sigma``), "table1" or "none" """
    value: float = 0.0
    low: float = 0.0
    high: float = 0.0
    mean: float = 0.0
    std: float = 0.0
    clip_sigma: float = 3.0
    scale: float = 1.0
    """table1: magnitude = scale * Table-1 percent / 100"""
    signs: str = "random"
    """table1: "random" (+-1 with equal odds where the negative factor is admissible) or
    "positive" """
    magnitude: str = "exact"
    """table1: "exact" (the scaled Table-1 magnitude) or "uniform" (U(0, 1) times it)"""

    def support(self, table1_mag: float = 0.0, negative: bool = False) -> tuple[float, float]:
        """[lo, hi] of the values this distribution can produce."""
        if self.kind == "none":
            return 0.0, 0.0
        if self.kind == "fixed":
            return self.value, self.value
        if self.kind == "uniform":
            return self.low, self.high
        if self.kind == "normal":
            half = self.clip_sigma * self.std
            return self.mean - half, self.mean + half
        lo = 0.0 if self.magnitude == "uniform" else table1_mag
        return (-table1_mag if negative else lo), table1_mag

    def to_dict(self) -> dict:
        out = {"distribution": self.kind}
        for k in DISTRIBUTION_KEYS[self.kind]:
            out[k] = getattr(self, k)
        return out

    def varies(self) -> bool:
        if self.kind in ("none", "fixed"):
            return False
        if self.kind == "uniform":
            return self.high > self.low
        if self.kind == "normal":
            return self.std > 0
        return True


@dataclass(frozen=True)
class FactorSpec:
    """How the 13 moment-coefficient factors e_j (relative, Table 1 order) are drawn."""

    default: Distribution = field(default_factory=lambda: Distribution("none"))
    overrides: tuple[tuple[str, Distribution], ...] = ()
    """(coefficient, distribution) pairs replacing ``default`` for that coefficient"""

    def of(self, name: str) -> Distribution:
        return dict(self.overrides).get(name, self.default)

    def table1_magnitude(self, name: str) -> float:
        """|e_j| of the table1 kind for ``name`` (0 for other kinds)."""
        d = self.of(name)
        if d.kind != "table1":
            return 0.0
        return d.scale * float(load("lee_kim_2001_table1")["average_error_percent"][name]) / 100

    def random_sign(self, name: str) -> bool:
        """True when a table1 factor gets a random sign (its negative value is admissible)."""
        d = self.of(name)
        if d.kind != "table1" or d.signs != "random":
            return False
        try:
            check_factor(name, -self.table1_magnitude(name))
        except ValueError:
            return False
        return True

    def to_dict(self) -> dict:
        out = self.default.to_dict()
        for n, d in self.overrides:
            out[n] = d.to_dict()
        return out


def parse_distribution(
    where: str,
    table: dict,
    kinds: tuple[str, ...],
    default_kind: str = MISSING,
    extra: Mapping[str, Key] | None = None,
) -> Distribution:
    """The distribution of table ``where`` (its kind ``default_kind`` when the table gives
    none; ``MISSING``: the kind is required); ``extra``: further keys the table may hold."""
    kind = check(f"{where}.distribution", table.get("distribution", default_kind), Options(kinds))
    keys = {"distribution": Key(Options(kinds), default_kind), **DISTRIBUTION_KEYS[kind]}
    keys.update(extra or {})
    values = check_table(where, table, keys)
    d = Distribution(kind=kind, **{k: values[k] for k in DISTRIBUTION_KEYS[kind]})
    if kind == "uniform" and d.low > d.high:
        fail(f"{where}.high", f"a number >= low ({d.low:g})", show(d.high))
    if kind in ("uniform", "normal"):
        lo, hi = d.support()
        if not (math.isfinite(lo) and math.isfinite(hi) and math.isfinite(hi - lo)):
            fail(
                where,
                "a distribution whose values and range stay finite",
                f"one that spans {lo:g}..{hi:g} (overflows)",
            )
    return d


def distribution_in(where: str, table: dict, domain: Interval) -> Distribution:
    """A distribution table of a scalar quantity whose every value lies in ``domain``."""
    d = parse_distribution(where, table, KINDS, MISSING)
    lo, hi = d.support()
    if not (domain.contains(lo) and domain.contains(hi)):
        fail(
            where,
            f"a distribution with values in {domain.range_text()}",
            f"one that can give {lo:g}..{hi:g}",
        )
    return d


def quantity(where: str, value, domain: Interval) -> Distribution:
    """A number (fixed) or a distribution table of a quantity with values in ``domain``."""
    if isinstance(value, dict):
        return distribution_in(where, value, domain)
    return Distribution("fixed", value=check(where, value, domain))


def parse_factor_spec(table: dict) -> FactorSpec:
    where = "uncertainty.moment_factors"
    default = parse_distribution(where, table, FACTOR_KINDS, "none", MOMENT_FACTOR_KEYS)
    overrides = tuple(
        (n, parse_distribution(f"{where}.{n}", table[n], FACTOR_KINDS, MISSING))
        for n in MOMENT_COEFFICIENTS
        if n in table
    )
    spec = FactorSpec(default, overrides)
    for n in MOMENT_COEFFICIENTS:
        lo, hi = spec.of(n).support(spec.table1_magnitude(n), spec.random_sign(n))
        for v in (lo, hi):
            try:
                check_factor(n, v)
            except ValueError:
                control = n in CONTROL_DERIVATIVES
                fail(
                    f"{where}.{n}" if n in table else where,
                    f"a distribution of admissible factors for {n} "
                    f"(e > {-0.5 if control else -1:g})",
                    f"one that can give {v:g}, "
                    + (
                        "a factor range that flips a control derivative's sign"
                        if control
                        else f"a factor range that zeroes or flips {n}"
                    ),
                )
    return spec


__all__ = [
    "DISTRIBUTION",
    "DISTRIBUTION_KEYS",
    "FACTOR_KINDS",
    "KINDS",
    "MOMENT_FACTOR_KEYS",
    "Distribution",
    "FactorSpec",
    "distribution_in",
    "parse_distribution",
    "quantity",
    "parse_factor_spec",
]
