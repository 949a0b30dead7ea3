"""The Slurm recipe of docs/howto/dask.md without a batch system: dask-jobqueue's
``SLURMCluster`` runs the scheduler in the client script, its own job script (what ``sbatch``
would run) is started here with bash as one worker, and the campaign flies a controller that
the script defined in ``__main__``: it reaches the job's worker with the tasks (no
``--preload``). The reference is the same campaign on threads in the same script."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("dask_jobqueue")
pytest.importorskip("pyarrow")

SCRIPT = '''
import subprocess, sys
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd
from dask_jobqueue import SLURMCluster

from flightctl import Backstepping, BacksteppingGains, gain, register_controller
from flightctl.campaigns.runner import run_campaign
from flightctl.campaigns.spec import load_spec


@dataclass(frozen=True)
class StiffGains(BacksteppingGains):
    k2: float = gain(12.0, "1/s", "rate-error gain")


@register_controller
@dataclass(frozen=True)
class Stiff(Backstepping):
    name = "script-stiff"
    gains: StiffGains = field(default_factory=StiffGains)


Path("spec.toml").write_text("""
[campaign]
name = "jobqueue"
runs = 2
seed = 3
controllers = ["script-stiff"]
chunk_runs = 1

[scenario]
source = "paper"
duration_s = 1.0

[uncertainty]
alpha0_deg = { distribution = "normal", std = 0.5 }
""")

cluster = SLURMCluster(
    cores=1, processes=1, memory="2GB", walltime="00:10:00", python=sys.executable,
    scheduler_options={"dashboard_address": None}, job_script_prologue=["echo job started"],
)
script = cluster.job_script()
assert "#SBATCH" in script and cluster.scheduler_address in script, script
Path("job.sh").write_text(script)
job = subprocess.Popen(["bash", "job.sh"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
try:
    spec = load_spec("spec.toml")
    run_campaign(spec, "dask", backend="dask", scheduler=cluster.scheduler_address)
finally:
    job.terminate()
    job.wait(timeout=60)
    cluster.close()
run_campaign(spec, "threads")
dask, threads = (pd.read_parquet(f"{d}/metrics.parquet") for d in ("dask", "threads"))
pd.testing.assert_frame_equal(dask, threads)
assert set(dask["controller"]) == {"script-stiff"} and not dask["diverged"].any()
print("ok", len(dask))
'''


@pytest.mark.slow  # ~40 s alone (a worker process, two campaigns); tests/test_plugins.py
# flies a script's controller on a LocalCluster in the default run
def test_the_slurm_recipe_flies_a_script_controller_on_a_job_worker(tmp_path):
    res = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(SCRIPT)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=900,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert res.stdout.split() == ["ok", "2"]
