"""No result moves: the runs recorded from main at 65350ae (``capture_65350ae.py``) repeat to
1e-9 through the controller interface, with gains as run inputs.

A regression guard on top of the correctness tests: the reference numbers are the earlier
code's, so these tests protect the refactor, not the science.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from flightctl.control.registry import make
from flightctl.model.actuators import Actuators
from flightctl.model.aero import aero_model
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import paper_scenario
from flightctl.sim.simulate import simulate
from flightctl.uncertainty.modeling_error import paper

BASELINE = json.loads((Path(__file__).parent / "baseline_65350ae.json").read_text())
TOL = 1e-9
_OPTIONS = {"form", "inputs", "hidden", "include_vdot_term"}


def config_of(old: dict) -> ClosedLoopConfig:
    """The new config for a case written in the 65350ae vocabulary."""
    kw = dict(old)
    name = kw.pop("controller")
    nested = {**kw.pop("adaptive", {}), **kw.pop("gains", {})}
    options = {k: v for k, v in nested.items() if k in _OPTIONS}
    gains = {k: v for k, v in nested.items() if k not in _OPTIONS}
    if kw.pop("actuators", False):
        kw["actuators"] = Actuators()
    if "plant_aero" in kw:
        kw["plant_aero"] = aero_model(kw["plant_aero"])
    return ClosedLoopConfig(controller=make(name, gains=gains, **options), **kw)


def _close(name: str, got, want) -> None:
    got, want = np.asarray(got, float), np.asarray(want, float)
    assert got.shape == want.shape, f"{name}: shape {got.shape} != {want.shape}"
    err = np.abs(got - want) / np.maximum(1.0, np.abs(want))
    assert np.all(err <= TOL), (
        f"{name}: moved by {err.max():.2e} (at {np.unravel_index(err.argmax(), err.shape)})"
    )


CHAOTIC = {"adaptive_r2_table1": 1.0}
"""runs that amplify rounding (R2 chatters at a 5 ms step): compared up to this time [s] only;
``test_chaotic_run_amplifies_rounding`` shows why no later comparison can mean anything"""


@pytest.mark.parametrize("case", sorted(BASELINE["runs"]))
def test_run_repeats(case):
    rec = BASELINE["runs"][case]
    err = paper() if rec["modeling_error"] == "paper" else None
    traj = simulate(config_of(rec["config"]), paper_scenario(), err)
    assert traj.diverged == rec["diverged"]
    assert len(traj.time_s) == rec["samples"]
    idx = np.arange(0, len(traj.time_s), rec["every"])
    if case in CHAOTIC:
        keep = traj.time_s[idx] <= CHAOTIC[case] + 1e-12
        _close(f"{case} states", traj.states[idx][keep], np.array(rec["states"])[keep])
        return
    _close(f"{case} states", traj.states[idx], rec["states"])
    _close(f"{case} deflections", traj.deflections[idx], rec["deflections"])
    _close(f"{case} references", traj.references[idx], rec["references"])
    _close(f"{case} lyapunov", traj.lyapunov[idx], rec["lyapunov"])
    _close(
        f"{case} max error", np.max(np.abs(traj.tracking_error), axis=0), rec["max_abs_error_rad"]
    )
    _close(f"{case} max weight norm", np.max(traj.weight_norm), rec["max_weight_norm"])


def test_chaotic_run_amplifies_rounding():
    """Sampled R2 at 5 ms: a 1e-15 rad change of the initial alpha moves the bank angle by more
    than 1e-4 rad within 20 s, so its recorded trajectory cannot be a 1e-9 reference after 1 s."""
    from dataclasses import replace

    from flightctl.sim.simulate import execute, setup_run, to_trajectory

    cfg = config_of(BASELINE["runs"]["adaptive_r2_table1"]["config"])
    setup = setup_run(cfg, paper_scenario(), paper())
    z0 = setup.z0.copy()
    z0[1] += 1e-15
    a = to_trajectory(cfg, setup, *execute(cfg, setup)[:2])
    b = to_trajectory(cfg, setup, *execute(cfg, replace(setup, z0=z0))[:2])
    assert np.max(np.abs(a.states[:, 3] - b.states[:, 3])) > 1e-4
