"""How the costs of the training samples are combined: their mean, CVaR or maximum.

``Objective.parse("mean" | "cvar:0.9" | "max")``. For the solver, ``max`` and ``cvar`` are
written in epigraph form (smooth constraints, exact gradients; ``flightctl.tuning.solver``);
``value`` and ``weights`` give the aggregate itself and the weights w_i of its (sub)gradient
sum_i w_i grad J_i at given costs.

CVaR_alpha is the mean of the worst (1 - alpha) fraction of the costs (Rockafellar & Uryasev
2000): with m = (1 - alpha) N, the k = floor(m) largest costs count fully and the next one by
m - k; when m < 1 it is the largest cost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

KINDS = ("mean", "cvar", "max")


@dataclass(frozen=True)
class Objective:
    """An aggregate of the per-sample costs."""

    kind: str = "mean"
    """mean, cvar or max"""
    alpha: float = 0.9
    """the CVaR level (cvar only): the mean of the worst 1 - alpha of the samples"""

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"objective {self.kind!r}: use mean, cvar:ALPHA or max")
        if self.kind == "cvar" and not (0.0 < self.alpha < 1.0):
            raise ValueError(f"objective cvar:{self.alpha:g}: ALPHA must be in (0, 1)")

    @staticmethod
    def parse(text: str) -> Objective:
        """``mean``, ``max`` or ``cvar:ALPHA`` with 0 < ALPHA < 1 (one-line ``ValueError``)."""
        text = str(text).strip()
        if text in ("mean", "max"):
            return Objective(text)
        head, sep, tail = text.partition(":")
        if head == "cvar" and sep:
            try:
                alpha = float(tail)
            except ValueError:
                alpha = math.nan
            if 0.0 < alpha < 1.0:
                return Objective("cvar", alpha)
            raise ValueError(f"objective {text!r}: cvar:ALPHA needs 0 < ALPHA < 1, e.g. cvar:0.9")
        raise ValueError(f"objective {text!r}: use mean, cvar:ALPHA (e.g. cvar:0.9) or max")

    def __str__(self) -> str:
        return f"cvar:{self.alpha:g}" if self.kind == "cvar" else self.kind

    def weights(self, costs) -> np.ndarray:
        """w_i >= 0, sum 1: the aggregate's (sub)gradient is sum_i w_i grad J_i."""
        j = np.asarray(costs, dtype=float)
        n = j.size
        w = np.zeros(n)
        if self.kind == "mean":
            w[:] = 1.0 / n
        elif self.kind == "max":
            w[int(np.argmax(j))] = 1.0
        else:
            m = (1.0 - self.alpha) * n
            order = np.argsort(-j, kind="stable")
            k = int(math.floor(m + 1e-12))
            w[order[: min(k, n)]] = 1.0 / m
            if k < n and m - k > 1e-12:
                w[order[k]] = (m - k) / m
        return w

    def value(self, costs) -> float:
        """The aggregate of ``costs``."""
        j = np.asarray(costs, dtype=float)
        return float(np.dot(self.weights(j), j))

    def tail_size(self, n: int) -> float:
        """m = (1 - alpha) n for cvar (the tail mass in samples)."""
        return (1.0 - self.alpha) * n


__all__ = ["KINDS", "Objective"]
