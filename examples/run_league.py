"""Run a small controller league from Python and read its ranking.

A league flies every controller on every scenario at every point of a flight-condition grid,
each cell trimmed afresh, at five points of each controller's bandwidth family, on the same
sampled uncertainty in every cell (paired comparisons), and compares the controllers at equal
effort along their fronts. ``run_league`` is what ``flightctl league --spec ... --out ...``
calls; it writes ``league.md``, ``league.json``, ``metrics.parquet`` and ``figures/``.

Run: ``python examples/run_league.py [OUT_DIR]`` (needs the ``campaign`` extra). It flies three
controllers x two scenarios x two conditions x 20 samples of 20 s; ``FLIGHTCTL_EXAMPLE_QUICK=1``
(the tests) flies two controllers, 4 samples and 2-s flights.
"""

import os
import sys
import tempfile
from pathlib import Path

from flightctl.league.runner import run_league
from flightctl.league.spec import from_text

QUICK = os.environ.get("FLIGHTCTL_EXAMPLE_QUICK") == "1"

SPEC = """\
[league]
name = "tutorial"
samples = {samples}
seed = 7
chunk_runs = 2
controllers = {controllers}
scenarios = ["paper", "bank-to-bank"]
{duration}

[conditions]
speed_fps = [500.0]
altitude_ft = [10000.0, 25000.0]

[uncertainty]
mass_rel = {{ distribution = "normal", std = 0.03 }}
actuator_tau_s = {{ distribution = "uniform", low = 0.035, high = 0.07 }}

[uncertainty.moment_factors]
distribution = "table1"
signs = "random"
magnitude = "uniform"

[report]
metric = "max_abs_error_phi_deg"
statistic = "median"
"""


def main(out: Path) -> None:
    text = SPEC.format(
        samples=4 if QUICK else 20,
        controllers='["backstepping", "indi"]' if QUICK else '["backstepping", "adaptive", "indi"]',
        duration="duration_s = 2.0" if QUICK else "",
    )
    spec = from_text(text, "tutorial league")
    result = run_league(spec, out, workers=2)
    res = result.results
    rep, summ = res["report"], res["cells_summary"]
    print(
        f"{result.cells} cells, {result.runs_computed} runs ({len(result.points)} points of "
        f"each controller's family); {rep['statistic']} {rep['metric']} compared at equal "
        f"effort: {summ['decided']} cells decided, {summ['partly_decided']} partly, "
        f"{summ['tied']} tied"
    )
    for name, o in res["overall"].items():
        print(
            f"  {name:13s} won {o['cells_won']} of {o['cells_flown']} cells; comparisons won "
            f"{o['wins']}, lost {o['losses']}, tied {o['ties']}; failed {o['cells_failed']} cells"
        )
    for cell in res["cells"]:
        print(f"  {cell['scenario']:13s} {cell['condition'] + ':':23s} {cell['verdict']}, "
              f"{cell['winner'] or 'no winner'}")  # fmt: skip
        for sentence in cell["sentences"][:2]:
            print(f"    supports: {sentence}")
    print("wrote", ", ".join(sorted(p.name for p in out.iterdir())))


if __name__ == "__main__":
    if len(sys.argv) > 1:
        main(Path(sys.argv[1]))
    else:
        with tempfile.TemporaryDirectory() as tmp:
            main(Path(tmp) / "league")
