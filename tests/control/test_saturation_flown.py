"""Saturation protection flown: the hedge of the adaptive controller and the compensated errors
of adaptive CFB keep the weights bounded while the surfaces saturate.

The bank reversals at 350 ft/s that wind the paper's network up (|W-hat| from 0.49 to 56-79 at
the first saturation) are flown again with the protection; the margins come from the ablation
with the network off, flown beside them.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from flightctl.control.registry import make
from flightctl.model.actuators import Actuators, surface_limits_rad
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import scenario
from flightctl.sim.simulate import simulate
from flightctl.uncertainty.modeling_error import paper


def test_unsaturated_and_without_actuators_the_hedged_law_is_the_papers():
    """xi starts at zero and stays there while the surfaces follow the command: the hedged law
    flies the paper's manoeuvre (no saturation, no actuators) as the paper's law does."""
    paper_law = simulate(ClosedLoopConfig(controller=make("adaptive")), modeling_error=paper())
    hedged = simulate(
        ClosedLoopConfig(controller=make("adaptive", protection="hedged")), modeling_error=paper()
    )
    assert not hedged.diverged, hedged.reason
    np.testing.assert_allclose(hedged.states, paper_law.states, rtol=0, atol=1e-9)
    nw = make("adaptive").n_weights
    assert np.max(np.abs(hedged.controller_state[:, nw:])) < 1e-12


def _reversals(phi_deg: float, altitude_ft: float):
    """The library's bank-to-bank rolls at +-phi_deg, flown at 350 ft/s at the trim alpha (the
    library's scenario holds altitude with an outer loop; these tests judge the inner loop's
    saturation, so alpha is held at trim as the numbers in the docs were flown)."""
    sc = scenario("bank-to-bank")
    cmds = tuple(
        replace(c, alpha_deg="trim", phi_deg=float(np.sign(c.phi_deg)) * phi_deg)
        for c in sc.commands
    )
    return replace(sc, speed_fps=350.0, altitude_ft=altitude_ft, commands=cmds, loops=())


REVERSALS = [(30.0, 25000.0), (60.0, 5000.0)]
"""(bank angle, altitude): +-30 deg at 25,000 ft and +-60 deg at 5,000 ft saturate the
surfaces for seconds at 350 ft/s"""


@pytest.mark.parametrize("phi_deg,altitude_ft", REVERSALS, ids=["30deg-25kft", "60deg-5kft"])
def test_the_weights_stay_bounded_under_sustained_saturation(phi_deg, altitude_ft):
    """Exact model, actuators on. The paper's law (trained by z2) winds up: |W-hat| from 0.49
    to more than 40 and a bank error of more than 45 deg. Hedged, the weights stay at their
    initial norm and the law tracks as the network-off ablation does (within 10 %); adaptive
    CFB (trained by the compensated v2) keeps its weights bounded too."""
    act = Actuators()
    sc = _reversals(phi_deg, altitude_ft)
    lim = np.asarray(surface_limits_rad())

    def fly(ctrl):
        return simulate(ClosedLoopConfig(controller=ctrl, actuators=act), sc)

    paper_law, hedged = fly(make("adaptive")), fly(make("adaptive", protection="hedged"))
    off = fly(make("adaptive", network=False))
    w0 = paper_law.diagnostics["weight_norm"][0]
    # the surfaces do saturate for long
    saturated = np.mean(np.any(np.abs(off.deflections) >= 0.999 * lim, axis=1))
    assert saturated > 0.04, saturated
    assert np.max(paper_law.diagnostics["weight_norm"]) > 40 * w0
    assert np.degrees(np.max(np.abs(paper_law.tracking_error[:, 2]))) > 45.0
    assert not hedged.diverged, hedged.reason
    assert np.max(hedged.diagnostics["weight_norm"]) < 1.05 * w0
    e_hedged = np.max(np.abs(hedged.tracking_error[:, 2]))
    e_off = np.max(np.abs(off.tracking_error[:, 2]))
    assert abs(e_hedged - e_off) <= 0.1 * e_off, np.degrees([e_hedged, e_off])
    cfba = fly(make("command-filtered-adaptive", rate_filter_input="alpha1"))
    assert not cfba.diverged, cfba.reason
    w = cfba.diagnostics["weight_norm"]
    assert np.max(w) < 1.05 * w[0]


def test_with_the_table1_error_the_hedged_network_still_learns():
    """Protection must not switch learning off: with the Table 1 error and actuators, in the
    +-60 deg reversals, the hedged network cuts the bank error of the network-off ablation by
    more than a quarter, its weights moving well off their start yet staying bounded."""
    act = Actuators()
    sc = _reversals(60.0, 5000.0)

    def fly(**options):
        cfg = ClosedLoopConfig(controller=make("adaptive", **options), actuators=act)
        return simulate(cfg, sc, paper())

    hedged, off = fly(protection="hedged"), fly(network=False)
    assert not hedged.diverged, hedged.reason
    w = hedged.diagnostics["weight_norm"]
    assert 2 * w[0] < np.max(w) < 20 * w[0]
    e_hedged = np.max(np.abs(hedged.tracking_error[:, 2]))
    e_off = np.max(np.abs(off.tracking_error[:, 2]))
    assert e_hedged < 0.75 * e_off, np.degrees([e_hedged, e_off])
