"""``campaigns.replay.worst_runs``: the ranking the replays of ``--acmi-samples`` follow."""

from __future__ import annotations

import math

import pytest

from flightctl.campaigns.replay import worst_runs

NAN = math.nan


def _table(rows):
    keys = (
        "sample",
        "controller",
        "diverged",
        "diverged_at_s",
        "max_abs_error_alpha_deg",
        "max_abs_error_beta_deg",
        "max_abs_error_phi_deg",
    )
    return {k: [r[i] for r in rows] for i, k in enumerate(keys)}


ROWS = [
    (0, "backstepping", False, NAN, 1.0, 0.1, 2.0),  # worst channel 2.0
    (0, "adaptive", False, NAN, 0.5, 3.0, 0.2),  # 3.0 (beta)
    (1, "backstepping", True, 4.5, NAN, NAN, NAN),  # diverged late
    (1, "adaptive", True, 0.7, 50.0, 1.0, 1.0),  # diverged early
    (2, "backstepping", False, NAN, 2.0, 0.0, 0.0),  # ties with sample 0 backstepping
    (2, "adaptive", False, NAN, 0.1, 0.1, 0.1),
]


def test_diverged_first_then_the_largest_error():
    ranked = worst_runs(_table(ROWS), 6, ["backstepping", "adaptive"])
    assert ranked == [
        (1, "adaptive"),
        (1, "backstepping"),
        (0, "adaptive"),
        (0, "backstepping"),
        (2, "backstepping"),
        (2, "adaptive"),
    ]
    assert worst_runs(_table(ROWS), 2, ["backstepping", "adaptive"]) == ranked[:2]
    assert worst_runs(_table(ROWS), 0) == []


@pytest.mark.parametrize("k", [-1, 7, 2.5])
def test_k_out_of_range(k):
    with pytest.raises(ValueError, match="0..6"):
        worst_runs(_table(ROWS), k)


SENSED_SPEC = """
[campaign]
name = "sensed"
runs = 2
seed = 31
controllers = ["backstepping"]
chunk_runs = 2
[scenario]
source = "paper"
duration_s = 2.0
[plant]
actuators = true
control_mode = "sampled"
[sensors]
noise_rates_dps_rthz = 0.021
noise_air_angles_deg_rthz = 0.014
"""


def test_a_refly_of_a_campaign_with_sensors_flies_the_samples_own_noise():
    """Each sample has its own noise seed: the re-flown run must be the recorded run, and the
    two samples' runs must differ (a replay with the base setup's noise would make them equal)."""
    from flightctl.campaigns import batch
    from flightctl.campaigns.columns import metric_row
    from flightctl.campaigns.plan import prepare
    from flightctl.campaigns.replay import refly
    from flightctl.campaigns.spec import from_text
    from flightctl.metrics.tracking import summary

    plan = prepare(from_text(SENSED_SPEC))
    cols = batch.compute_chunk(plan, 0, 1, batch.BatchCache(), lyapunov=False)
    again = [metric_row(summary(refly(plan, s, "backstepping")), None) for s in (0, 1)]
    for s in (0, 1):
        for m in ("max_abs_error_alpha_deg", "max_abs_error_phi_deg", "rms_surface_rate_dps"):
            assert again[s][m] == cols[m][s], (s, m)
    assert again[0]["max_abs_error_alpha_deg"] != again[1]["max_abs_error_alpha_deg"]
