"""Memory estimated before any work, by simulate, campaign check/run, league and tune (issue 16,
item 6): a refusal comes before anything is built, drawn, flown or written, names the estimate
and the knob that lowers it, and the estimate bounds the measured peak within a factor 2."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

import flightctl

SRC = str(Path(flightctl.__file__).resolve().parents[1])


def _forbid(monkeypatch, target: str, what: str) -> None:
    def forbidden(*args, **kwargs):
        raise AssertionError(f"{what} before the memory check")

    monkeypatch.setattr(target, forbidden)


BIG_SPEC = """\
[campaign]
name = "too-big"
runs = 2000
seed = 1
controllers = ["backstepping", "adaptive"]
chunk_runs = 1000

[scenario]
source = "paper"
duration_s = 400.0
"""
"""inside every documented limit (chunk_runs <= 1000, steps <= 1,000,000), but 1000 samples of
80,000 steps at once are about 100 GB"""


# ----------------------------------------------------------------------------- refusals
def test_simulate_refuses_a_run_over_the_budget_before_building_it(cli, tmp_path, monkeypatch):
    _forbid(monkeypatch, "flightctl.sim.simulate.run_function", "the run was built")
    monkeypatch.setenv("FLIGHTCTL_MAX_MEMORY_GB", "0.01")
    out = tmp_path / "out"
    code, _, err = cli("simulate", "--duration-s", "1", "--out", out)
    assert code == 2, err
    assert "this run needs about" in err and "more than the budget of 0.01 GB" in err, err
    assert "--duration-s" in err and "--hidden" in err  # what to lower
    assert not out.exists()


def test_simulate_refuses_a_network_too_large_to_compile(cli, monkeypatch):
    _forbid(monkeypatch, "flightctl.sim.simulate.run_function", "the run was built")
    code, _, err = cli(
        "simulate", "--controller", "adaptive", "--hidden", "100000", "--duration-s", "1"
    )
    assert code == 2 and "compiling 1000031 states" in err, err


def test_a_bad_budget_is_one_line(cli, monkeypatch):
    monkeypatch.setenv("FLIGHTCTL_MAX_MEMORY_GB", "lots")
    code, _, err = cli("simulate", "--duration-s", "0.05")
    assert code == 2
    assert err == (
        "flightctl simulate: error: FLIGHTCTL_MAX_MEMORY_GB must be a positive number of "
        "gigabytes; got 'lots'\n"
    )


def test_campaign_check_refuses_a_spec_that_does_not_fit_and_names_the_knobs(cli, tmp_path):
    spec = tmp_path / "big.toml"
    spec.write_text(BIG_SPEC)
    code, _, err = cli("campaign", "check", spec)
    assert code == 2, err
    # 'campaign run' flies as many chunks at once as there are cores (at most its 2 chunks)
    assert "this campaign needs about" in err
    assert re.search(r"(a chunk|\d chunks at once) of 1000 samples x 80000 steps", err), err
    assert "lower campaign.chunk_runs (now 1000)" in err and "scenario.duration_s" in err


def test_campaign_check_reports_the_estimate_of_a_spec_that_fits(cli, tmp_path):
    spec = tmp_path / "small.toml"
    spec.write_text(
        BIG_SPEC.replace("chunk_runs = 1000", "chunk_runs = 20").replace("400.0", "20.0")
    )
    code, out, err = cli("campaign", "check", spec, "--json")
    assert code == 0, err
    assert 50e6 < json.loads(out)["memory_bytes"] < 2e9


def test_campaign_run_refuses_before_any_work(cli, tmp_path, monkeypatch):
    pytest.importorskip("pyarrow")
    _forbid(monkeypatch, "flightctl.campaigns.runner.warm", "a run function was built")
    spec = tmp_path / "big.toml"
    spec.write_text(BIG_SPEC)
    out = tmp_path / "out"
    code, _, err = cli("campaign", "run", spec, "--out", out)
    assert code == 2 and "this campaign needs about" in err, err
    assert not out.exists()
    # with Dask, every worker holds a chunk: the estimate says so and names the flag
    from flightctl.campaigns.plan import prepare
    from flightctl.campaigns.runner import campaign_memory
    from flightctl.campaigns.spec import from_text

    plan = prepare(from_text(BIG_SPEC.replace("400.0", "20.0"), "s.toml"))
    local, four = campaign_memory(plan), campaign_memory(plan, "dask", dask_local=4)
    assert four.total > 3 * local.total and "--dask-local" in four.fix
    assert campaign_memory(plan, "dask", scheduler="tcp://x:1").total == 0  # not this machine's


def test_league_refuses_before_any_work(tmp_path, monkeypatch):
    pytest.importorskip("pyarrow")
    from flightctl.league.spec import from_text
    from flightctl.memory import MemoryBudgetError

    # the league flies on the experiment runner, as a campaign
    _forbid(monkeypatch, "flightctl.campaigns.runner.warm", "a run function was built")
    spec = from_text(
        '[league]\nname = "x"\nsamples = 1000\nseed = 1\nchunk_runs = 1000\n'
        # alpha-doublets ends at the trim: feasible for 400 s (the paper's held -2-deg command
        # dives into the ground, an infeasible task the league would not fly)
        'controllers = ["backstepping"]\nscenarios = ["alpha-doublets"]\nduration_s = 400.0\n'
        "[conditions]\nspeed_fps = [500.0]\naltitude_ft = [10000.0]\n",
        "league.toml",
    )
    from flightctl.league.runner import run_league

    with pytest.raises(MemoryBudgetError, match=r"this league needs about .* league\.chunk_runs"):
        run_league(spec, tmp_path / "out", workers=2)
    assert not (tmp_path / "out").exists()


def test_tune_refuses_before_drawing_a_sample(cli, tmp_path, monkeypatch):
    _forbid(monkeypatch, "flightctl.tuning.samples.draw_samples", "samples were drawn")
    code, _, err = cli(
        "tune", "--controller", "backstepping", "--samples", "1000000", "--out",
        tmp_path / "o",
    )  # fmt: skip
    assert code == 2, err
    assert "this tuning needs about" in err and "fewer --samples (now 1000000)" in err, err
    assert not (tmp_path / "o").exists()


def test_the_tuning_library_refuses_before_the_first_gradient(monkeypatch):
    from flightctl.campaigns.spec import from_text
    from flightctl.control.registry import make
    from flightctl.memory import MemoryBudgetError
    from flightctl.tuning.objective import Objective
    from flightctl.tuning.problem import make_problem
    from flightctl.tuning.samples import draw_samples, loop_config
    from flightctl.tuning.solver import tune

    spec = from_text(PROBE_SPEC.format(runs=4, duration=3.0), "short.toml")
    cfg = loop_config(spec, make("backstepping"))
    train = draw_samples(spec, cfg, 3)
    problem = make_problem(cfg, None, Objective(), max_iter=1)
    _forbid(monkeypatch, "flightctl.tuning.solver.evaluate", "a gradient was computed")
    monkeypatch.setenv("FLIGHTCTL_MAX_MEMORY_GB", "0.001")
    with pytest.raises(MemoryBudgetError, match="this tuning needs about"):
        tune(problem, train)


# ----------------------------------------------------------------------------- measured
PROBE = textwrap.dedent(
    """
    import json, sys, tempfile

    def rss():
        out = {}
        for line in open("/proc/self/status"):
            if line.startswith(("VmRSS:", "VmHWM:")):
                key, value = line.split(":")
                out[key] = int(value.split()[0]) * 1024
        return out

    def measure(work):
        open("/proc/self/clear_refs", "w").write("5")  # the peak (VmHWM) restarts from here
        before = rss()["VmRSS"]
        work()
        return rss()["VmHWM"] - before

    kind = sys.argv[1]
    if kind == "campaign":
        import pandas, pyarrow  # the runner's imports are not its work
        from flightctl.campaigns.plan import prepare
        from flightctl.campaigns.runner import campaign_memory, run_campaign
        from flightctl.campaigns.spec import from_text

        spec = from_text(sys.argv[2], "probe.toml")
        est = campaign_memory(prepare(spec))
        peak = measure(lambda: run_campaign(spec, tempfile.mkdtemp() + "/out"))
        parts = {label: b for label, b in est.parts if not label.startswith("compiling")}
    else:
        import contextlib, io
        from flightctl.cli import main
        from flightctl.sim.closed_loop import ClosedLoopConfig
        from flightctl.sim.simulate import estimate_memory_bytes

        args = ["simulate", "--scenario", sys.argv[2], "--json"]
        with contextlib.redirect_stdout(io.StringIO()):
            main(args + ["--duration-s", "1"])  # builds (or loads) the block function
            peak = measure(lambda: main(args + ["--duration-s", sys.argv[3]]))
        steps = round(float(sys.argv[3]) / 0.005)
        parts = {"run": estimate_memory_bytes(ClosedLoopConfig(), steps)["run"]}
    print(json.dumps({"peak": peak, "estimate": sum(parts.values())}))
    """
)


def _probe(*args) -> dict:
    env = dict(
        os.environ,
        PYTHONPATH=SRC + os.pathsep + os.environ.get("PYTHONPATH", ""),
        # Freed memory goes back to the system at once, so that the peak measured from here on
        # is this work's, not memory glibc kept from the imports and reuses.
        MALLOC_MMAP_THRESHOLD_="65536",
        MALLOC_TRIM_THRESHOLD_="0",
    )
    proc = subprocess.run(
        [sys.executable, "-c", PROBE, *map(str, args)],
        capture_output=True,
        text=True,
        env=env,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.splitlines()[-1])


def _can_reset_peak() -> bool:
    try:
        with open("/proc/self/clear_refs", "w") as fh:
            fh.write("5")
        return True
    except OSError:
        return False


measured = pytest.mark.skipif(not _can_reset_peak(), reason="needs Linux's /proc/self/clear_refs")

PROBE_SPEC = """\
[campaign]
name = "probe"
runs = {runs}
seed = 3
controllers = ["backstepping"]
chunk_runs = {runs}
[scenario]
source = "paper"
duration_s = {duration}
[uncertainty.moment_factors]
distribution = "table1"
scale = 0.5
"""


@measured
@pytest.mark.parametrize("runs,duration", [(40, 10.0), (4, 60.0)])
def test_the_campaign_estimate_bounds_its_measured_peak_within_a_factor_2(runs, duration):
    """A campaign of one chunk in a fresh process, its run function compiled already (the
    estimate's compile part is not measured here): measured <= estimate <= 2 x measured."""
    spec = PROBE_SPEC.format(runs=runs, duration=duration)
    _probe("campaign", spec)  # the first process compiles the run function if it must
    got = _probe("campaign", spec)
    assert got["peak"] <= got["estimate"] <= 2 * got["peak"], got


@measured
def test_the_estimate_of_a_long_run_bounds_its_measured_peak_within_a_factor_2(tmp_path):
    scen = tmp_path / "level.toml"
    scen.write_text(
        '[scenario]\nname = "level"\nspeed_fps = 500.0\naltitude_ft = 10000.0\n'
        'duration_s = 1.0\n[[scenario.command]]\ntime_s = 0.0\nalpha_deg = "trim"\n'
        "beta_deg = 0.0\nphi_deg = 0.0\n"
    )
    got = _probe("simulate", scen, 300.0)  # 60,000 steps: the outputs are about 20 MB
    assert got["peak"] <= got["estimate"] <= 2 * got["peak"], got
