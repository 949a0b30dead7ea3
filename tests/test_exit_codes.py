"""A diverged or non-finite flight is a result, every JSON flightctl writes is JSON, every exit
code is documented, and error lines name their file and stay short (issue 16, items 7 and 8)."""

from __future__ import annotations

import ast
import errno
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def nan_gains(tmp_path) -> Path:
    """A gain file whose run is NaN from its first step (k1 = 1e300 overflows the law)."""
    path = tmp_path / "nan.toml"
    path.write_text("[gains]\nk1 = 1e300\n")
    return path


def test_a_run_that_becomes_nan_is_a_whole_json_document_with_its_own_exit_code(cli, nan_gains):
    code, out, err = cli("simulate", "--gains", nan_gains, "--duration-s", "0.5", "--json")
    assert code == 3, (code, err)  # not 2: the input was accepted, the flight diverged
    doc = json.loads(out, parse_constant=lambda c: pytest.fail(f"bare {c}"))  # all of it
    assert doc["status"] == "diverged" and doc["diverged"] is True
    assert doc["reason"].startswith("diverged at t = ") and "NaN" in doc["reason"]
    assert doc["non_finite"], doc["non_finite"]  # the numbers the run could not give ...
    for path in doc["non_finite"]:  # ... are null where they stand
        node = doc
        for key in path.split("."):
            node = node[key]
        assert node is None, (path, node)
    assert err == f"flightctl simulate: {doc['reason']}\n"


def test_a_diverged_run_writes_valid_files_and_a_clear_text_line(cli, nan_gains, tmp_path):
    out_dir = tmp_path / "out"
    code, out, err = cli("simulate", "--gains", nan_gains, "--duration-s", "0.5", "--out", out_dir)
    assert code == 3, err
    text = (out_dir / "summary.json").read_text()
    doc = json.loads(text, parse_constant=lambda c: pytest.fail(f"bare {c} in summary.json"))
    assert doc["status"] == "diverged" and doc["non_finite"]
    assert "DIVERGED (diverged at t = " in out.splitlines()[0]
    assert "null in JSON" in out  # the text says which numbers are missing
    assert err.startswith("flightctl simulate: diverged at t = ") and len(err.splitlines()) == 1


def test_a_completed_run_has_status_completed_and_exit_code_0(cli):
    code, out, _ = cli("simulate", "--duration-s", "0.1", "--json")
    doc = json.loads(out)
    assert code == 0 and doc["status"] == "completed" and doc["non_finite"] == []


def test_a_tiny_gain_is_flown_and_its_unbounded_lyapunov_set_is_null_not_a_traceback(cli, tmp_path):
    """k1 = 1e-300 is inside k1's interval (0, inf); D1's radius c1^2 c2^2 / (2 mu1 k1 (1 -
    c1)) then overflows: it is +inf (null in JSON), not a ZeroDivisionError after the flight."""
    gains = tmp_path / "tiny.toml"
    gains.write_text("[gains]\nk1 = 1e-300\n")
    code, out, err = cli("simulate", "--gains", gains, "--duration-s", "0.5", "--json")
    assert code in (0, 3), err
    doc = json.loads(out)
    assert doc["lyapunov"]["d1"]["radius_sq"] is None
    assert "lyapunov.d1.radius_sq" in doc["non_finite"]


def test_lyapunov_bounds_take_their_limit_when_a_product_underflows():
    from flightctl.metrics.lyapunov import _ratio

    assert _ratio(2.0, 4.0) == 0.5
    assert _ratio(1.0, 1e-300 * 1e-300) == float("inf")  # the denominator underflowed to 0
    assert _ratio(0.0, 0.0) == 0.0


def test_a_full_disk_names_the_file_that_could_not_be_written(cli, tmp_path, monkeypatch):
    import flightctl.io as fio

    assert cli("simulate", "--duration-s", "0.1")[0] == 0  # built and cached before the disk fills

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(fio.os, "fsync", full)
    out_dir = tmp_path / "out"
    code, _, err = cli("simulate", "--duration-s", "0.1", "--out", out_dir)
    assert code == 1
    # "[Errno 28] No space left on device" alone named no file: now the first one written
    assert re.fullmatch(
        rf"flightctl simulate: failed: {re.escape(str(out_dir))}/[\w.]+: No space left on device\n",
        err,
    ), err
    assert not [p for p in out_dir.rglob("*") if p.name.endswith(".tmp")]  # no half file


