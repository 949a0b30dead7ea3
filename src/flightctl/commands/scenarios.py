"""The ``scenarios`` command: list the shipped scenario library (``flightctl scenarios``).

Each scenario is a TOML file of ``flightctl/data`` (``flightctl.sim.scenario.library_scenarios``);
its description is the comment at the top of its file. Any of them is accepted by name wherever a
scenario is (``simulate --scenario``, league specs).
"""

from __future__ import annotations

import sys

from flightctl.commands import emit_json


def build(name: str, p) -> None:
    """Fill in the parser of the ``scenarios`` command."""
    p.description = (
        "List the shipped scenarios (the paper's manoeuvre and the league's library): name, "
        "duration, the flight condition of the file, the outer loops it flies (altitude, "
        "flight_path, load_factor, heading: shared by every controller), the command steps "
        "and what it is for. A league flies each of them from a fresh trim at every point of "
        "its condition grid. The benchmark scenarios that fly their own loop from a stated "
        "state (AeroBench's GCAS) follow; leagues do not fly them."
    )
    p.add_argument("--json", action="store_true", help="machine-readable list on stdout")
    p.set_defaults(handler=_list)


def _description(text: str) -> str:
    lines = []
    for line in text.splitlines():
        if not line.startswith("#"):
            break
        lines.append(line.lstrip("#").strip())
    return " ".join(x for x in lines if x)


def _angle(value) -> str:
    return value if value == "trim" else f"{value:g}"


def _steps(sc) -> list[dict]:
    """Each step's commands: the angles the scenario gives (an angle a loop sets is left out)
    and the loops' mission commands."""
    out = []
    for c in sc.commands:
        step = {"time_s": c.time_s}
        for key in ("alpha_deg", "beta_deg", "phi_deg"):
            if getattr(c, key) is not None:
                step[key] = getattr(c, key)
        step.update(dict(c.mission))
        out.append(step)
    return out


def _step_text(step: dict) -> str:
    names = {"alpha_deg": "alpha", "beta_deg": "beta", "phi_deg": "phi"}
    parts = [f"{names.get(k, k)} {_angle(v)}" for k, v in step.items() if k != "time_s"]
    return f"{step['time_s']:g} s: " + ", ".join(parts)


def _benchmarks() -> list[dict]:
    """The benchmark scenarios: each flies its own loop from a stated state."""
    from flightctl.sim.scenario import benchmark_scenarios, scenario

    out = []
    for name, text in benchmark_scenarios().items():
        sc = scenario(name)
        out.append(
            {
                "name": name,
                "duration_s": sc.duration_s,
                "description": _description(text),
                "initial_state": sc.initial_state.to_dict() if sc.initial_state else None,
                "loop": sc.loop.to_dict() if sc.loop else None,
            }
        )
    return out


def _list(args) -> int:
    from flightctl.sim.scenario import library_scenarios, scenario

    out = []
    for name, text in library_scenarios().items():
        sc = scenario(name)
        out.append(
            {
                "name": name,
                "duration_s": sc.duration_s,
                "speed_fps": sc.speed_fps,
                "altitude_ft": sc.altitude_ft,
                "description": _description(text),
                "loops": list(sc.loops),
                "commands": _steps(sc),
            }
        )
    benchmarks = _benchmarks()
    if args.json:
        emit_json({"scenarios": out, "benchmarks": benchmarks})
        return 0
    for s in out:
        steps = "; ".join(_step_text(c) for c in s["commands"])
        loops = f"; outer loops: {', '.join(s['loops'])}" if s["loops"] else ""
        sys.stdout.write(
            f"{s['name']}\n"
            f"  {s['duration_s']:g} s; written at {s['speed_fps']:g} ft/s, "
            f"{s['altitude_ft']:g} ft{loops}\n"
            f"  {s['description']}\n"
            f"  commands [deg, ft, g]: {steps}\n"
        )
    for b in benchmarks:
        loop = b["loop"] or {}
        sys.stdout.write(
            f"{b['name']} (benchmark: flies its own loop, {loop.get('controller', '?')} on "
            f"{loop.get('plant_aero', '?')})\n"
            f"  {b['duration_s']:g} s from a stated state\n"
            f"  {b['description']}\n"
        )
    return 0
