"""Every how-to page runs as written: its commands, in order, in a fresh folder.

A page's commands are the lines of its ``sh``/``bash``/``shell`` blocks and the ``$ `` lines
of its ``console`` blocks (``\\`` continues a line); a ``toml`` block whose first line is
``# NAME.toml`` (or ``# NAME.toml: what it is``) is the file NAME.toml, written into the folder
where it appears. The folder is new and empty except ``examples/`` (the checkout's, which
the pages name as a user standing in the checkout would), so a page that uses a file it does
not make, or a folder another page made, fails here. Every command must exit 0 unless the
page's entry says otherwise.

**Adding a page**: list it in ``PAGES`` (a how-to page that is not listed fails
``test_every_howto_page_is_listed``). ``quick`` rewrites commands for the default run
(fewer samples; the page's own numbers are for the full size, run under ``-m slow``); ``skip``
names commands that cannot run here, with the reason (a cluster of your own, a browser).
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HOWTO = ROOT / "docs" / "howto"

SKIP_EVERYWHERE = (
    (r"^pip install", "the environment under test is installed already"),
    (r"^xdg-open", "opens a browser"),
    (r"tcp://HOST", "needs a Dask cluster of your own"),
)


@dataclass(frozen=True)
class Page:
    """How the test runs one how-to page."""

    quick: tuple[tuple[str, str], ...] = ()
    """(regex, replacement) applied to each command in the default run (reduced size)"""
    skip: tuple[tuple[str, str], ...] = ()
    """(regex, why) of commands not run here, besides ``SKIP_EVERYWHERE``"""
    exits: tuple[tuple[str, int], ...] = ()
    """(regex, exit code) of commands whose documented outcome is not 0"""
    quick_too_long: str = ""
    """non-empty: even reduced, the page runs only under ``-m slow`` (why)"""


PAGES: dict[str, Page] = {
    "actuators-sensors.md": Page(),
    "campaigns.md": Page(
        quick=((r"(campaign run \S+)", r"\1 --runs 2"),),
        quick_too_long="two campaigns' batched runs compile for minutes on a cold cache",
    ),
    "compile-cache.md": Page(),
    "controllers.md": Page(quick=((r"(simulate .*)", r"\1 --duration-s 2"),)),
    "dask.md": Page(
        quick=(
            (r"(campaign run \S+)", r"\1 --runs 2"),
            (r"(flightctl league --spec \S+)", r"\1 --samples 1"),
            (r"--dask-local \d+", "--dask-local 1"),
        ),
        skip=((r"campaign run spec\.toml", "spec.toml stands for your own spec"),),
        quick_too_long="the default league at one sample is still every controller x cell",
    ),
    "falsify.md": Page(
        quick=((r"(falsify --spec \S+ --out \S+)", r"\1 --budget 8"),),
        exits=((r"simulate --scenario f16_low/counterexample\.toml", 3),),
        quick_too_long="a falsification at the page's size takes minutes",
    ),
    "interactive-reports.md": Page(
        quick=((r"(campaign run \S+)", r"\1 --runs 2"),),
        quick_too_long="reproduce flies and draws the paper's whole Sec. V",
    ),
    "league.md": Page(
        quick=((r"(flightctl league --spec \S+)", r"\1 --samples 1"),),
        quick_too_long="the default league at one sample is still every controller x cell",
    ),
    "notebooks.md": Page(),
    "replay-3d.md": Page(
        quick=((r"--runs 4 --acmi-samples 2", "--runs 2 --acmi-samples 1"),),
        quick_too_long="its campaign's batched runs compile for minutes on a cold cache",
    ),
    "rl.md": Page(
        skip=((r"train_residual_ppo", "needs the rl extra (PyTorch), which `all` leaves out"),),
        quick_too_long="flightctl envs flies episodes of every league controller",
    ),
    "scenario-files.md": Page(),
    "simulate.md": Page(),
    "tuning.md": Page(),
    "wind-turbulence-failures.md": Page(),
}


def commands(page: Path) -> list[tuple[str, str]]:
    """("file", "NAME\\ntext") and ("run", command) of ``page``, in the page's order."""
    out: list[tuple[str, str]] = []
    lines = page.read_text().splitlines()
    i = 0
    while i < len(lines):
        m = re.match(r"^```(\w+)", lines[i])
        if not m:
            i += 1
            continue
        lang, body = m.group(1), []
        i += 1
        while i < len(lines) and not lines[i].startswith("```"):
            body.append(lines[i])
            i += 1
        i += 1
        if lang == "toml" and body:
            named = re.match(r"^# ([\w./-]+\.toml)\b", body[0])
            if named:
                out.append(("file", named.group(1) + "\n" + "\n".join(body) + "\n"))
        elif lang in ("sh", "bash", "shell", "console"):
            text = "\n".join(body).replace("\\\n", " ")
            for line in text.splitlines():
                if lang == "console":
                    if not line.startswith("$ "):
                        continue
                    line = line[2:]
                line = line.strip()
                if line and not line.startswith("#"):
                    out.append(("run", line))
    return out