def test_an_error_that_echoes_a_huge_input_is_cut_to_one_short_line(cli, tmp_path):
    from flightctl.cli import MAX_MESSAGE_CHARS

    spec = tmp_path / "spec.toml"
    key = "k" * 100_000
    spec.write_text(
        f'[campaign]\nname = "x"\nruns = 1\nseed = 1\ncontrollers = ["backstepping"]\n{key} = 1\n'
    )
    code, _, err = cli("campaign", "check", spec)
    assert code == 2 and len(err.splitlines()) == 1
    assert len(err) < MAX_MESSAGE_CHARS + 100, len(err)
    assert err.startswith(f"flightctl campaign: error: {spec}: ")
    assert "characters cut" in err or len(err) < 500
    code, _, err = cli("simulate", "--scenario", "s" * 100_000)
    assert code == 2 and len(err) < MAX_MESSAGE_CHARS + 100, len(err)


# ----------------------------------------------------------------------------- exit codes
def test_every_command_and_every_exit_code_is_in_the_documented_table():
    from flightctl.commands import COMMAND_EXITS, COMMANDS, EXIT_CODES

    hook = _docs_hook()
    table = hook.generate("exit-codes", None)
    for code in EXIT_CODES:
        assert f"| {code} |" in table or f"`{code}`" in table, code
    for command in COMMANDS:
        assert f"`flightctl {command}" in table, command
    for command, codes in COMMAND_EXITS.items():
        assert set(codes) <= set(EXIT_CODES), command
    page = (ROOT / "docs" / "reference" / "cli.md").read_text()
    assert "<!-- flightctl:exit-codes -->" in page


def test_only_the_commands_that_fly_one_run_can_exit_3_and_the_cli_says_so():
    from flightctl.cli import EPILOG
    from flightctl.commands import COMMAND_EXITS, EXIT_DIVERGED

    assert EXIT_DIVERGED == 3 and "3 the flight diverged" in EPILOG
    assert [c for c, codes in COMMAND_EXITS.items() if "3" in codes] == ["simulate", "checkcase"]


def _docs_hook():
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "flightctl_docs_hook", ROOT / "docs" / "hooks" / "flightctl_docs.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# ----------------------------------------------------------------------------- JSON writers
def test_every_json_flightctl_writes_refuses_nan():
    """Every ``json.dump``/``json.dumps`` in the package either passes ``allow_nan=False`` (a
    document every parser reads; ``flightctl.io.json_text`` first makes NaN null) or only
    hashes (fingerprints, cache keys) or quotes a string."""
    hashing = re.compile(r"hashlib|sha256|fingerprint|key", re.I)
    offenders = []
    for path in sorted((ROOT / "src" / "flightctl").rglob("*.py")):
        tree = ast.parse(path.read_text(), str(path))
        lines = path.read_text().splitlines()
        for node in ast.walk(tree):
            if not (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr in ("dump", "dumps")
                and isinstance(node.func.value, ast.Name)
                and node.func.value.id == "json"
            ):
                continue
            kw = {k.arg: k.value for k in node.keywords}
            safe = isinstance(kw.get("allow_nan"), ast.Constant) and kw["allow_nan"].value is False
            context = "\n".join(lines[max(0, node.lineno - 3) : node.end_lineno + 1])
            if not safe and not hashing.search(context) and not _quotes_a_string(node):
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert not offenders, f"JSON written without allow_nan=False: {offenders}"


def _quotes_a_string(node: ast.Call) -> bool:
    """``json.dumps(value)`` used to quote a value inside a message or a key (not a file)."""
    return len(node.args) == 1 and not node.keywords and isinstance(node.args[0], ast.Name)


def test_json_text_makes_non_finite_numbers_null_and_lists_where():
    import numpy as np

    from flightctl.io import json_text, non_finite_paths

    doc = {"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": np.float64("-inf")}, "e": 2}
    assert json.loads(json_text(doc)) == {"a": None, "b": [1.0, None], "c": {"d": None}, "e": 2}
    assert non_finite_paths(doc) == ["a", "b[1]", "c.d"]


def test_a_manifest_with_a_non_finite_number_is_still_json(tmp_path):
    from flightctl.campaigns.manifest import write_json

    write_json(tmp_path / "run.json", {"wall_time_s": float("nan"), "status": "failed"})
    assert json.loads((tmp_path / "run.json").read_text()) == {
        "wall_time_s": None,
        "status": "failed",
    }
