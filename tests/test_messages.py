"""Messages name the key the user wrote; a flag and ``--option`` that disagree are refused; the
league takes INDI's own gains (issue 16, item 8)."""

from __future__ import annotations

import json

import pytest


@pytest.mark.parametrize(
    "line,key",
    [
        ("filter_omega_rps = -1.0", "gains.filter_omega_rps"),
        ("filter_zeta = 0.0", "gains.filter_zeta"),
        ("autothrottle_kp_per_fps = -1.0", "gains.autothrottle_kp_per_fps"),
        ("k2 = 0.0", "gains.k2"),
        ("filter_omega_rps = 1e5", "gains.filter_omega_rps"),  # too fast for the step
    ],
)
def test_a_bad_gain_is_named_as_the_gain_file_writes_it(cli, tmp_path, line, key):
    gains = tmp_path / "g.toml"
    gains.write_text(f"[gains]\n{line}\n")
    code, _, err = cli("simulate", "--gains", gains, "--duration-s", "0.05")
    assert code == 2 and f"{key} " in err, err
    assert "gains.omega_rps" not in err and "gains.zeta " not in err


def test_a_gain_below_what_the_filter_can_discretise_is_refused_with_its_interval(cli, tmp_path):
    """A bandwidth of 1e-300 rad/s is inside (0, inf), but omega^2 underflows in the filter's
    step and the run was NaN from its first step: the declared interval starts at 1e-6."""
    from flightctl.control.command_filter import MIN_OMEGA_RPS, CommandFilter

    gains = tmp_path / "g.toml"
    gains.write_text("[gains]\nfilter_omega_rps = 1e-300\n")
    code, _, err = cli("simulate", "--gains", gains, "--duration-s", "0.05")
    assert code == 2 and "gains.filter_omega_rps must be a number in [1e-06, inf)" in err, err
    phi, gam = CommandFilter.discretize_expr(MIN_OMEGA_RPS, 1.0, 0.005)
    import casadi as ca
    import numpy as np

    assert np.all(np.isfinite(np.array(ca.DM(phi)))) and np.all(np.isfinite(np.array(ca.DM(gam))))
    want = CommandFilter(omega_rps=MIN_OMEGA_RPS).discretize(0.005)  # SciPy's expm
    np.testing.assert_allclose(np.array(ca.DM(phi)), want[0], rtol=1e-9, atol=1e-15)


def test_a_negative_network_seed_names_the_option(cli):
    code, _, err = cli(
        "simulate",
        "--controller",
        "adaptive",
        "--option",
        "seed=-1",
        "--duration-s",
        "0.05",
    )
    assert code == 2 and "seed = -1 must be a whole number >= 0" in err, err
    assert "expected non-negative integer" not in err


@pytest.mark.parametrize(
    "args,needle",
    [
        (["--option", "hidden=12", "--hidden", "20"], "--hidden 20 and --option hidden=12 disagree"),
        (["--option", "hidden=12", "--option", "hidden=20"], "--option hidden=12 and --option hidden=20 disagree"),
        (["--adaptive-form", "R2", "--option", "form=R1"], "--adaptive-form R2 and --option form=R1 disagree"),
    ],
)  # fmt: skip
def test_a_flag_and_an_option_that_disagree_are_refused(cli, args, needle):
    code, _, err = cli("simulate", "--controller", "adaptive", *args, "--duration-s", "0.05")
    assert code == 2 and needle in err, err


def test_a_flag_and_an_option_that_agree_fly(cli):
    code, out, err = cli(
        "simulate", "--controller", "adaptive", "--hidden", "12", "--option",
        "hidden=12", "--duration-s", "0.05", "--json",
    )  # fmt: skip
    assert code == 0, err
    assert json.loads(out)["options"]["hidden"] == "12"


def test_tune_refuses_an_option_given_twice_with_two_values(cli, tmp_path):
    code, _, err = cli(
        "tune", "--controller", "adaptive", "--samples", "2", "--out", tmp_path / "o",
        "--option", "hidden=5", "--option", "hidden=6",
    )  # fmt: skip
    assert code == 2 and "--option hidden=5 and --option hidden=6 disagree" in err, err
    assert not (tmp_path / "o").exists()


# ----------------------------------------------------------------------------- league
LEAGUE = """\
[league]
name = "indi-gains"
samples = 1
seed = 1
controllers = ["indi"]
scenarios = ["paper"]

[conditions]
speed_fps = [500.0]
altitude_ft = [10000.0]

[controller.indi]
{extra}
"""


def test_the_league_takes_indi_gains_inline_and_from_a_file(tmp_path):
    from flightctl.league.spec import from_text

    (tmp_path / "indi_gains.toml").write_text('controller = "indi"\n[gains]\nk2 = 11.0\n')
    text = LEAGUE.format(extra='gains_file = "indi_gains.toml"\ngains = { k1 = 2.5 }')
    spec = from_text(text, "league.toml", tmp_path)
    assert spec.configs()["indi"].gains()["k1"] == 2.5
    assert spec.configs()["indi"].gains()["k2"] == 11.0


def test_the_league_still_names_a_bad_indi_gain(tmp_path):
    from flightctl.league.spec import from_text

    with pytest.raises(
        ValueError, match=r"controller\.indi\.gains must be gains of indi.*gains\.k2"
    ):
        from_text(LEAGUE.format(extra="gains = { k2 = -1.0 }"), "league.toml", tmp_path)


def test_the_league_refuses_indi_without_actuators_naming_plant_actuators(tmp_path):
    from flightctl.league.spec import from_text

    text = LEAGUE.format(extra="gains = { k2 = 12.0 }") + "\n[plant]\nactuators = false\n"
    with pytest.raises(ValueError, match=r"plant\.actuators must be true: indi reads"):
        from_text(text, "league.toml", tmp_path)


def test_a_key_of_control_characters_is_printed_escaped_whole(cli, tmp_path):
    """A key from a file is echoed with every unprintable character escaped, not only the line
    breaks: an ESC cannot drive the terminal, and the name reads as the file writes it (a
    unit separator, which is no line break, stayed raw beside an escaped record separator)."""
    gains = tmp_path / "g.toml"
    gains.write_text('[gains]\n"\\u001b[31mred\\u001f\\u001e" = 1.0\n')
    code, _, err = cli("simulate", "--gains", gains, "--duration-s", "0.05")
    assert code == 2 and len(err.splitlines()) == 1, err
    assert "\\x1b[31mred\\x1f\\x1e" in err, err
    assert all(c.isprintable() for c in err.rstrip("\n")), repr(err)