def _env() -> dict:
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env.pop("FLIGHTCTL_EXAMPLE_QUICK", None)
    return env


def run_page(name: str, folder: Path, quick: bool) -> list[str]:
    """Run page ``name``'s commands in ``folder``; the commands run (for the failure text)."""
    entry = PAGES[name]
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "examples").symlink_to(ROOT / "examples")
    done: list[str] = []
    for kind, item in commands(HOWTO / name):
        if kind == "file":
            file, text = item.split("\n", 1)
            (folder / file).parent.mkdir(parents=True, exist_ok=True)
            (folder / file).write_text(text)
            done.append(f"(wrote {file})")
            continue
        if any(re.search(rx, item) for rx, _ in (*SKIP_EVERYWHERE, *entry.skip)):
            continue
        cmd = item
        if quick:
            for rx, repl in entry.quick:
                cmd = re.sub(rx, repl, cmd)
        want = next((code for rx, code in entry.exits if re.search(rx, item)), 0)
        res = subprocess.run(
            ["bash", "-c", cmd], cwd=folder, env=_env(), capture_output=True, text=True,
            timeout=1800,
        )  # fmt: skip
        done.append(cmd)
        assert res.returncode == want, (
            f"{name}: `{cmd}` exited {res.returncode} (want {want}) after\n  "
            + "\n  ".join(done[:-1])
            + f"\nstderr: {res.stderr[-1500:]}"
        )
    return done


def test_every_howto_page_is_listed():
    pages = sorted(p.name for p in HOWTO.glob("*.md"))
    missing = [p for p in pages if p not in PAGES]
    assert not missing, f"how-to pages the docs test does not run: {missing} (list them in PAGES)"
    gone = [p for p in PAGES if p not in pages]
    assert not gone, f"PAGES lists pages that do not exist: {gone}"


def test_commands_are_read_in_order_with_files_and_continuations(tmp_path):
    page = tmp_path / "p.md"
    page.write_text(
        "```toml\n# a.toml: a file\nx = 1\n```\n\n```sh\nflightctl one \\\n  --two  # why\n"
        "# a comment\n```\n\n```console\n$ flightctl three\noutput\n```\n\n```\nnot run\n```\n"
    )
    assert commands(page) == [
        ("file", "a.toml\n# a.toml: a file\nx = 1\n"),
        ("run", "flightctl one    --two  # why"),
        ("run", "flightctl three"),
    ]


QUICK = [n for n, p in PAGES.items() if not p.quick_too_long]


@pytest.mark.parametrize("name", QUICK)
def test_a_howto_page_runs_as_written_at_reduced_size(name, tmp_path):
    run_page(name, tmp_path / "work", quick=True)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(PAGES))
def test_a_howto_page_runs_as_written_at_full_size(name, tmp_path):
    run_page(name, tmp_path / "work", quick=False)
