"""Gains are inputs of the compiled run: another gain needs no compilation, and a gain file
gives exactly the run of a config built with those gains."""

import json

import numpy as np
import pytest

from flightctl.cli import main
from flightctl.control.registry import make
from flightctl.sim import compile as compile_mod
from flightctl.sim import simulate as simulate_mod
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.simulate import simulate
from flightctl.uncertainty.modeling_error import paper


@pytest.fixture
def count_builds(tmp_path, monkeypatch):
    """Count C compilations in an empty cache, with the in-process caches emptied."""
    monkeypatch.setenv("FLIGHTCTL_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(simulate_mod, "_RUNS", {})
    monkeypatch.setattr(compile_mod, "_LOADED", {})
    builds = []
    real = compile_mod._build
    monkeypatch.setattr(compile_mod, "_build", lambda *a, **k: builds.append(a[1]) or real(*a, **k))
    return builds


def test_twenty_values_of_k2_compile_once(count_builds):
    if compile_mod.c_compiler() is None:
        pytest.skip("no C compiler")
    base = ClosedLoopConfig(controller=make("adaptive"))
    errors = []
    for k2 in np.linspace(4.0, 40.0, 20):
        traj = simulate(base.with_gains({"k2": float(k2)}), modeling_error=paper(), duration_s=2.0)
        errors.append(np.max(np.abs(traj.tracking_error)))
    assert len(count_builds) == 1, count_builds
    # ... and the gain really reached the law: the runs differ.
    assert np.ptp(errors) > 1e-3


def test_filter_and_autothrottle_gains_are_inputs_too(count_builds):
    if compile_mod.c_compiler() is None:
        pytest.skip("no C compiler")
    base = ClosedLoopConfig()
    a = simulate(base, duration_s=3.0)
    b = simulate(base.with_gains({"filter_omega_rps": 5.0, "filter_zeta": 0.8}), duration_s=3.0)
    c = simulate(base.with_gains({"autothrottle_kp_per_fps": 0.1}), duration_s=3.0)
    assert len(count_builds) == 1
    assert np.max(np.abs(a.references - b.references)) > 1e-3
    assert np.max(np.abs(a.throttle - c.throttle)) > 1e-4


def test_a_faster_filter_gain_gives_the_closed_form_step_response():
    from flightctl.control.command_filter import CommandFilter

    cfg = ClosedLoopConfig().with_gains({"filter_omega_rps": 7.0})
    traj = simulate(cfg, duration_s=3.0)
    alpha0 = traj.commands[0, 0]
    want = CommandFilter(omega_rps=7.0).step_response(traj.time_s, alpha0, np.radians(10.0), 1.0)
    np.testing.assert_allclose(traj.references[:, 0], want, atol=1e-12)


def test_simulate_gains_file_equals_a_config_built_with_those_gains(tmp_path, capsys):
    path = tmp_path / "gains.toml"
    path.write_text('controller = "backstepping"\n[gains]\nk2 = 30.0\nk1 = 4.0\n')
    assert main(["simulate", "--modeling-error", "paper", "--gains", str(path), "--json"]) == 0
    cli = json.loads(capsys.readouterr().out)
    cfg = ClosedLoopConfig(controller=make("backstepping", gains={"k1": 4.0, "k2": 30.0}))
    traj = simulate(cfg, modeling_error=paper())
    want = np.degrees(np.max(np.abs(traj.tracking_error), axis=0))
    got = [cli["max_abs_error_deg"][c] for c in ("alpha", "beta", "phi")]
    np.testing.assert_allclose(got, want, rtol=1e-12)
    assert cli["gains"]["k2"] == 30.0 and cli["gains"]["k1"] == 4.0


@pytest.mark.parametrize(
    "text, message",
    [
        ("[gains]\nk2 = -1.0\n", "gains.k2 must be a number in (0, inf); got -1.0"),
        ("[gains]\nk9 = 1.0\n", "unknown gain(s) k9"),
        ('[gains]\nk2 = "big"\n', "gains.k2 must be a number"),
        ('controller = "adaptive"\n[gains]\nk2 = 9.0\n', "is for controller adaptive"),
        ("k2 = 9.0\n", "unknown key(s) k2"),
        ("[gains]\n", "needs a [gains] table"),
        ("[gains]\nfilter_omega_rps = 5000.0\n", "too fast for dt"),
    ],
)
def test_bad_gain_files_get_one_line_and_exit_2(tmp_path, capsys, text, message):
    path = tmp_path / "gains.toml"
    path.write_text(text)
    assert main(["simulate", "--gains", str(path)]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
