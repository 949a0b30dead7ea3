"""A league flown at the points of every entry's bandwidth family: the same controller under
two labels ties it in every comparison, a controller entered at twice its gains lands on its
front and is not better than itself, a resumed league equals an uninterrupted one, and a league
in which every controller fails every cell (a tracking bound no run can meet) says so."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from flightctl.league.runner import MANIFEST, run_league
from flightctl.league.spec import from_text
from tests.league.test_league import UNCERTAINTY

pytest.importorskip("pyarrow")

FRONTS = (
    """
[league]
name = "fronts"
samples = 6
seed = 5
chunk_runs = 3
controllers = ["backstepping", "twin", "hot"]
scenarios = ["paper"]
duration_s = 2.0

[conditions]
speed_fps = [500.0]
altitude_ft = [10000.0]

[controller.twin]
type = "backstepping"

[controller.hot]
type = "backstepping"
gains = { k1 = 6.0, k2 = 16.0 }

[report]
bootstrap = 500
"""
    + UNCERTAINTY
)
"""backstepping, the same under another label, and backstepping at twice its gains (s = 2 of
its family), each at the five default points: 3 x 5 x 6 runs of 2 s in one cell"""


def _metrics(out) -> pd.DataFrame:
    return pd.read_parquet(Path(out) / "metrics.parquet")


def _results(out) -> dict:
    return json.loads((Path(out) / "league.json").read_text())


@pytest.fixture(scope="module")
def fronts(tmp_path_factory):
    spec = from_text(FRONTS, "fronts.toml")
    out = tmp_path_factory.mktemp("fronts") / "ref"
    res = run_league(spec, out, workers=2)
    return spec, out, res


def test_every_entry_flies_every_point_of_its_family(fronts):
    spec, out, res = fronts
    df = _metrics(out)
    assert len(df) == 3 * 5 * 6 and res.runs_computed == 90
    assert sorted(set(df["point"])) == list(spec.points)
    bs = df[df["controller"] == "backstepping"]
    hot = df[df["controller"] == "hot"]
    for s in spec.points:  # the gains each run flew: the family's at its point
        assert (bs[bs["point"] == s]["gain_k1"] == 3.0 * s).all()
        assert (hot[hot["point"] == s]["gain_k2"] == 16.0 * s).all()
    # hot at s is backstepping at 2 s: the same gains, the same numbers, bit for bit
    for s in (0.5, 2**-0.5, 1.0):
        a = hot[hot["point"] == s].reset_index(drop=True)
        b = bs[bs["point"] == 2 * s].reset_index(drop=True)
        assert a["rms_norm_error_deg"].equals(b["rms_norm_error_deg"]), s
    png = sorted((out / "figures" / "fronts").glob("*.png"))
    assert len(png) == 1 and png[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_same_controller_under_two_labels_ties(fronts):
    cell = _results(fronts[1])["cells"][0]
    twins = [c for c in cell["comparisons"] if {c["a"], c["b"]} == {"backstepping", "twin"}]
    assert twins and len(twins) == len(cell["levels"])
    for c in twins:
        assert c["verdict"] == "tie" and c["difference"] == 0.0 and c["ci"] == [0.0, 0.0]


def test_a_controller_at_twice_its_gains_is_not_better_than_itself(fronts):
    r = _results(fronts[1])
    cell = r["cells"][0]
    common = [i for i, lv in enumerate(cell["levels"]) if lv["kind"] == "common"]
    assert common, cell["levels"]
    pairs = [c for c in cell["comparisons"] if {c["a"], c["b"]} == {"backstepping", "hot"}]
    assert pairs
    for c in pairs:
        assert c["verdict"] in ("tie", "edge"), c
        if c["level"] in common:
            assert c["difference"] == 0.0  # one front: the same points on the shared range
    assert r["overall"]["hot"]["wins"] == r["overall"]["backstepping"]["wins"] == 0


def test_a_resumed_league_with_fronts_equals_an_uninterrupted_one(fronts, tmp_path):
    spec, ref, _ = fronts
    out = tmp_path / "resumed"

    def stop(k):
        if k == 0:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_league(spec, out, on_chunk=stop, figures=False)
    assert json.loads((out / MANIFEST).read_text())["status"] == "interrupted"
    res = run_league(spec, out, resume=True, figures=False)
    assert res.chunks_reused == 1 and res.chunks_computed == 1
    pd.testing.assert_frame_equal(_metrics(out), _metrics(ref))
    assert _results(out) == _results(ref)


def test_a_league_where_every_controller_fails_every_cell(tmp_path):
    """A phi bound of 0.001 deg: no run can meet it. Every run is a tracking failure, every
    controller fails the cell at every point, and the league says so."""
    text = FRONTS.replace("[report]", "[failure]\nmax_error_phi_deg = 0.001\n\n[report]")
    text = text.replace("samples = 6", "samples = 3")
    res = run_league(from_text(text, "failing.toml"), tmp_path / "fail", figures=False)
    df = _metrics(tmp_path / "fail")
    assert df["failed"].all() and (df["failure_kind"] == "tracking").all()
    assert df["failure_key"].str.match(r"phi error (above \+|below -)0\.001 deg").all()
    r = res.results
    cell = r["cells"][0]
    assert cell["verdict"] == "no comparison" and cell["winner"] is None
    assert {f["controller"] for f in r["failed_cells"]} == {"backstepping", "twin", "hot"}
    for c in ("backstepping", "twin", "hot"):
        f = cell["controllers"][c]
        assert f["fails_cell"] and f["failed"] == f["runs"] == 15
        assert f["failed_by_kind"] == {"diverged": 0, "envelope": 0, "tracking": 15}
        assert f["failure_share_cp"][1] == 1.0
    assert r["cells_summary"]["decided"] == 0 and r["cells_summary"]["no_comparison"] == 1
    md = (tmp_path / "fail" / "league.md").read_text()
    assert "fails the cell at every point of its family" in md
