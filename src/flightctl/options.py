"""Typed options: enums inside the library, strings only at the CLI and TOML edge.

Every option of flightctl that chooses among named alternatives (speed mode, control mode,
adaptive form, network inputs, ...) is an ``Option`` enum whose values are the names accepted at
the edge. ``Option.parse`` turns such a name into the enum once, with a one-line error that lists
the accepted names.
"""

from __future__ import annotations

from enum import Enum


class Option(Enum):
    """Base of flightctl's option enums: ``value`` is the name used at the CLI and in TOML."""

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The accepted names, in declaration order."""
        return tuple(m.value for m in cls)

    @classmethod
    def parse(cls, value, what: str | None = None):
        """The member called ``value`` (a member passes through); ``ValueError`` otherwise."""
        if isinstance(value, cls):
            return value
        for m in cls:
            if m.value == value:
                return m
        label = what or cls.__name__
        raise ValueError(f"unknown {label} {value!r}: use one of {', '.join(cls.names())}")

    def __str__(self) -> str:
        return self.value
