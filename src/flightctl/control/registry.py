"""The one list of controller names (filled in by the controller-interface refactor)."""

from __future__ import annotations

_NAMES = ["backstepping", "adaptive", "two-timescale"]


def names() -> tuple[str, ...]:
    """Registered controller names, in registration order."""
    return tuple(_NAMES)
