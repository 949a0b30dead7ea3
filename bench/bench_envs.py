"""Reinforcement-learning environment throughput: flightctl.envs against gymnasium-jsbsim and
against the raw compiled loop, in one run.

Three things are timed, each the best of ``--rounds`` rounds of ``--seconds`` (or a fixed
number of calls):

* flightctl's environment (``flightctl/F16Track-v0`` by default: the paper's manoeuvre, a
  residual on backstepping, model errors drawn at each reset; 20 ms agent steps of 4 plant
  steps): ``F16TrackEnv`` at N = 1 (called as an agent calls it, autoresets included), the
  native ``F16TrackVectorEnv`` at N = 64 and 1,024 (one compiled call per step on
  ``--workers`` threads). Actions are drawn beforehand (uniform, a fifth of the range);
* the raw compiled loop: the same closed loop (residual input zero) as ``simulate`` runs it
  (``run_function``: the rolled C loop) at N = 1, and as a campaign runs N aircraft
  (``campaigns.batch.build_batched``: the run mapped on the same threads), in plant steps per
  second; the environment's plant steps per second are its steps times 4;
* gymnasium-jsbsim (PyPI) in its own virtual environment outside the project, named by
  ``GYMNASIUM_JSBSIM_PYTHON`` (its Python; skipped when unset): JSBSim's F-15 (it has no F-16)
  on its heading-control task, at its default agent rate (5 Hz, 12 JSBSim steps of 1/60 s per
  agent step) and at 60 Hz (one JSBSim step per agent step, the nearest to flightctl's 20 ms),
  stepping only and with its resets, one aircraft and Gymnasium's ``SyncVectorEnv`` of 64.

Prints figures and the load average, never asserts. Measured on a shared machine, the load
changes between rounds: compare figures of the same run.

    GYMNASIUM_JSBSIM_PYTHON=/path/venv/bin/python python bench/bench_envs.py [--sizes 1,64,1024]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

GJSB_CHILD = r"""
import json, os, sys, time, contextlib
import numpy as np
import gymnasium as gym
from gymnasium_jsbsim import aircraft
from gymnasium_jsbsim.environment import NoFGJsbSimEnv
from gymnasium_jsbsim.tasks import HeadingControlTask, Shaping

seconds, rounds = float(sys.argv[1]), int(sys.argv[2])

@contextlib.contextmanager
def quiet():  # JSBSim prints banners from C++ on fd 1
    sys.stdout.flush(); saved = os.dup(1)
    with open(os.devnull, "w") as null:
        os.dup2(null.fileno(), 1)
        try:
            yield
        finally:
            sys.stdout.flush(); os.dup2(saved, 1); os.close(saved)

def make(hz):
    return NoFGJsbSimEnv(HeadingControlTask, aircraft.f15, hz, Shaping.STANDARD)

def single(hz):
    with quiet():
        env = make(hz); env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-0.2, 0.2, (4096, 3))
    best_all = best_step = 0.0
    for _ in range(rounds):
        n = 0; stepping = 0.0; t0 = time.perf_counter()
        with quiet():
            while time.perf_counter() - t0 < seconds:
                s0 = time.perf_counter()
                _, _, te, tr, _ = env.step(acts[n % 4096]); n += 1
                stepping += time.perf_counter() - s0
                if te or tr:
                    env.reset()
        best_all = max(best_all, n / (time.perf_counter() - t0))
        best_step = max(best_step, n / stepping)
    return {"with_resets": best_all, "stepping": best_step,
            "sim_steps": env.sim_steps_per_agent_step}

def vector(hz, n_envs):
    with quiet():
        envs = gym.vector.SyncVectorEnv([lambda: make(hz) for _ in range(n_envs)])
        envs.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-0.2, 0.2, (64, n_envs, 3))
    best = 0.0
    for _ in range(rounds):
        n = 0; t0 = time.perf_counter()
        with quiet():
            while time.perf_counter() - t0 < seconds:
                envs.step(acts[n % 64]); n += 1
        best = max(best, n * n_envs / (time.perf_counter() - t0))
    return {"with_resets": best}

import gymnasium_jsbsim, jsbsim
from importlib.metadata import version
out = {"version": version("gymnasium-jsbsim"), "jsbsim": jsbsim.__version__,
       "single_5hz": single(5), "single_60hz": single(60), "vector64_60hz": vector(60, 64)}
