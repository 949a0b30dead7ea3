"""Every registered controller declares a one-parameter bandwidth family of its gains: at
aggressiveness s its bandwidth gains are s times theirs, the others unchanged; s = 1 is the
controller itself, bit for bit; ``flightctl controllers`` documents the family."""

from __future__ import annotations

import json

import pytest

from flightctl.cli import main
from flightctl.control import registry

BANDWIDTH_UNITS = ("1/s", "rad/s")
TRACKING = [n for n in registry.names() if registry.controller_class(n).tracks_commands]
"""the tracking laws (an autopilot making its own references, GCAS, is compared at no effort)"""


@pytest.mark.parametrize("name", TRACKING)
def test_every_controller_declares_a_family_of_bandwidths(name):
    cls = registry.controller_class(name)
    specs = cls().gains.specs()
    assert cls.bandwidth_gains, f"{name} declares no bandwidth family"
    assert cls.family_doc, f"{name} does not say why its family is what it is"
    for g in cls.bandwidth_gains:
        assert g in specs, f"{name}: {g} is not one of its gains"
        assert specs[g].unit in BANDWIDTH_UNITS, f"{name}: {g} [{specs[g].unit}] is no bandwidth"
    # k1 and k2, the rates of the error dynamics, are in every family
    assert {"k1", "k2"} <= set(cls.bandwidth_gains)


@pytest.mark.parametrize("name", TRACKING)
def test_the_family_scales_its_gains_and_keeps_the_others(name):
    ctrl = registry.make(name)
    base = ctrl.gains.as_dict()
    assert ctrl.at_aggressiveness(1.0) == ctrl
    assert type(ctrl).family_gains(base, 1.0) == base
    hot = ctrl.at_aggressiveness(2.0).gains.as_dict()
    for g, v in base.items():
        want = 2.0 * v if g in type(ctrl).bandwidth_gains else v
        assert hot[g] == want, (name, g)
    # twice at s = 2 of the half: the same gains (the family is a scaling of its own)
    half = ctrl.at_aggressiveness(0.5)
    assert half.at_aggressiveness(2.0).gains.as_dict() == pytest.approx(base, rel=1e-15)
    # loop gains (command filter, autothrottle) pass through by name
    assert type(ctrl).family_gains({"filter_omega": 3.0}, 2.0) == {"filter_omega": 3.0}


@pytest.mark.parametrize("s", [0.0, -1.0, float("nan"), float("inf")])
def test_an_aggressiveness_must_be_positive(s):
    with pytest.raises(ValueError, match="aggressiveness must be a positive number"):
        registry.make("backstepping").at_aggressiveness(s)


def test_flightctl_controllers_documents_the_family(capsys):
    assert main(["controllers", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)["controllers"]
    for c in listed:
        cls = registry.controller_class(c["name"])
        assert c["family"]["scaled"] == list(cls.bandwidth_gains)
        assert c["family"]["why"] == cls.family_doc
    assert main(["controllers"]) == 0
    text = capsys.readouterr().out
    assert "bandwidth family (aggressiveness s): k1, k2, omega_x2 times s" in text


def test_a_batch_flies_the_family_gains():
    """The gains of a run at a front point are the family's at that point (the loop's other
    gains unchanged)."""
    from flightctl.campaigns.batch import family_gains
    from flightctl.model.actuators import Actuators
    from flightctl.sim.closed_loop import ClosedLoopConfig

    cfg = ClosedLoopConfig(controller="indi", actuators=Actuators())
    vec = tuple(cfg.gain_vector())
    assert family_gains(cfg, vec, 1.0) == vec
    hot = dict(zip(cfg.gain_names(), family_gains(cfg, vec, 1.5), strict=True))
    base = cfg.gains()
    for g in cfg.gain_names():
        want = 1.5 * base[g] if g in ("k1", "k2", "omega_x2") else base[g]
        assert hot[g] == pytest.approx(want, rel=1e-15), g
