"""The short campaign the environment tests draw their episodes from."""

from __future__ import annotations


def short_campaign(duration_s: float = 0.4) -> str:
    """A campaign spec of the paper's manoeuvre cut to ``duration_s`` (0.4 s: 80 plant steps,
    20 agent steps), with initial-state dispersions, an elevator loss and Table 1 sized errors
    of the moment model."""
    return f"""
[campaign]
name = "short"
runs = 10
seed = 7
controllers = ["backstepping"]
[scenario]
source = "paper"
duration_s = {duration_s}
[uncertainty]
alpha0_deg = {{ distribution = "normal", std = 0.5 }}
phi0_deg = {{ distribution = "normal", std = 2.0 }}
q0_dps = {{ distribution = "normal", std = 2.0 }}
elevator_loss_rel = {{ distribution = "uniform", low = 0.0, high = 0.2 }}
[uncertainty.moment_factors]
distribution = "table1"
scale = 1.0
signs = "random"
magnitude = "uniform"
"""