print(json.dumps(out))
"""


def gymnasium_jsbsim(seconds: float, rounds: int) -> dict | None:
    """The figures of gymnasium-jsbsim, run by ``GYMNASIUM_JSBSIM_PYTHON`` (None: not set)."""
    python = os.environ.get("GYMNASIUM_JSBSIM_PYTHON")
    if not python:
        return None
    out = subprocess.run(
        [python, "-c", GJSB_CHILD, str(seconds), str(rounds)],
        check=True,
        capture_output=True,
        text=True,
        cwd="/tmp",
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def _actions(n: int, size: int) -> np.ndarray:
    return np.random.default_rng(0).uniform(-0.2, 0.2, (size, n, 3))


def single_rate(env_id: str, seconds: float, rounds: int) -> float:
    """Env steps per second of one ``F16TrackEnv`` (autoresets included)."""
    import gymnasium as gym

    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    acts = _actions(1, 4096)[:, 0]
    best = 0.0
    step, reset = env.step, env.reset
    for _ in range(rounds):
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds:
            for a in acts[:256]:
                if step(a)[3]:
                    reset()
            n += 256
        best = max(best, n / (time.perf_counter() - t0))
    return best


def vector_rate(env_id: str, n: int, workers: int, seconds: float, rounds: int) -> dict:
    """Env steps per second of ``F16TrackVectorEnv`` of n (autoresets included), and the
    wall time of a reset of all n."""
    import gymnasium as gym

    envs = gym.make_vec(
        env_id, num_envs=n, vectorization_mode="vector_entry_point", workers=workers
    )
    t0 = time.perf_counter()
    envs.reset(seed=0)
    reset_s = time.perf_counter() - t0
    acts = _actions(n, 64)
    best = best_cpu = 0.0
    for _ in range(rounds):
        k, t0, c0 = 0, time.perf_counter(), time.process_time()
        while time.perf_counter() - t0 < seconds:
            envs.step(acts[k % 64])
            k += 1
        best = max(best, k * n / (time.perf_counter() - t0))
        best_cpu = max(best_cpu, k * n / (time.process_time() - c0))
    return {"rate": best, "cpu_rate": best_cpu, "reset_s": reset_s,
            "agent_steps": envs.task.agent_steps}  # fmt: skip


def raw_rate(env_id: str, n: int, workers: int, steps: int, rounds: int) -> tuple[float, float]:
    """Plant steps per second (wall, and per second of the process's CPU time over all its
    threads) of the environment's loop as the compiled run flies it (the residual input zero):
    ``run_function`` for one aircraft, ``build_batched`` for n."""
    import gymnasium as gym

    from flightctl.campaigns.batch import build_batched
    from flightctl.sim.compile import call_numpy
    from flightctl.sim.simulate import run_function

    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    cfg, ep = env.task.loop, env.episode
    steps = min(steps, ep.steps)
    r = np.vstack([ep.commands[:steps].T, np.zeros((cfg.n_step_inputs - 3, steps))])
    p = ep.params.vector()
    if n == 1:
        fun, _ = run_function(cfg, steps)
    else:
        fun = build_batched(cfg, steps, n, workers)
    args = (np.tile(ep.z0[:, None], (1, n)), np.tile(r, (1, n)), np.tile(p[:, None], (1, n)))
    call_numpy(fun, args)  # warm-up (and build)
    best = best_cpu = float("inf")
    for _ in range(rounds):
        t0, c0 = time.perf_counter(), time.process_time()
        call_numpy(fun, args)
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    return n * steps / best, n * steps / best_cpu


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="flightctl/F16Track-v0", help="registered environment id")
    ap.add_argument("--sizes", default="1,64,1024", help="numbers of environments")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="CasADi threads")
    ap.add_argument("--seconds", type=float, default=2.0, help="length of a timed round [s]")
    ap.add_argument("--rounds", type=int, default=3, help="timed rounds (best is kept)")
    args = ap.parse_args(argv)
    import flightctl.envs  # noqa: F401  (registers the environments)

    sizes = [int(s) for s in args.sizes.split(",")]
    gjsb = gymnasium_jsbsim(args.seconds, args.rounds)
    rows = []
    for n in sizes:
        if n == 1:
            rate, reset_s, k = single_rate(args.env, args.seconds, args.rounds), None, 4
            cpu = None
        else:
            v = vector_rate(args.env, n, args.workers, args.seconds, args.rounds)
            rate, reset_s, k, cpu = v["rate"], v["reset_s"], v["agent_steps"], v["cpu_rate"]
        raw, raw_cpu = raw_rate(args.env, n, args.workers, 4000 if n < 256 else 400, args.rounds)
        share_cpu = None if cpu is None else cpu * k / raw_cpu
        rows.append((n, rate, rate * k, raw, reset_s, share_cpu))
    load = os.getloadavg()
    print(
        f"{args.env}: agent step 20 ms (4 plant steps of 5 ms), {args.workers} threads, "
        f"best of {args.rounds} x {args.seconds:g} s; {os.cpu_count()} CPUs, load average "
        f"{load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} (measured under load)"
    )
    print(
        f"{'N':>6}{'env steps/s':>14}{'plant steps/s':>15}{'raw loop':>13}{'of raw':>8}"
        f"{'(cpu)':>7}{'reset all':>11}"
    )
    for n, rate, plant, raw, reset_s, share_cpu in rows:
        rs = "" if reset_s is None else f"{reset_s * 1e3:>9.1f}ms"
        sc = "" if share_cpu is None else f"{share_cpu:.0%}"
        print(f"{n:>6}{rate:>14,.0f}{plant:>15,.0f}{raw:>13,.0f}{plant / raw:>8.0%}{sc:>7}{rs}")
    print("  (of raw: wall-clock rates; (cpu): per second of the process's CPU time, all threads)")
    if gjsb is None:
        print("gymnasium-jsbsim: skipped (set GYMNASIUM_JSBSIM_PYTHON to the Python of a venv "
              "with gymnasium-jsbsim installed)")  # fmt: skip
        return 0
    print(
        f"gymnasium-jsbsim {gjsb['version']} (JSBSim {gjsb['jsbsim']}), F-15 heading task, "
        "env steps/s:"
    )
    s5, s60, v64 = gjsb["single_5hz"], gjsb["single_60hz"], gjsb["vector64_60hz"]
    by_n = {r[0]: r[1] for r in rows}
    for label, fig, n in (
        (f"N = 1, 5 Hz ({s5['sim_steps']} JSBSim steps), stepping", s5["stepping"], 1),
        ("N = 1, 5 Hz, with its resets", s5["with_resets"], 1),
        (f"N = 1, 60 Hz ({s60['sim_steps']} JSBSim step), stepping", s60["stepping"], 1),
        ("N = 1, 60 Hz, with its resets", s60["with_resets"], 1),
        ("N = 64, 60 Hz, SyncVectorEnv", v64["with_resets"], 64),
    ):
        ours = by_n.get(n)
        ratio = f"flightctl {ours / fig:,.1f}x" if ours else ""
        print(f"  {label:<44}{fig:>10,.0f}   {ratio}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
