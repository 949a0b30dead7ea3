"""``flightctl league`` and ``flightctl scenarios``: the example runs (at reduced size); every
bad input is one line, exit code 2, and nothing is written."""

from __future__ import annotations

import json

import pytest

from flightctl.cli import main
from flightctl.league.spec import example_spec
from flightctl.sim.scenario import library_scenarios, scenario

pytest.importorskip("pyarrow")

SHORT = "duration_s = 2.0\n"
"""the example's own commented duration line, uncommented and shortened for the test"""


def test_example_prints_the_spec(capsys):
    assert main(["league", "example"]) == 0
    assert capsys.readouterr().out == example_spec()


def test_the_example_runs_at_reduced_size(tmp_path, capsys):
    assert main(["league", "example"]) == 0
    text = capsys.readouterr().out
    assert "# duration_s = 20.0" in text
    spec = tmp_path / "league.toml"
    # 2.5 s: long enough for the one task no aircraft flies that soon
    spec.write_text(text.replace("# duration_s = 20.0", "duration_s = 2.5"))
    out = tmp_path / "out"
    args = ["league", "--spec", str(spec), "--out", str(out), "--samples", "2", "--workers", "2"]
    assert main([*args, "--json"]) == 0
    cap = capsys.readouterr()
    assert cap.err == ""  # no progress bar when stderr is not a terminal
    res = json.loads(cap.out)
    r = json.loads((out / "league.json").read_text())
    # cut to 2.5 s, one task is beyond any aircraft: the 25-deg capture at 800 ft/s and 5,000
    # ft pulls past 9 g by 2.12 s (not flown, counted against no controller)
    infeasible = [(f["scenario"], f["condition"]) for f in r["infeasible_cells"]]
    assert infeasible == [("high-alpha-capture", "V800-h5000-cg0.35")]
    assert res["infeasible_cells"] == r["infeasible_cells"]
    assert not [f for f in r["failed_cells"] if f["scenario"] == "high-alpha-capture"
                and f["condition"] == "V800-h5000-cg0.35"]  # fmt: skip
    assert "## Infeasible tasks" in (out / "league.md").read_text()
    # 6 controllers x 5 points of their families x 19 flown cells (of 20) x 2 samples
    assert res["samples"] == 2 and res["cells"] == 20 and res["runs_computed"] == 2 * 6 * 5 * 19
    assert r["league"]["controllers"] == [
        "backstepping",
        "adaptive",
        "two-timescale",
        "command-filtered",
        "indi",
        "command-filtered-adaptive",
    ]
    assert len(r["cells"]) == 20 and (out / "figures" / "heatmap.png").exists()
    fronts = sorted((out / "figures" / "fronts").glob("*.png"))
    assert len(fronts) == sum(c["flown"] for c in r["cells"])
    assert (out / "report.html").read_text().count("fronts-") >= len(fronts)
    # The same folder again: refused (resume it or use another folder), nothing changed.
    before = (out / "metrics.parquet").read_bytes()
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--resume" in err
    assert (out / "metrics.parquet").read_bytes() == before
    # Resumed when complete: nothing to fly, the same table.
    assert main([*args, "--resume"]) == 0
    assert "0 chunks computed, 19 reused" in capsys.readouterr().out
    assert (out / "metrics.parquet").read_bytes() == before


GOOD = """
[league]
samples = 2
seed = 1
controllers = ["backstepping"]
scenarios = ["paper"]
"""


