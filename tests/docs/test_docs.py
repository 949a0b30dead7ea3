"""The documentation cannot drift from the code: every name on the API pages has a docstring,
every key a parser accepts is documented, the CLI page covers every command, and the README's
test command is the one CI runs. (``mkdocs build --strict`` itself runs in ``.ci/run``.)"""

from __future__ import annotations

import ast
import importlib.util
import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
FORMATS = DOCS / "reference" / "formats.md"


def load_hook():
    spec = importlib.util.spec_from_file_location(
        "flightctl_docs_hook", DOCS / "hooks" / "flightctl_docs.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def api_names() -> list[tuple[str, str]]:
    out = []
    for page in sorted((DOCS / "reference" / "api").glob("*.md")):
        out += [(page.name, n) for n in re.findall(r"^::: (\S+)", page.read_text(), re.M)]
    return out


def test_every_public_name_is_on_an_api_page():
    import flightctl

    documented = {n.removeprefix("flightctl.") for _, n in api_names()}
    missing = [n for n in flightctl.__all__ if n not in documented and n != "__version__"]
    assert not missing, f"names of flightctl.__all__ on no API page: {missing}"


def test_every_name_on_the_api_pages_has_a_docstring():
    griffe = pytest.importorskip("griffe")
    pkg = griffe.load("flightctl", search_paths=[str(ROOT / "src")], resolve_aliases=True)
    names = api_names()
    assert len(names) > 40
    bare = []
    for page, name in names:
        obj = pkg[name.removeprefix("flightctl.")]
        target = obj.final_target if obj.is_alias else obj
        text = target.docstring.value.strip() if target.docstring else ""
        if not text:
            bare.append(f"{page}: {name}")
    assert not bare, "documented names without a docstring: " + ", ".join(bare)


def _accepted(message: str) -> set[str]:
    """The key names an error message lists after 'allowed:' or 'accepted:'."""
    tail = re.split(r"(?:allowed|accepted)(?: names)?: ", message, maxsplit=1)[1]
    return {w.strip("[] .") for w in tail.split(",") if w.strip("[] .")}


def _documented(key: str) -> bool:
    return f"`{key}`" in FORMATS.read_text() or f"`{key} " in FORMATS.read_text()


def test_every_scenario_key_the_parser_accepts_is_documented():
    from flightctl.sim.scenario import scenario_from_dict

    with pytest.raises(ValueError) as top:
        scenario_from_dict({"scenario": {"bogus": 1}})
    cmd = {"time_s": 0.0, "alpha_deg": "trim", "beta_deg": 0.0, "phi_deg": 0.0, "bogus": 1}
    doc = {"scenario": {"name": "x", "speed_fps": 500.0, "altitude_ft": 1e4, "duration_s": 1.0}}
    doc["scenario"]["command"] = [cmd]
    with pytest.raises(ValueError) as step:
        scenario_from_dict(doc)
    keys = _accepted(str(top.value))
    assert {"name", "speed_fps", "command"} <= keys
    for k in keys:
        assert _documented(f"scenario.{k}"), f"scenario.{k} is not in {FORMATS.name}"
    for k in _accepted(str(step.value)):
        assert _documented(f"scenario.command[].{k}"), f"scenario.command[].{k} undocumented"


def test_every_modeling_error_key_and_coefficient_is_documented(tmp_path):
    from flightctl.uncertainty.modeling_error import MOMENT_COEFFICIENTS, from_toml

    bad = tmp_path / "bad.toml"
    bad.write_text("[modeling_error]\nbogus = 1\n")
    with pytest.raises(ValueError) as err:
        from_toml(bad)
    keys = _accepted(str(err.value))
    assert keys == {"name", "factors", "percent"}
    for k in keys:
        assert _documented(f"modeling_error.{k}")
    for c in MOMENT_COEFFICIENTS:
        assert _documented(c), f"coefficient {c} undocumented"


def test_every_gain_file_and_tuning_file_key_is_documented(tmp_path):
    from flightctl.control.gain_file import gains_from_dict
    from flightctl.tuning.problem import read_tuning_file

    with pytest.raises(ValueError) as err:
        gains_from_dict({"bogus": 1})
    for k in _accepted(str(err.value)):
        assert _documented(k), f"gain file key {k} undocumented"
    tables = tmp_path / "t.toml"
    tables.write_text("[bogus]\n")
    with pytest.raises(ValueError) as err:
        read_tuning_file(tables)
    assert _accepted(str(err.value)) == {"bounds", "constraints", "cost"}
    cons = tmp_path / "c.toml"
    cons.write_text("[constraints]\nbogus = 1.0\n")
    with pytest.raises(ValueError) as err:
        read_tuning_file(cons)
    for k in _accepted(str(err.value)):
        assert _documented(f"constraints.{k}"), f"constraints.{k} undocumented"
    assert "<!-- flightctl:cost -->" in FORMATS.read_text()
    assert "`bounds.GAIN`" in FORMATS.read_text()


def _declared_key_tables(module_path: Path) -> set[str]:
    """Module-level NAME = {...: Key(...)} dicts of a spec module (found by parsing, so a new
    table the hook does not know about is found too)."""
    tree = ast.parse(module_path.read_text())
    out = set()
    for node in tree.body:
        target = node.targets[0] if isinstance(node, ast.Assign) else getattr(node, "target", None)
        value = node.value if isinstance(node, (ast.Assign, ast.AnnAssign)) else None
        if isinstance(target, ast.Name) and target.id.endswith("_KEYS") and value is not None:
            calls = [n for n in ast.walk(value) if isinstance(n, ast.Call)]
            if any(getattr(c.func, "id", "") == "Key" for c in calls):
                out.add(target.id)
    return out


def test_every_declared_spec_table_is_generated_on_the_formats_page():
    hook = load_hook()
    tables = hook._key_tables()
    text = FORMATS.read_text()
    for name in tables:
        assert f"<!-- flightctl:keys {name} -->" in text, f"{name} has no marker"
    covered = {id(keys) for keys, _ in tables.values()}
    from flightctl.campaigns import distributions, sensor_spec
    from flightctl.campaigns import spec as campaign
    from flightctl.league import spec as league

    src = ROOT / "src" / "flightctl"
    for module, path in (
        (campaign, src / "campaigns" / "spec.py"),
        (league, src / "league" / "spec.py"),
        (distributions, src / "campaigns" / "distributions.py"),
        (sensor_spec, src / "campaigns" / "sensor_spec.py"),
    ):
        for name in _declared_key_tables(path):
            if name == "DISTRIBUTION_KEYS":
                assert "<!-- flightctl:distributions -->" in text
                continue
            assert id(getattr(module, name)) in covered, f"{path.name}:{name} is not documented"
    # and the generated tables do list each key with its constraint
    plant = hook.keys_markdown("campaign.plant")
    for key, declared in campaign.PLANT_KEYS.items():
        assert f"| `{key}` |" in plant and declared.constraint.describe() in plant
    assert "<!-- flightctl:scalars -->" in text and "<!-- flightctl:gains -->" in text
    # the environment tables, whose keys and numbers flightctl.sim.environment declares
    from flightctl.sim import environment

    declared = _declared_key_tables(src / "sim" / "environment.py")
    generated = {id(keys) for keys, _ in hook.environment_tables().values()}
    assert {id(getattr(environment, n)) for n in declared} - {
        id(environment.TABLE_KEYS)
    } <= generated
    for table, (keys, numbers) in hook.environment_tables().items():
        assert f"<!-- flightctl:environment {table} -->" in text, f"[{table}] has no marker"
        md = hook.environment_markdown(table)
        assert all(f"| `{k}` |" in md for k in (*keys, *numbers)), table


def test_unit_of_reads_the_unit_from_the_key_name():
    hook = load_hook()
    assert hook.unit_of("dt_s") == "s"
    assert hook.unit_of("alpha0_deg") == "deg"
    assert hook.unit_of("p0_dps") == "deg/s"
    assert hook.unit_of("xcg_shift_cbar") == "fraction of the mean chord"
    assert hook.unit_of("controllers") == "-"


def test_the_cli_page_covers_every_command():
    from flightctl.commands import COMMANDS

    hook = load_hook()
    text = hook.cli_markdown()
    for name in COMMANDS:
        assert f"## `flightctl {name}`" in text, f"flightctl {name} missing from the CLI page"
    for sub in ("example", "check", "run", "summarize"):
        assert f"### `flightctl campaign {sub}`" in text
    assert "--controller" in text and "--out" in text
    assert "<!-- flightctl:cli -->" in (DOCS / "reference" / "cli.md").read_text()
    with pytest.raises(ValueError, match="unknown flightctl docs marker"):
        hook.expand("<!-- flightctl:nonsense -->")


def _ci_commands() -> list[str]:
    """The python commands of .ci/run, without leading VAR=value environment settings."""
    out = []
    for line in (ROOT / ".ci" / "run").read_text().splitlines():
        line = re.sub(r"^(?:[A-Z_][A-Z0-9_]*=\S*\s+)*", "", line.strip())
        if line.startswith("python -m "):
            out.append(line)
    return out


def test_the_readme_test_command_is_what_ci_runs():
    readme = (ROOT / "README.md").read_text()
    ci = _ci_commands()
    install = next(c for c in ci if "pip install" in c and "-e" in c)
    pytest_cmd = next(c for c in ci if c.startswith("python -m pytest"))
    assert "mkdocs build --strict" in " ".join(ci)
    extra = shlex.split(install)[-1]  # the '.[all]' of `pip install --quiet -e '.[all]'`
    expected = (
        f"python3 -m venv .venv && . .venv/bin/activate && pip install -e '{extra}' && {pytest_cmd}"
    )
    assert expected in readme, f"README's test command is not {expected!r}"


def test_the_readme_is_short_and_its_doc_links_resolve():
    readme = (ROOT / "README.md").read_text()
    words = len(re.findall(r"\S+", readme))
    assert words <= 1500, f"README has {words} words"
    links = re.findall(r"\]\((docs/[^)#]+)(?:#[^)]*)?\)", readme)
    assert len(links) >= 6
    for link in links:
        assert (ROOT / link).is_file(), f"README links to missing {link}"


EXAMPLES_NOT_YET_DOCUMENTED = {
    "train_residual_ppo.py": "landed with issue 20 (flightctl.envs) before this check: its "
    "names (flightctl.envs, envs.baselines, envs.sb3, io.json_text) await their API page",
}
"""example scripts exempt from the check below, with why (remove an entry once documented)"""


def test_every_name_the_examples_import_is_on_an_api_page():
    """A tutorial script uses only documented names: each ``from flightctl... import name`` of
    ``examples/`` is on an API page (as ``flightctl.name`` or under its module's path)."""
    import importlib

    documented = {n for _, n in api_names()}
    missing = []
    for script in sorted((ROOT / "examples").glob("*.py")):
        if script.name in EXAMPLES_NOT_YET_DOCUMENTED:
            continue
        for node in ast.walk(ast.parse(script.read_text())):
            if not (
                isinstance(node, ast.ImportFrom) and (node.module or "").startswith("flightctl")
            ):
                continue
            for alias in node.names:
                full = f"{node.module}.{alias.name}"
                obj = getattr(importlib.import_module(node.module), alias.name)
                top = getattr(importlib.import_module("flightctl"), alias.name, None)
                if full in documented or (f"flightctl.{alias.name}" in documented and top is obj):
                    continue
                missing.append(f"{script.name}: {full}")
    assert not missing, "names the examples import that no API page documents: " + ", ".join(
        missing
    )


def test_nothing_cites_notes_that_do_not_ship():
    """The code and the docs cite the project's own pages (docs/theory/...), never the
    developers' notes, which do not ship with the project."""
    pattern = re.compile(r"theory note|shared/(design|reference|paper)")
    hits = []
    for base in ("src", "docs", "examples", "bench"):
        for path in sorted((ROOT / base).rglob("*")):
            if path.is_file() and path.suffix in (".py", ".md", ".toml", ".json", ".txt"):
                for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
                    if pattern.search(line):
                        hits.append(f"{path.relative_to(ROOT)}:{n}")
    if pattern.search((ROOT / "README.md").read_text()):
        hits.append("README.md")
    assert not hits, "cites notes that do not ship: " + ", ".join(hits)
