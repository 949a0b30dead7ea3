"""Compiled runs are keyed by what they compute (issue 16): a user's law edited in its module,
or defined again in a notebook, recompiles in a new process and in the same one; flightctl's
own controllers keep the fast key that needs no graph."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
import textwrap
import types
from dataclasses import dataclass, field

import numpy as np
import pytest

from flightctl.control.backstepping import Backstepping, BacksteppingGains
from flightctl.control.base import Controller
from flightctl.control.registry import make, register, unregister
from flightctl.model.aero.morelli import MorelliAero
from flightctl.sim import closed_loop as closed_loop_mod
from flightctl.sim import simulate as simulate_mod
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.compile import c_compiler, forget_compiled, own_code
from flightctl.sim.simulate import simulate

DURATION_S = 1.5
"""long enough for the rate term to matter (the paper's commands start at once)"""

LAW = """
from dataclasses import dataclass, field

import casadi as ca

from flightctl.analysis.affine import split_terms
from flightctl.control.backstepping import BacksteppingGains
from flightctl.control.base import Controller, ControlOutput
from flightctl.control.linalg import solve3
from flightctl.model.state import X


@dataclass(frozen=True)
class UserLaw(Controller):
    name = "test-user-law"
    gains: BacksteppingGains = field(default_factory=BacksteppingGains)

    def law(self, ctx, state, gains):
        x = ctx.x
        x1 = ca.vertcat(x[X.ALPHA], x[X.BETA], x[X.PHI])
        x2 = ca.vertcat(x[X.P], x[X.Q], x[X.R])
        sp = split_terms(ctx.model, x, ctx.thrust)
        x2d = solve3(sp.g1, -gains.k1 * (x1 - ctx.ref.x1d) - sp.f1 - sp.f1g + ctx.ref.x1d_dot)
        nu = -RATE * gains.k2 * (x2 - x2d) - sp.f2 - sp.f2a @ x2
        return ControlOutput(u=solve3(sp.g2, nu))
"""
"""a controller module of the user's; RATE is replaced by the rate term's multiplier"""

FLY = """
import sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from userlaw import UserLaw
from flightctl.sim.closed_loop import ClosedLoopConfig
from flightctl.sim.simulate import simulate
np.save(sys.argv[2], simulate(ClosedLoopConfig(controller=UserLaw()), duration_s=float(sys.argv[3])).states)
"""


def _needs_cc():
    if c_compiler() is None:
        pytest.skip("no C compiler: nothing is compiled, so nothing can be stale")


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """One compile cache for the module (the runs of the same law share libraries)."""
    return tmp_path_factory.mktemp("cache")


@pytest.fixture
def fresh(cache, monkeypatch):
    """This process's memory of compiled runs emptied, the module's cache in use."""
    monkeypatch.setenv("FLIGHTCTL_CACHE_DIR", str(cache))
    forget_compiled()
    monkeypatch.setattr(sys, "dont_write_bytecode", True)  # an edit within a second is seen
    yield
    forget_compiled()  # no library of this module's cache outlives it in other tests


def _write(folder, rate: str) -> None:
    (folder / "userlaw.py").write_text(LAW.replace("RATE", rate), encoding="utf-8")


def _fly_in_new_process(folder, cache, out) -> np.ndarray:
    env_cmd = [sys.executable, "-B", "-c", FLY, str(folder), str(out), str(DURATION_S)]
    proc = subprocess.run(
        env_cmd,
        capture_output=True,
        text=True,
        env={**os.environ, "FLIGHTCTL_CACHE_DIR": str(cache)},
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return np.load(out)


def _vm(ctrl) -> np.ndarray:
    """The law flown on CasADi's virtual machine: no compile cache involved at all."""
    return simulate(ClosedLoopConfig(controller=ctrl), duration_s=DURATION_S, compiled=False).states


def test_an_edited_law_recompiles_in_a_new_process_and_in_the_same_one(
    fresh, cache, tmp_path, monkeypatch
):
    """The issue's case: a law in a module of the user's, its rate term edited from 1x to 3x."""
    _needs_cc()
    law_dir = tmp_path / "law"
    law_dir.mkdir()
    _write(law_dir, "1.0")
    monkeypatch.syspath_prepend(str(law_dir))
    monkeypatch.delitem(sys.modules, "userlaw", raising=False)
    module = importlib.import_module("userlaw")
    one = simulate(ClosedLoopConfig(controller=module.UserLaw()), duration_s=DURATION_S).states
    _write(law_dir, "3.0")
    # a new process, the 1x library in the cache: before issue 16 it flew that one
    three = _fly_in_new_process(law_dir, cache, tmp_path / "three.npy")
    assert np.max(np.abs(three - one)) > 1e-4
    # this process, the module reloaded: the 3x law, the same numbers as the new process's
    module = importlib.reload(module)
    here = simulate(ClosedLoopConfig(controller=module.UserLaw()), duration_s=DURATION_S).states
    np.testing.assert_array_equal(here, three)
    np.testing.assert_allclose(three, _vm(module.UserLaw()), rtol=1e-9, atol=1e-9)
    monkeypatch.delitem(sys.modules, "userlaw")


def _cell(rate: float, decorate, module: str = "__main__") -> type:
    """A notebook cell that defines the law (again) and registers it (a notebook's classes
    belong to ``__main__``)."""
    scope: dict = {"__name__": module}
    made = module not in sys.modules  # dataclasses look the class's module up
    if made:
        sys.modules[module] = types.ModuleType(module)
    try:
        exec(textwrap.dedent(LAW.replace("RATE", repr(rate))), scope)  # a class defined anew
        return decorate(scope["UserLaw"])
    finally:
        if made:
            del sys.modules[module]


def test_a_law_defined_again_in_a_notebook_recompiles(fresh):
    _needs_cc()
    try:
        first = _cell(1.0, register)
        a = simulate(ClosedLoopConfig(controller=make("test-user-law")), duration_s=DURATION_S)
        # a class of another module under the name: refused; the cell run again: replaces
        with pytest.raises(ValueError, match="registered already.*replace=True"):
            _cell(3.0, register, module="another_module")
        second = _cell(3.0, register)  # no "registered already", no replace=True needed
        assert second is not first and make("test-user-law").__class__ is second
        b = simulate(ClosedLoopConfig(controller=make("test-user-law")), duration_s=DURATION_S)
        assert np.max(np.abs(a.states - b.states)) > 1e-4
        np.testing.assert_allclose(b.states, _vm(second()), rtol=1e-9, atol=1e-9)
        register(first, replace=True)  # and back: the first law's numbers again
        c = simulate(ClosedLoopConfig(controller=make("test-user-law")), duration_s=DURATION_S)
        np.testing.assert_array_equal(c.states, a.states)
    finally:
        unregister("test-user-law")


def test_the_libraries_own_runs_load_without_building_a_graph(fresh, monkeypatch):
    """flightctl's own classes are keyed by their repr and flightctl's source: a cached run
    must load without the 0.3 s graph build, which a user's law needs for its key."""
    _needs_cc()
    cfg = ClosedLoopConfig(controller=make("backstepping"))
    want = simulate(cfg, duration_s=DURATION_S)
    forget_compiled()

    def no_graph(*_a, **_k):
        raise AssertionError("the graph was built for a cached run of flightctl's own law")

    monkeypatch.setattr(simulate_mod, "build_step", no_graph)
    monkeypatch.setattr(closed_loop_mod, "build_step", no_graph)
    got = simulate(cfg, duration_s=DURATION_S)
    np.testing.assert_array_equal(got.states, want.states)


def test_a_changed_global_of_the_law_is_seen_after_forget_compiled(fresh):
    """The documented limit of the in-process memory: the class unchanged, a global its law
    reads at build time changed, the process keeps the run it built until forget_compiled()."""
    _needs_cc()
    scope: dict = {"__name__": "__main__", "RATE": 1.0}  # as in a notebook
    exec(LAW, scope)
    cfg = ClosedLoopConfig(controller=scope["UserLaw"]())
    one = simulate(cfg, duration_s=DURATION_S).states
    scope["RATE"] = 3.0
    np.testing.assert_array_equal(simulate(cfg, duration_s=DURATION_S).states, one)
    forget_compiled()
    three = simulate(cfg, duration_s=DURATION_S).states
    assert np.max(np.abs(three - one)) > 1e-4
    np.testing.assert_allclose(three, _vm(cfg.controller), rtol=1e-9, atol=1e-9)


@dataclass(frozen=True)
class _Subclass(Backstepping):
    name = "test-subclass"


@dataclass(frozen=True)
class _Hidden(Controller):
    name = "test-hidden"
    gains: BacksteppingGains = field(default_factory=BacksteppingGains)
    scale: float = field(default=1.0, repr=False)

    def law(self, ctx, state, gains):  # pragma: no cover - never flown
        raise NotImplementedError


def test_own_code_is_flightctls_classes_shown_in_full():
    assert own_code(ClosedLoopConfig(controller=make("adaptive")).structure())
    assert own_code((MorelliAero(), {"dt": 0.005, "modes": ("a", 1)}))
    assert not own_code(ClosedLoopConfig(controller=_Subclass()))  # code of this file
    assert not own_code(ClosedLoopConfig(controller=_Hidden()))
    assert not own_code(ClosedLoopConfig(plant_aero=type("A", (MorelliAero,), {})()))
    scope: dict = {}
    exec(LAW.replace("RATE", "1.0"), scope)  # no __name__: its class claims module builtins
    assert not own_code(scope["UserLaw"]())
    assert not own_code(np.zeros(3))  # a repr may elide numbers
    assert not own_code(lambda: 0)


AERO = """
from flightctl.model.aero.morelli import MorelliAero


class UserAero(MorelliAero):
    def coefficients(self, *args):
        c = super().coefficients(*args)
        return c._replace(cm=c.cm + OFFSET)
"""
"""a truth aero model of the user's: Morelli's with a pitching-moment offset"""


def test_a_users_truth_aero_edited_is_trimmed_anew(fresh):
    """The trim cache is keyed like the runs: by the truth's equations when they are the
    user's (before issue 16 the second model got the first one's trim from the disk)."""
    from flightctl.analysis.trim import TrimCondition, trim
    from flightctl.sim.simulate import trim_point, truth_plant

    got = []
    for offset in ("0.0", "0.002"):
        scope: dict = {"__name__": "user_aero"}
        exec(AERO.replace("OFFSET", offset), scope)
        cfg = ClosedLoopConfig(plant_aero=scope["UserAero"]())
        got.append(trim_point(cfg, 500.0, 10000.0).state)
    want = trim(truth_plant(cfg), TrimCondition(500.0, 10000.0)).state
    assert abs(got[1][1] - got[0][1]) > 1e-4  # another alpha
    np.testing.assert_allclose(got[1], want, rtol=1e-12, atol=1e-12)
