"""AeroBench's GCAS runs per second: its own Python code against flightctl's compiled run,
side by side in one process on the same scenarios. Prints figures, never asserts.

AeroBench (stanleybak/AeroBenchVVPython, GPL-3) is not part of flightctl and is never copied
into it: check it out anywhere and name the checkout in ``AEROBENCH_DIR``::

    git clone https://github.com/stanleybak/AeroBenchVVPython /path/to/aerobench
    AEROBENCH_DIR=/path/to/aerobench python bench/bench_gcas.py [--rounds 20]

Scenarios: the published one (``aerobench-gcas``: 1,000 ft, roll start, AeroBench to its tmax
3.51 s, flightctl to 3.5 s, its last instant) and one 15-s run of the ARCH-COMP box (bank 45,
pitch -70, heading -45 deg at 2,300 ft). AeroBench flies its table model (``model_str =
"stevens"``) with SciPy's RK45 at its defaults, mode updates every 1/30 s (``run_f16_sim``);
flightctl flies the scenario's loop: RK4 steps of 1/30 s, compiled. flightctl is timed three
ways: ``simulate`` (the whole library call: setup, checks, the trajectory), one compiled run
through a kept evaluation buffer (what ``falsify`` does for each point), and a thread map of
64 runs on 2 threads (runs per second). Best and median of the rounds, wall and this thread's
CPU time (``time.thread_time``: a busy machine inflates it far less). Issue 21's target: at
least 1,000 times AeroBench's runs per second.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

TARGET = 1000.0


def _aerobench(root: Path):
    code = root / "code"
    for p in (code, code / "aerobench" / "examples" / "gcas"):
        sys.path.insert(0, str(p))
    from aerobench.run_f16_sim import run_f16_sim  # noqa: PLC0415 (the peer's own checkout)
    from gcas_autopilot import GcasAutopilot  # noqa: PLC0415

    def run(x0, tmax):
        ap = GcasAutopilot(init_mode="roll", stdout=False)
        res = run_f16_sim(list(x0), tmax, ap, step=1 / 30, model_str="stevens")
        return float(np.min(res["states"][:, 11]))

    return run


def _timed(fn, rounds):
    walls, cpus, value = [], [], None
    for _ in range(rounds):
        w0, c0 = time.perf_counter(), time.thread_time()
        value = fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.thread_time() - c0)
    return walls, cpus, value


def _case(label, sc, tmax, ab, rounds) -> None:
    from flightctl.sim.closed_loop import Layout
    from flightctl.sim.compile import call_numpy
    from flightctl.sim.simulate import loop_config, run_function, setup_run, simulate

    cfg = loop_config(sc.loop)
    x0 = sc.initial_state.state()
    setup = setup_run(cfg, sc)
    run, _ = run_function(cfg, setup.steps)
    zs = np.empty((setup.steps, run.size1_out(0)))
    outs = np.empty((setup.steps, run.size1_out(1)))
    buf, evaluate = run.buffer()
    z0 = np.ascontiguousarray(setup.z0)
    cmds = np.ascontiguousarray(setup.step_inputs().T)
    params = np.ascontiguousarray(setup.params.vector())
    for i, a in enumerate((z0, cmds, params)):
        buf.set_arg(i, memoryview(a))
    buf.set_res(0, memoryview(zs))
    buf.set_res(1, memoryview(outs))
    n_map = 64
    mapped = run.map(n_map, "thread", 2)
    map_args = (
        np.tile(z0[:, None], (1, n_map)),
        np.tile(setup.step_inputs(), (1, n_map)),
        np.tile(params[:, None], (1, n_map)),
    )
    simulate(cfg, sc)
    evaluate()
    call_numpy(mapped, map_args)
    ab(x0, tmax)  # warm-up: imports, caches

    def kept():
        evaluate()
        return float(min(z0[11], zs[:, 11].min()))

    rows = {
        "AeroBench run_f16_sim": _timed(lambda: ab(x0, tmax), rounds),
        "flightctl simulate": _timed(
            lambda: float(np.min(simulate(cfg, sc).states[:, 11])), rounds
        ),
        "flightctl kept buffer": _timed(kept, rounds * 5),
    }
    walls, cpus, _ = _timed(lambda: call_numpy(mapped, map_args), max(3, rounds // 4))
    rows["flightctl thread map x64"] = ([w / n_map for w in walls], [c / n_map for c in cpus], None)
    ab_alt, fc_alt = rows["AeroBench run_f16_sim"][2], rows["flightctl kept buffer"][2]
    print(f"\n{label}: lowest altitude AeroBench {ab_alt:.3f} ft, flightctl {fc_alt:.3f} ft")
    print(f"  ({setup.steps} RK4 steps of {cfg.dt_s:.5f} s, {Layout.of(cfg).size} states)")
    best_ab = min(rows["AeroBench run_f16_sim"][0])
    med_ab = statistics.median(rows["AeroBench run_f16_sim"][0])
    cpu_ab = min(rows["AeroBench run_f16_sim"][1])
    print(f"  {'engine':<26}{'best ms':>9}{'median ms':>11}{'cpu ms':>9}{'runs/s':>9}"
          f"{'x AeroBench':>13}")  # fmt: skip
    for name, (walls, cpus, _) in rows.items():
        best = min(walls)
        # the map's work runs on CasADi's threads: this thread's CPU time does not see it
        cpu = "-" if "map" in name else f"{min(cpus) * 1e3:.3f}"
        print(
            f"  {name:<26}{best * 1e3:9.3f}{statistics.median(walls) * 1e3:11.3f}"
            f"{cpu:>9}{1 / best:9.0f}{best_ab / best:13.0f}"
        )
    fastest = "flightctl kept buffer"
    ratio = best_ab / min(rows[fastest][0])
    med = med_ab / statistics.median(rows[fastest][0])
    cpu = cpu_ab / min(rows[fastest][1])
    print(
        f"  {fastest}: {ratio:.0f}x AeroBench's runs per second (best wall), {med:.0f}x "
        f"(median), {cpu:.0f}x (CPU); target {TARGET:.0f}x: "
        f"{'met' if ratio >= TARGET else 'NOT met'}"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=20)
    args = ap.parse_args(argv)
    root = os.environ.get("AEROBENCH_DIR")
    if not root or not (Path(root) / "code" / "aerobench").is_dir():
        print("bench_gcas: set AEROBENCH_DIR to a checkout of stanleybak/AeroBenchVVPython")
        return 2
    ab = _aerobench(Path(root))

    from flightctl.sim.scenario import INITIAL_STATE_KEYS, InitialState, scenario

    published = scenario("aerobench-gcas")
    arch_deg = {"phi_deg": 45.0, "theta_deg": -70.0, "psi_deg": -45.0, "alt_ft": 2300.0}
    v = {**published.initial_state.to_dict(), **arch_deg}
    arch = replace(
        published,
        duration_s=15.0,
        initial_state=InitialState(tuple(v[k] for k in INITIAL_STATE_KEYS)),
    )
    cases = (("published (3.5 s)", published, 3.51), ("ARCH-COMP box point (15 s)", arch, 15.0))
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    for label, sc, tmax in cases:
        _case(label, sc, tmax, ab, args.rounds)
    print(f"\nload after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
