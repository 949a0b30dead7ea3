"""Long runs fly block by block with one compiled function, and memory is checked first."""

import numpy as np
import pytest

from flightctl.control.registry import make
from flightctl.sim import simulate as simulate_mod
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.scenario import paper_scenario
from flightctl.sim.simulate import (
    BLOCK_STEPS,
    estimate_memory_bytes,
    execute,
    run_function,
    setup_run,
    simulate,
)
from flightctl.uncertainty.modeling_error import paper


def test_a_run_of_several_blocks_equals_one_rolled_function_bit_for_bit():
    cfg = ClosedLoopConfig(controller=make("adaptive"))
    steps = 2 * BLOCK_STEPS + 500  # two whole blocks and a padded tail
    setup = setup_run(cfg, paper_scenario(), paper(), duration_s=steps * cfg.dt_s)
    zs, outs, _ = execute(cfg, setup)
    whole, _ = run_function(cfg, steps, compiled=False)  # one mapaccum, the virtual machine
    zw, ow = whole(setup.z0, setup.commands, setup.params.vector())
    np.testing.assert_allclose(zs, np.asarray(zw), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(outs, np.asarray(ow), rtol=1e-12, atol=1e-12)


def test_memory_beyond_the_budget_is_refused_before_anything_is_built(monkeypatch):
    def no_build(cfg):
        raise AssertionError("the step was built")

    monkeypatch.setattr(simulate_mod, "build_step", no_build)
    monkeypatch.setattr(simulate_mod, "_RUNS", {})
    with pytest.raises(ValueError, match=r"needs about .* GB .* budget of 0.05 GB"):
        simulate(ClosedLoopConfig(), duration_s=20.0, max_memory_gb=0.05)
    with pytest.raises(ValueError, match="smaller network"):
        simulate(ClosedLoopConfig(controller=make("adaptive", hidden=100_000)), duration_s=1.0)


def test_the_estimate_grows_with_steps_runs_and_states():
    small = estimate_memory_bytes(ClosedLoopConfig(), 4000)
    assert estimate_memory_bytes(ClosedLoopConfig(), 8000)["run"] == pytest.approx(2 * small["run"])
    assert estimate_memory_bytes(ClosedLoopConfig(), 4000, runs=10)["run"] == pytest.approx(
        10 * small["run"]
    )
    big = estimate_memory_bytes(ClosedLoopConfig(controller=make("adaptive", hidden=1000)), 4000)
    assert big["compile"] > 2 * small["compile"]
