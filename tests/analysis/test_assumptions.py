"""Tests of the assumption checks of Lee & Kim (2001), Sec. III: the pointwise functions and the
envelope (``flightctl.analysis.assumptions``), the simulated manoeuvre (``flightctl.sim.manoeuvre``),
the report (``flightctl.report.assumptions``) and ``flightctl check-assumptions``."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from flightctl.analysis.assumptions import (
    PAPER_CLAIM_C1,
    EnvelopeGrid,
    assumption_function,
    check_envelope,
    check_trajectory,
    det_g1_closed_form,
    evaluate_points,
    min_abs_det_g1_all_phi,
    theta_max_lemma1,
    worst_phi,
)
from flightctl.analysis.trim import TrimCondition, trim
from flightctl.model.state import U, X
from flightctl.report.assumptions import AssumptionReport, json_safe
from flightctl.sim.manoeuvre import check_manoeuvre, manoeuvre_plant

ROOT = Path(__file__).resolve().parents[2]
# theory.md Sec. 1: "At trim (500 ft/s, 10,000 ft): g2 ~ [[0, -30.8, 5.0], [-8.06, 0, 0],
# [0, -1.45, -2.47]] rad/s^2 per rad", with the number of decimals printed for each entry.
THEORY_G2 = np.array([[0.0, -30.8, 5.0], [-8.06, 0.0, 0.0], [0.0, -1.45, -2.47]])
THEORY_G2_DECIMALS = np.array([[0, 1, 1], [2, 0, 0], [0, 2, 2]])
# theory.md Sec. 2: "Along the paper's maneuver the check gives max c1 = |g1a| |g1^{-1}| = 0.089".
THEORY_C1_POINTWISE = 0.089
COARSE = EnvelopeGrid(step_deg=15.0, phi_deg=(-90.0, 0.0, 90.0, 180.0))


@pytest.fixture(scope="module")
def plant():
    return manoeuvre_plant()


@pytest.fixture(scope="module")
def trimmed(plant):
    res = trim(plant, TrimCondition(500.0, 10_000.0))
    assert res.converged
    return res


@pytest.fixture(scope="module")
def manoeuvre():
    return check_manoeuvre()


def _states(rng, n, trimmed):
    x = np.tile(trimmed.state, (n, 1))
    x[:, X.ALPHA] = rng.uniform(math.radians(-10), math.radians(45), n)
    x[:, X.BETA] = rng.uniform(math.radians(-30), math.radians(30), n)
    x[:, X.PHI] = rng.uniform(-math.pi, math.pi, n)
    x[:, X.THETA] = rng.uniform(math.radians(-60), math.radians(60), n)
    x[:, [X.P, X.Q, X.R]] = rng.uniform(-1.0, 1.0, (n, 3))
    return x


def _eval(plant, x, u=(0.0, 0.0, 0.0)):
    """One point through the CasADi function, as NumPy arrays by output name."""
    out = assumption_function(plant)(x, 1500.0, np.asarray(u, dtype=float))
    names = assumption_function(plant).name_out()
    return {n: np.asarray(v, dtype=float) for n, v in zip(names, out)}


# ----------------------------------------------------------------------------- Lemma 1
def test_det_g1_matches_closed_form_at_random_points(plant, trimmed):
    rng = np.random.default_rng(1)
    x = _states(rng, 200, trimmed)
    vals = evaluate_points(plant, x, 1500.0, np.zeros(3))
    a, b, ph, th = x[:, X.ALPHA], x[:, X.BETA], x[:, X.PHI], x[:, X.THETA]
    # theory.md Sec. 1, typed independently of the library
    closed = -(np.cos(a) + np.tan(th) * (np.sin(a) * np.cos(ph) + np.tan(b) * np.sin(ph)))
    np.testing.assert_allclose(vals.det_g1, closed, rtol=1e-12, atol=1e-12)
    # and the determinant of the split's g1 matrix itself
    for k in range(5):
        g1 = _eval(plant, x[k])["g1"]
        assert np.linalg.det(g1) == pytest.approx(closed[k], rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("phi_deg", [0.0, 37.0, -120.0, 180.0])
def test_det_g1_is_minus_one_at_zero_angles(plant, trimmed, phi_deg):
    x = trimmed.state.copy()
    x[[X.ALPHA, X.BETA, X.THETA]] = 0.0
    x[X.PHI] = math.radians(phi_deg)
    assert _eval(plant, x)["det_g1"].item() == pytest.approx(-1.0, abs=1e-15)


def test_all_phi_bound_and_worst_phi_against_a_bank_sweep():
    rng = np.random.default_rng(2)
    a = rng.uniform(math.radians(-10), math.radians(45), 50)
    b = rng.uniform(math.radians(-30), math.radians(30), 50)
    t = rng.uniform(math.radians(-40), math.radians(40), 50)
    phis = np.linspace(-math.pi, math.pi, 20001)
    sweep = np.abs(
        -(
            np.cos(a)[:, None]
            + np.tan(t)[:, None]
            * (np.sin(a)[:, None] * np.cos(phis) + np.tan(b)[:, None] * np.sin(phis))
        )
    ).min(axis=1)
    np.testing.assert_allclose(min_abs_det_g1_all_phi(a, b, t), sweep, atol=1e-6)
    ph = worst_phi(a, b, t)
    at_worst = np.abs(np.cos(a) + np.tan(t) * (np.sin(a) * np.cos(ph) + np.tan(b) * np.sin(ph)))
    np.testing.assert_allclose(np.maximum(at_worst, 0), sweep, atol=1e-6)


def test_theta_max_lemma1_puts_det_on_the_threshold():
    a, b = math.radians(45.0), math.radians(30.0)
    tm = float(theta_max_lemma1(a, b, min_abs_det=0.0))
    assert math.degrees(tm) == pytest.approx(37.76, abs=0.01)  # tan = cos45 / hypot(sin45, tan30)
    assert float(min_abs_det_g1_all_phi(a, b, tm)) == pytest.approx(0.0, abs=1e-12)


# ----------------------------------------------------------------------------- norms and g2
def test_norms_against_numpy(plant, trimmed):
    rng = np.random.default_rng(3)
    x = _states(rng, 20, trimmed)
    u = rng.uniform(-0.3, 0.3, (20, 3))
    vals = evaluate_points(plant, x, 1500.0, u)
    for k in range(20):
        o = _eval(plant, x[k], u[k])
        assert vals.norm_g1a[k] == pytest.approx(np.linalg.norm(o["g1a"], 2), rel=1e-12)
        assert vals.norm_g1inv[k] == pytest.approx(
            np.linalg.norm(np.linalg.inv(o["g1"]), 2), rel=1e-9
        )
        assert vals.norm_h1[k] == pytest.approx(np.linalg.norm(o["h1"], 2), rel=1e-12)
        assert vals.sigma_g2[k, -1] == pytest.approx(
            1.0 / np.linalg.norm(np.linalg.inv(o["g2"]), 2), rel=1e-9
        )
        np.testing.assert_allclose(vals.h1u[k], (o["h1"] @ u[k]), rtol=1e-12, atol=1e-15)
        assert vals.c1[k] == pytest.approx(
            np.linalg.norm(o["g1a"], 2) * np.linalg.norm(np.linalg.inv(o["g1"]), 2), rel=1e-9
        )


def test_g2_at_the_paper_trim_matches_the_theory_note(plant, trimmed):
    g2 = _eval(plant, trimmed.state)["g2"]
    for i in range(3):
        for j in range(3):
            d = int(THEORY_G2_DECIMALS[i, j])
            assert round(float(g2[i, j]), d) == pytest.approx(THEORY_G2[i, j], abs=1e-12), (i, j)


def test_sigma_g2_positive_on_the_envelope(plant):
    env = check_envelope(plant, COARSE)
    assert env.min_sigma_g2 > 0.0
    assert env.holds["assumption6"]
    assert env.holds["lemma1"]  # |theta| <= 30 deg on the whole data box: det >= 0.18
    # The worst corner (alpha 45, |beta| 30, |theta| 30 deg), minimised over a fine bank-angle
    # sweep of det g1 = -(c_a + t_th (s_a c_ph + t_b s_ph)) written out here.
    a, b, th = math.radians(45), math.radians(30), math.radians(30)
    phi = np.linspace(-math.pi, math.pi, 200_001)
    det = -(math.cos(a) + math.tan(th) * (math.sin(a) * np.cos(phi) + math.tan(b) * np.sin(phi)))
    assert env.min_abs_det_g1_all_phi == pytest.approx(np.min(np.abs(det)), abs=1e-8)
    c1 = list(env.c1_by_theta_m.values())
    assert all(b >= a for a, b in zip(c1, c1[1:]))  # nested boxes
    json.dumps(env.to_dict(), allow_nan=False)


def test_singular_g1_in_a_too_large_box_is_reported_not_raised(plant):
    env = check_envelope(plant, EnvelopeGrid(step_deg=15.0, theta_max_deg=45.0, phi_deg=(0.0,)))
    assert not env.holds["lemma1"]  # beyond theta_m = 37.7 deg at alpha 45, beta 30
    assert env.min_abs_det_g1_all_phi == 0.0
    assert env.theta_m_lemma1_deg == pytest.approx(37.7, abs=0.1)
    assert env.sup_norm_g1inv > 1e12  # g1 numerically singular at the worst bank angle
    assert not env.holds["assumption5"]
    json.dumps(json_safe(env.to_dict()), allow_nan=False)
    assert json_safe({"c1": float("inf"), "x": np.float64(2.0)}) == {"c1": None, "x": 2.0}


# ----------------------------------------------------------------------------- the manoeuvre
def test_c1_along_the_manoeuvre_below_the_paper_claim(manoeuvre):
    assert not manoeuvre.diverged
    assert manoeuvre.max_c1 < PAPER_CLAIM_C1
    assert manoeuvre.max_c1_pointwise <= manoeuvre.max_c1
    assert manoeuvre.max_c1_pointwise == pytest.approx(THEORY_C1_POINTWISE, abs=0.002)
    # sup ||g1a|| sup ||g1^-1|| recomputed from the split and numpy's 2-norm on every 5th sample
    # of the same run (a subsample: its sup can only be lower, and the run is smooth).
    import casadi as ca

    from flightctl.analysis.affine import split_terms
    from flightctl.sim.closed_loop import ClosedLoopConfig
    from flightctl.sim.simulate import simulate

    plant = manoeuvre_plant()
    traj = simulate(ClosedLoopConfig())
    sup_a = sup_inv = 0.0
    for x in traj.states[::5]:
        sp = split_terms(plant, ca.DM(x), plant.thrust(x))
        sup_a = max(sup_a, np.linalg.norm(np.asarray(sp.g1a), 2))
        sup_inv = max(sup_inv, np.linalg.norm(np.linalg.inv(np.asarray(sp.g1)), 2))
    assert sup_a * sup_inv <= manoeuvre.max_c1 * (1 + 1e-12)
    assert sup_a * sup_inv == pytest.approx(manoeuvre.max_c1, rel=2e-3)
    assert manoeuvre.holds["assumption5"] and manoeuvre.holds["assumption5_paper_claim"]


def test_manoeuvre_lemma1_g2_and_h1(manoeuvre):
    assert manoeuvre.min_abs_det_g1 > 0.9  # theta stays below 30 deg, beta ~ 0
    assert manoeuvre.min_sigma_g2 > 1.0
    assert manoeuvre.holds["lemma1"] and manoeuvre.holds["assumption6"]
    # h1 u: well below a deg/s, a few % of the terms of x1_dot; the plain ratio to their sum
    # is ~1 at trim (where x1_dot = 0) and so is much larger
    assert 0.0 < manoeuvre.max_h1u_deg_s < 1.0
    assert manoeuvre.max_h1u_term_ratio < 0.1
    assert manoeuvre.max_h1u_ratio > 0.5
    assert manoeuvre.holds["assumption7"]


def test_check_trajectory_takes_any_trajectory_like_record(plant, trimmed):
    # steady trimmed flight, written out without the simulator
    n = 11
    run = SimpleNamespace(
        time_s=np.linspace(0.0, 1.0, n),
        states=np.tile(trimmed.state, (n, 1)),
        surfaces=np.tile(trimmed.input[[U.ELEVATOR, U.AILERON, U.RUDDER]], (n, 1)),
        diverged=False,
        reason="",
    )
    chk = check_trajectory(plant, run)
    assert chk.samples == n and chk.duration_s == pytest.approx(1.0)
    det = det_g1_closed_form(*trimmed.state[[X.ALPHA, X.BETA, X.PHI, X.THETA]])
    assert chk.min_abs_det_g1 == pytest.approx(abs(det), rel=1e-12)
    # near an equilibrium x1_dot = rest + h1 u ~ 0, so |h1 u| / |rest| ~ 1 (module docstring)
    assert chk.max_h1u_ratio == pytest.approx(1.0, abs=0.01)
    assert chk.holds["lemma1"] and chk.holds["assumption6"]
    with pytest.raises(RuntimeError, match="no sample"):
        check_trajectory(plant, SimpleNamespace(**{**vars(run), "time_s": np.zeros(0)}))


def test_report_combines_both_sets(manoeuvre, plant):
    env = check_envelope(plant, COARSE)
    rep = AssumptionReport(manoeuvre=manoeuvre, envelope=env, notes=("a note",))
    for key in ("lemma1", "assumption5", "assumption6"):
        assert rep.holds[key] == (manoeuvre.holds[key] and env.holds[key]), key
    assert rep.holds["assumption7"] == manoeuvre.holds["assumption7"]  # u = 0 on the grid
    d = json.loads(json.dumps(rep.to_dict(), allow_nan=False))
    assert d["max_c1"] == manoeuvre.max_c1 and d["paper_claim_c1"] == PAPER_CLAIM_C1
    assert d["envelope"]["grid"]["points"] == COARSE.size()
    assert d["all_hold"] == rep.all_hold and d["notes"] == ["a note"]
    text = rep.to_text()
    assert f"{manoeuvre.max_c1:.4f}" in text and f"{env.max_c1:.4f}" in text
    assert text.endswith("Note: a note\n")


# ----------------------------------------------------------------------------- the CLI
def _cli(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    return subprocess.run(
        [sys.executable, "-m", "flightctl.cli", "check-assumptions", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=300,
    )


def test_cli_json():
    res = _cli("--json", "--grid-step-deg", "15")
    assert res.returncode == 0, res.stderr
    d = json.loads(res.stdout)
    assert d["max_c1"] < d["paper_claim_c1"] == PAPER_CLAIM_C1
    for key in (
        "min_abs_det_g1",
        "min_sigma_g2",
        "max_h1u_ratio",
        "holds",
        "envelope",
        "manoeuvre",
    ):
        assert key in d
    assert set(d["holds"]) >= {"lemma1", "assumption5", "assumption6", "assumption7"}
    assert d["envelope"]["grid"]["step_deg"] == 15.0


def test_cli_text():
    res = _cli(
        "--grid-step-deg",
        "15",
        "--alpha-range-deg",
        "-10",
        "20",
        "--beta-range-deg",
        "-10",
        "10",
        "--theta-max-deg",
        "20",
    )
    assert res.returncode == 0, res.stderr
    assert "Assumption 5" in res.stdout and "0.13" in res.stdout


@pytest.mark.parametrize(
    "args, flag",
    [
        (("--alpha-range-deg", "-20", "20"), "--alpha-range-deg"),
        (("--beta-range-deg", "10", "-10"), "--beta-range-deg"),
        (("--theta-max-deg", "90"), "--theta-max-deg"),
        (("--grid-step-deg", "0"), "--grid-step-deg"),
        (("--grid-step-deg", "-1"), "--grid-step-deg"),
        (("--scenario", "nope"), "--scenario"),
    ],
)
def test_cli_bad_input_one_line_exit_2(args, flag):
    res = _cli(*args)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert flag in lines[0]
    assert "Traceback" not in res.stderr
    assert res.stdout == ""