@pytest.mark.parametrize(
    ("spec_text", "message"),
    [
        (GOOD.replace("samples = 2", "samples = 0"), "league.samples must be an int in [1,"),
        (GOOD + "colour = 1\n", "league must be a table with only the keys"),
        (GOOD.replace('["paper"]', '["nope"]'), "league.scenarios[0] must be a library scenario"),
        (GOOD.replace('["paper"]', '["missing.toml"]'), "no such file"),
        (GOOD.replace('["backstepping"]', '["mine"]'), "league.controllers[mine] must be"),
        (
            GOOD.replace('["backstepping"]', '["indi"]') + "[plant]\nactuators = false\n",
            "plant.actuators must be true: indi reads",
        ),
        (GOOD + 'alpha_relative_to_trim = ["bank-to-bank"]\n', "league.alpha_relative_to_trim"),
        (GOOD + "[conditions]\nspeed_fps = [-300.0]\n", "conditions.speed_fps must be"),
        (GOOD + "[conditions]\nxcg = [1.2]\n", "conditions.xcg must be"),
        (GOOD + '[report]\nmetric = "speed"\n', "report.metric must be one of"),
        (GOOD + "[controller.other]\n", "controller must be tables of entries"),
        (GOOD + "[controller.backstepping]\ngains = { k9 = 1.0 }\n", "unknown gain(s) k9"),
        (GOOD + "[controller.backstepping]\noptions = { size = 3 }\n", "has no option(s) size"),
        (
            GOOD + '[uncertainty]\nmass_rel = { distribution = "normal", std = -1.0 }\n',
            "uncertainty.mass_rel.std must be",
        ),  # fmt: skip
        (GOOD + "[gains]\nk2 = -5.0\n", "gains.k2 must be values admissible"),
        ("[league\n", "bad.toml"),
    ],
    ids=lambda v: v if isinstance(v, str) and len(v) < 30 else None,
)
def test_bad_spec_is_one_line_exit_2_nothing_written(tmp_path, capsys, spec_text, message):
    spec = tmp_path / "bad.toml"
    spec.write_text(spec_text)
    out = tmp_path / "out"
    assert main(["league", "--spec", str(spec), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("flightctl league: error: "), err
    assert message in err, err
    assert not out.exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["league"], "give --spec and --out"),
        (["league", "--spec", "x.toml"], "give --out"),
        (["league", "example", "--spec", "x.toml"], "'league example' takes no --spec"),
        (["league", "--spec", "x.txt", "--out", "OUT"], "must be a .toml file"),
        (["league", "--spec", "SPEC", "--out", "OUT", "--samples", "0"], "positive integer"),
        (["league", "--spec", "SPEC", "--out", "OUT", "--resume"], "cannot resume"),
        (["league", "--spec", "SPEC", "--out", "OUT", "--scheduler", " "], "--scheduler must be"),
    ],
)
def test_bad_flags_are_one_line_exit_2(tmp_path, capsys, args, message):
    spec = tmp_path / "good.toml"
    spec.write_text(GOOD)
    out = tmp_path / "out"
    args = [str(spec) if a == "SPEC" else str(out) if a == "OUT" else a for a in args]
    try:
        code = main(args)
    except SystemExit as exc:  # argparse's own errors (a bad --samples)
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert not out.exists()


def test_scenarios_lists_the_library(capsys):
    assert main(["scenarios", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)["scenarios"]
    names = [s["name"] for s in listed]
    assert names == list(library_scenarios())
    assert set(names) >= {
        "paper",
        "alpha-doublets",
        "bank-to-bank",
        "high-alpha-capture",
        "coordinated-turn",
    }
    for s in listed:
        sc = scenario(s["name"])
        assert s["description"] and s["duration_s"] == sc.duration_s
        assert len(s["commands"]) == len(sc.commands)
    assert main(["scenarios"]) == 0
    text = capsys.readouterr().out
    assert all(f"{n}\n" in text for n in names)


def test_library_scenarios_hold_what_their_names_say():
    peak = {
        n: max(abs(c.phi_deg or 0.0) for c in scenario(n).commands) for n in library_scenarios()
    }
    assert peak["bank-to-bank"] == 60.0 and peak["coordinated-turn"] == 30.0
    assert scenario("bank-to-bank").loops == ("altitude",)
    assert scenario("coordinated-turn").loops == ("altitude",)
    assert scenario("heading-change").loops == ("altitude", "heading")
    pull = scenario("load-factor-pull")
    assert max(dict(c.mission).get("load_factor_g", 1.0) for c in pull.commands) == 2.5
    hi = scenario("high-alpha-capture")
    assert max(c.alpha_deg for c in hi.commands if c.alpha_deg != "trim") == 25.0
    doublets = [c.alpha_deg for c in scenario("alpha-doublets").commands]
    assert doublets.count(5.5) == 2 and doublets.count(-0.5) == 2
