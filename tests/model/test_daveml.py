"""Tests of the DAVE-ML reader (``flightctl.model.daveml``): the files' own check cases, the
tables' rules against SciPy, MathML against Python's math, and one-line errors."""

from __future__ import annotations

import gzip
import math

import casadi as ca
import numpy as np
import pytest
from scipy.interpolate import LinearNDInterpolator, RegularGridInterpolator

from flightctl.model.aero.daveml import DaveMLAero
from flightctl.model.aero.tables import TableAero
from flightctl.model.daveml import (
    SHIPPED,
    DaveMLError,
    Port,
    UnitError,
    load_shipped,
    parse,
    run_checks,
    shipped,
)
from flightctl.model.nesc_f16 import DaveMLPropulsion, mass_properties

EXACT = 1e-12
"""float arithmetic against the same expression evaluated by CasADi"""
RTD_DAVEML = 180.0 / 3.14159265
"""the F-16 file's own rad-to-deg constant (``rtd``: pi to 9 digits)"""
RTD_SL = 57.3
"""the Stevens & Lewis CZ formula's beta scale [deg] (``TableAero``)"""


@pytest.mark.parametrize("name", ["F16_aero", "F16_prop"])
def test_shipped_check_cases_pass_to_their_tolerances(name):
    model = load_shipped(name)
    results = run_checks(model)
    assert len(model.checks) == {"F16_aero": 16, "F16_prop": 9}[name]
    assert results, "no check values"
    failed = [r for r in results if not r.passed]
    assert not failed, "\n".join(
        f"{r.shot}: {r.var_id} = {r.got!r}, file {r.want!r} (tol {r.tol})" for r in failed
    )


def _aero_text() -> str:
    return gzip.decompress(shipped("F16_aero").read_bytes()).decode()


def test_a_changed_table_entry_fails_the_check_cases():
    # The nominal shot (alpha 5 deg, el 0) reads CX at (el 0, alpha 5): -.004 in the file.
    text = _aero_text().replace("-.022,-.020,-.021,-.004,", "-.022,-.020,-.021,-.014,", 1)
    assert text != _aero_text()
    failed = [r for r in run_checks(parse(text, "mutated.dml")) if not r.passed]
    assert any(r.var_id == "cx" and r.shot == "Nominal" for r in failed)


def test_every_shipped_file_parses_and_names_its_io():
    for name in SHIPPED:
        model = load_shipped(name)
        assert model.inputs and model.outputs, name
    ctrl = load_shipped("F16_control")
    assert {"keasCmd", "altCmd", "throttleTrim", "longStkTrim"} <= set(ctrl.inputs)
    assert set(ctrl.outputs) == {"el", "ail", "rdr", "PWR"}


def test_control_law_at_its_design_trim_gives_the_package_readme_surfaces():
    # F16_package_README Table 11: stick 12.96 % aft and throttle 13.9019 % give the horizontal
    # tail -3.2410 deg TED and power lever angle 13.9019 % (SAS and autopilot off).
    model = load_shipped("F16_control")
    given = {k: 0.0 for k in model.inputs}
    given.update(throttleTrim=0.139019, longStkTrim=0.1296382, altMsl=10013.0, Vequiv=287.8)
    res = model.evaluate(given, ["el", "PWR", "ail", "rdr"])
    assert res["el"] == pytest.approx(-3.2410, abs=5e-5)
    assert res["PWR"] == pytest.approx(13.9019, abs=1e-9)
    assert res["ail"] == 0.0 and res["rdr"] == 0.0


def test_inertia_file_gives_the_tm_mass_properties():
    mp = mass_properties(0.25)
    assert mp["mass"] == 637.1595
    assert (mp["ixx"], mp["iyy"], mp["izz"], mp["ixz"]) == (9496.0, 55814.0, 63100.0, 982.0)
    # 25 % c.g.: 10 % of the 11.32 ft chord ahead of the 35 % moment reference center
    assert mp["dx_cg_fwd_ft"] == pytest.approx(1.132, abs=EXACT)


def test_propulsion_at_the_table_nodes():
    prop = DaveMLPropulsion()
    # F16_prop.dml T_MIL at Mach 0.4, 10,000 ft: 9312 lbf; at throttle 0.5 (MIL) exactly that.
    assert float(prop.thrust([], 0.5, 10000.0, 0.4)) == pytest.approx(9312.0, abs=EXACT)
    # halfway between idle (25 lbf) and MIL at 25 % power lever angle
    assert float(prop.thrust([], 0.25, 10000.0, 0.4)) == pytest.approx(
        0.5 * (25.0 + 9312.0), abs=1e-9
    )


# ----------------------------------------------------------- the aero file against the S&L data
def test_daveml_aero_equals_the_eam_tables_but_for_the_cz_beta_scale():
    """The XML tables and the project's JSON copy of Morelli's MATLAB tables are two encodings
    of the same data: they agree exactly, except that the file's CZ divides beta by
    180/3.14159265 where Stevens & Lewis divide by 57.3 (the difference predicted here)."""
    dml, eam = DaveMLAero(), TableAero("eam")
    rng = np.random.default_rng(7)
    for _ in range(60):
        alpha, beta = math.radians(rng.uniform(-10, 45)), math.radians(rng.uniform(-30, 30))
        p, q, r = rng.uniform(-1, 1, 3)
        vt = rng.uniform(200, 900)
        de, da, dr = (math.radians(rng.uniform(-b, b)) for b in (24, 21.5, 30))
        xcg = rng.uniform(0.2, 0.4)
        args = (alpha, beta, p, q, r, vt, de, da, dr, xcg, 30.0, 11.32)
        a = [float(c) for c in dml.coefficients(*args)]
        b = [float(c) for c in eam.coefficients(*args)]
        beta_deg = math.degrees(beta)
        dcz = _czt(alpha) * beta_deg**2 * (1 / RTD_SL**2 - 1 / RTD_DAVEML**2)
        for i, name in enumerate(("cx", "cy", "cz", "cl", "cm", "cn")):
            want = b[i]
            if name == "cz":
                want = b[i] + dcz
            if name == "cm":
                want = b[i] + (0.35 - xcg) * dcz
            assert a[i] == pytest.approx(want, abs=1e-12), (name, args)


def _czt(alpha):
    """CZ0(alpha) of the file's 1-D table (beta 0, el 0, no rate)."""
    model = DaveMLAero().model
    return model.evaluate(
        {"vt": 500.0, "alpha": math.degrees(alpha), "beta": 0.0, "el": 0.0}, ["czt"]
    )["czt"]


def test_daveml_aero_holds_its_tables_at_the_ends():
    dml = DaveMLAero()
    at_edge = dml.coefficients(math.radians(45), 0, 0, 0, 0, 500, 0, 0, 0, 0.35, 30, 11.32)
    beyond = dml.coefficients(math.radians(60), 0, 0, 0, 0, 500, 0, 0, 0, 0.35, 30, 11.32)
    assert float(beyond.cx) == float(at_edge.cx)
    assert float(beyond.cm) == float(at_edge.cm)
    lo, hi = dml.alpha_range_rad
    assert (math.degrees(lo), math.degrees(hi)) == pytest.approx((-10.0, 45.0))


def test_daveml_aero_jacobian_matches_central_differences():
    dml = DaveMLAero()
    x = ca.SX.sym("x", 9)
    co = dml.coefficients(*[x[i] for i in range(9)], 0.3, 30.0, 11.32)
    f = ca.Function("f", [x], [ca.vertcat(*co)])
    jac = ca.Function("j", [x], [ca.jacobian(f(x), x)])
    x0 = np.array([0.07, 0.02, 0.1, -0.05, 0.03, 600.0, -0.03, 0.05, -0.02])
    h = 1e-6 * np.maximum(1.0, np.abs(x0))
    fd = np.column_stack(
        [
            (np.array(f(x0 + h[i] * e)) - np.array(f(x0 - h[i] * e))).ravel() / (2 * h[i])
            for i, e in enumerate(np.eye(9))
        ]
    )
    assert np.allclose(np.array(jac(x0)), fd, rtol=1e-6, atol=1e-9)


# ------------------------------------------------------------------------------- small files
HEAD = """<?xml version="1.0"?>
<DAVEfunc xmlns="http://daveml.org/2010/DAVEML">
  <fileHeader name="test"/>
"""
MATH = 'xmlns="http://www.w3.org/1998/Math/MathML"'


def _model(body: str):
    return parse(HEAD + body + "</DAVEfunc>", "test.dml")


def _calc(expr: str, inputs=("x", "y")) -> str:
    defs = "".join(
        f'<variableDef name="{v}" varID="{v}" units="nd"><isInput/></variableDef>' for v in inputs
    )
    return (
        defs + '<variableDef name="out" varID="out" units="nd"><calculation>'
        f"<math {MATH}>{expr}</math></calculation><isOutput/></variableDef>"
    )


def _value(expr: str, **given) -> float:
    return _model(_calc(expr)).evaluate(given, ["out"])["out"]


@pytest.mark.parametrize(
    "expr, x, y, want",
    [
        ("<apply><plus/><ci>x</ci><ci>y</ci><cn>1</cn></apply>", 2.0, 3.0, 6.0),
        ("<apply><minus/><ci>x</ci></apply>", 2.0, 0.0, -2.0),
        ("<apply><minus/><ci>x</ci><ci>y</ci></apply>", 2.0, 3.0, -1.0),
        ("<apply><times/><ci>x</ci><ci>y</ci><cn>2</cn></apply>", 2.0, 3.0, 12.0),
        ("<apply><divide/><ci>x</ci><ci>y</ci></apply>", 2.0, 8.0, 0.25),
        ("<apply><power/><ci>x</ci><ci>y</ci></apply>", 2.0, 0.5, math.sqrt(2.0)),
        ("<apply><root/><degree><cn>3</cn></degree><ci>x</ci></apply>", 27.0, 0, 3.0),
        ("<apply><abs/><ci>x</ci></apply>", -2.5, 0.0, 2.5),
        ("<apply><sin/><ci>x</ci></apply>", 0.3, 0.0, math.sin(0.3)),
        ("<apply><cos/><ci>x</ci></apply>", 0.3, 0.0, math.cos(0.3)),
        ("<apply><tan/><ci>x</ci></apply>", 0.3, 0.0, math.tan(0.3)),
        ("<apply><arctan/><ci>x</ci></apply>", 0.3, 0.0, math.atan(0.3)),
        ("<apply><arcsin/><ci>x</ci></apply>", 0.3, 0.0, math.asin(0.3)),
        ("<apply><exp/><ci>x</ci></apply>", 0.3, 0.0, math.exp(0.3)),
        ("<apply><ln/><ci>x</ci></apply>", 3.0, 0.0, math.log(3.0)),
        ("<apply><log/><ci>x</ci></apply>", 1000.0, 0.0, 3.0),
        ("<apply><max/><ci>x</ci><ci>y</ci><cn>-1</cn></apply>", -3.0, -2.0, -1.0),
        ("<apply><min/><ci>x</ci><ci>y</ci></apply>", -3.0, -2.0, -3.0),
        ("<apply><lt/><ci>x</ci><ci>y</ci></apply>", 1.0, 2.0, 1.0),
        ("<apply><gt/><ci>x</ci><ci>y</ci></apply>", 1.0, 2.0, 0.0),
        ("<apply><geq/><ci>x</ci><ci>y</ci></apply>", 2.0, 2.0, 1.0),
        ("<apply><eq/><ci>x</ci><ci>y</ci></apply>", 2.0, 2.0, 1.0),
        ("<apply><neq/><ci>x</ci><ci>y</ci></apply>", 2.0, 2.0, 0.0),
        ("<apply><floor/><ci>x</ci></apply>", -2.5, 0.0, -3.0),
        ("<apply><quotient/><ci>x</ci><ci>y</ci></apply>", -7.0, 2.0, -3.0),
        ("<apply><rem/><ci>x</ci><ci>y</ci></apply>", -7.0, 2.0, -1.0),
        ('<cn type="e-notation">1.5<sep/>3</cn>', 0.0, 0.0, 1500.0),
        ("<pi/>", 0.0, 0.0, math.pi),
        (
            '<apply><csymbol definitionURL="http://daveml.org/function_spaces.html#atan2" '
            'encoding="text">atan2</csymbol><ci>x</ci><ci>y</ci></apply>',
            1.0,
            -1.0,
            math.atan2(1.0, -1.0),
        ),
        (
            "<apply><and/><apply><lt/><ci>x</ci><cn>5</cn></apply>"
            "<apply><gt/><ci>y</ci><cn>0</cn></apply></apply>",
            1.0,
            1.0,
            1.0,
        ),
    ],
)
def test_mathml_operators(expr, x, y, want):
    assert _value(expr, x=x, y=y) == pytest.approx(want, abs=EXACT)


PIECEWISE = (
    "<apply><piecewise>"
    "<piece><cn>1</cn><apply><lt/><ci>x</ci><cn>0</cn></apply></piece>"
    "<piece><cn>2</cn><apply><lt/><ci>x</ci><cn>1</cn></apply></piece>"
    "<otherwise><cn>3</cn></otherwise></piecewise></apply>"
)


@pytest.mark.parametrize("x, want", [(-1.0, 1.0), (0.5, 2.0), (0.0, 2.0), (4.0, 3.0)])
def test_piecewise_takes_the_first_piece_that_holds(x, want):
    assert _value(PIECEWISE, x=x, y=0.0) == want


def _table_file(extrapolate="neither", interpolate="linear", lo="", hi="") -> str:
    bounds = (f' min="{lo}"' if lo != "" else "") + (f' max="{hi}"' if hi != "" else "")
    return (
        '<variableDef name="a" varID="a" units="deg"><isInput/></variableDef>'
        '<variableDef name="b" varID="b" units="ft"><isInput/></variableDef>'
        '<variableDef name="t" varID="t" units="nd"><isOutput/></variableDef>'
        '<breakpointDef bpID="A" units="deg"><bpVals>0, 1, 3</bpVals></breakpointDef>'
        '<breakpointDef bpID="B" units="ft"><bpVals>-1, 0, 2, 5</bpVals></breakpointDef>'
        '<griddedTableDef gtID="T"><breakpointRefs><bpRef bpID="A"/><bpRef bpID="B"/>'
        "</breakpointRefs><dataTable>1, 2, 4, 3,  0, -1, 5, 2,  7, 1, 1, 9</dataTable>"
        "</griddedTableDef>"
        f'<function name="tf"><independentVarRef varID="a" extrapolate="{extrapolate}" '
        f'interpolate="{interpolate}"{bounds}/>'
        f'<independentVarRef varID="b" extrapolate="{extrapolate}" interpolate="{interpolate}"/>'
        '<dependentVarRef varID="t"/><functionDefn><griddedTableRef gtID="T"/></functionDefn>'
        "</function>"
    )


A_BP, B_BP = np.array([0.0, 1.0, 3.0]), np.array([-1.0, 0.0, 2.0, 5.0])
DATA = np.array([[1, 2, 4, 3], [0, -1, 5, 2], [7, 1, 1, 9]], dtype=float)


def test_gridded_table_interpolates_like_scipy_inside_and_holds_outside():
    model = _model(_table_file("neither"))
    ref = RegularGridInterpolator((A_BP, B_BP), DATA)
    rng = np.random.default_rng(3)
    for a, b in rng.uniform([-1, -3], [4, 7], size=(50, 2)):
        got = model.evaluate({"a": a, "b": b}, ["t"])["t"]
        want = float(ref([[np.clip(a, 0, 3), np.clip(b, -1, 5)]])[0])
        assert got == pytest.approx(want, abs=EXACT)


def test_gridded_table_extrapolates_on_the_sides_it_is_told():
    ref = RegularGridInterpolator((A_BP, B_BP), DATA, bounds_error=False, fill_value=None)
    for rule, a, b in [("both", 4.0, 6.0), ("both", -0.5, -2.0), ("max", 4.0, 6.0)]:
        got = _model(_table_file(rule)).evaluate({"a": a, "b": b}, ["t"])["t"]
        assert got == pytest.approx(float(ref([[a, b]])[0]), abs=EXACT), rule
    # "max" extrapolates above only: below the first breakpoint it holds the end
    got = _model(_table_file("max")).evaluate({"a": -0.5, "b": -2.0}, ["t"])["t"]
    assert got == pytest.approx(DATA[0, 0], abs=EXACT)
    # min/max attributes clamp the input before the table
    got = _model(_table_file("both", lo="0.5", hi="2")).evaluate({"a": 2.8, "b": 0.0}, ["t"])
    assert got["t"] == pytest.approx(float(ref([[2.0, 0.0]])[0]), abs=EXACT)


@pytest.mark.parametrize(
    "rule, a, b, want", [("floor", 2.9, 1.9, -1.0), ("ceiling", 0.1, 0.1, 5.0)]
)
def test_gridded_table_floor_and_ceiling(rule, a, b, want):
    got = _model(_table_file(interpolate=rule)).evaluate({"a": a, "b": b}, ["t"])["t"]
    idx_a = (
        int(np.searchsorted(A_BP, a, side="right") - 1)
        if rule == "floor"
        else int(np.searchsorted(A_BP, a, side="left"))
    )
    idx_b = (
        int(np.searchsorted(B_BP, b, side="right") - 1)
        if rule == "floor"
        else int(np.searchsorted(B_BP, b, side="left"))
    )
    assert got == DATA[idx_a, idx_b] == want


def test_ungridded_table_matches_scipy_linear_interpolation_inside_the_hull():
    rng = np.random.default_rng(5)
    pts = rng.uniform(0, 10, size=(25, 2))
    vals = np.sin(pts[:, 0]) + pts[:, 1] ** 1.5
    data = "".join(
        f"<dataPoint>{x:.17g}, {y:.17g}, {v:.17g}</dataPoint>" for (x, y), v in zip(pts, vals)
    )
    body = (
        '<variableDef name="x" varID="x" units="nd"><isInput/></variableDef>'
        '<variableDef name="y" varID="y" units="nd"><isInput/></variableDef>'
        '<variableDef name="v" varID="v" units="nd"><isOutput/></variableDef>'
        f'<ungriddedTableDef utID="U">{data}</ungriddedTableDef>'
        '<function name="uf"><independentVarRef varID="x"/><independentVarRef varID="y"/>'
        '<dependentVarRef varID="v"/><functionDefn><ungriddedTableRef utID="U"/></functionDefn>'
        "</function>"
    )
    fun = _model(body).function(["x", "y"], ["v"])
    lo, span = pts.min(axis=0), np.ptp(pts, axis=0)
    ref = LinearNDInterpolator((pts - lo) / span, vals)  # the same scaling before triangulating
    checked = 0
    for x, y in rng.uniform(0, 10, size=(60, 2)):
        want = float(ref([(np.array([x, y]) - lo) / span])[0])
        if math.isnan(want):
            continue  # outside the hull: SciPy does not extrapolate
        assert float(fun(x, y)) == pytest.approx(want, abs=1e-9)
        checked += 1
    assert checked > 30
    # at a data point the table returns that point's value
    assert float(fun(pts[3, 0], pts[3, 1])) == pytest.approx(vals[3], abs=1e-9)


def test_variable_limits_clamp():
    body = (
        '<variableDef name="x" varID="x" units="nd"><isInput/></variableDef>'
        '<variableDef name="y" varID="y" units="nd" minValue="-1" maxValue="2"><calculation>'
        f"<math {MATH}><apply><times/><cn>2</cn><ci>x</ci></apply></math></calculation>"
        "</variableDef>"
    )
    model = _model(body)
    assert [model.evaluate({"x": v}, ["y"])["y"] for v in (-5.0, 0.5, 5.0)] == [-1.0, 1.0, 2.0]


# -------------------------------------------------------------------------------- bad files
BAD = [
    ("<DAVEfunc", "not well-formed XML"),
    (
        '<variableDef name="x" varID="x" units="nd"><calculation><math '
        f"{MATH}><ci>nope</ci></math></calculation></variableDef>",
        "<variableDef varID='x'>: <ci>nope</ci> names no variableDef",
    ),
    (
        '<variableDef name="x" varID="x" units="nd"><calculation><math '
        f"{MATH}><ci>y</ci></math></calculation></variableDef>"
        '<variableDef name="y" varID="y" units="nd"><calculation><math '
        f"{MATH}><ci>x</ci></math></calculation></variableDef>",
        "depends on itself (x -> y -> x)",
    ),
    (
        '<variableDef name="x" varID="x" units="nd"><calculation><math '
        f"{MATH}><apply><laplacian/><ci>x</ci></apply></math></calculation></variableDef>",
        "MathML operator <laplacian> is not supported",
    ),
    ('<variableDef name="x" varID="x"/>', "<variableDef varID='x'>: has no units attribute"),
    (_table_file().replace("1, 2, 4, 3,", "1, 2, 4,"), "holds 11 values; its breakpoints (3 x 4)"),
    (_table_file().replace('bpRef bpID="B"', 'bpRef bpID="C"'), "<bpRef bpID='C'> names no"),
    (_table_file().replace("bpVals>0, 1, 3", "bpVals>0, 3, 1"), "breakpoints must increase"),
    (_table_file(interpolate="cubicSpline"), "interpolate='cubicSpline' is not supported"),
    (_table_file(extrapolate="sideways"), "extrapolate='sideways'; use one of"),
    (
        _table_file().replace('units="deg"><bpVals>', 'units="rad"><bpVals>', 1),
        "breakpoints 'A' are in 'rad' but input 'a' is in 'deg'",
    ),
]


@pytest.mark.parametrize("body, message", BAD)
def test_malformed_files_raise_one_line_naming_the_element(body, message):
    text = body if body.startswith("<DAVEfunc") else HEAD + body + "</DAVEfunc>"
    with pytest.raises(DaveMLError) as err:
        model = parse(text, "bad.dml")
        model.evaluate({}, [model.outputs[0] if model.outputs else next(iter(model.variables))])
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith("bad.dml")
    assert message in msg, msg


def test_check_signal_in_another_unit_is_refused():
    text = _aero_text().replace(
        "<signalUnits>deg</signalUnits>", "<signalUnits>rad</signalUnits>", 1
    )
    with pytest.raises(DaveMLError, match="is given in 'rad' but its variableDef declares 'deg'"):
        parse(text, "F16_aero.dml")


# ---------------------------------------------------------------------------- units and signs
def test_port_converts_units_and_flips_opposite_signs():
    port = Port("aileronDeflection", "rad", ("left roll", "LWD"), ("RWD",))
    assert port.factor("deg", "left roll", "w") == pytest.approx(180 / math.pi)
    assert port.factor("deg", "+RWD", "w") == pytest.approx(-180 / math.pi)
    assert Port("x", "frac").factor("pct", None, "w") == pytest.approx(100.0)
    assert Port("v", "ft_s").factor("kt", None, "w") == pytest.approx(3600 / 6076.115486, rel=1e-9)
    with pytest.raises(UnitError, match="sign '\\+TEU' is not a known convention"):
        port.factor("deg", "+TEU", "w")
    with pytest.raises(UnitError, match="cannot hold a value in 'rad'"):
        port.factor("ft", "LWD", "w")
    with pytest.raises(UnitError, match="unknown unit 'furlong'"):
        port.factor("furlong", None, "w")


def test_an_aero_file_with_the_opposite_aileron_sign_flies_the_same():
    """Declaring +RWD for the aileron and negating the tables' aileron axis is the same model:
    the binding flips the sign."""
    text = _aero_text().replace(
        'varID="ail" units="deg" sign="left roll"', 'varID="ail" units="deg" sign="+RWD"'
    )
    assert text != _aero_text()
    text = text.replace("<ci>ail</ci>", "<apply><minus/><ci>ail</ci></apply>")
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "flipped.dml"
        path.write_text(text)
        flipped = DaveMLAero(path=str(path))
        args = (0.1, 0.05, 0.1, 0.0, 0.2, 500.0, -0.02, 0.1, 0.05, 0.3, 30.0, 11.32)
        a = [float(c) for c in flipped.coefficients(*args)]
        b = [float(c) for c in DaveMLAero().coefficients(*args)]
        assert a == pytest.approx(b, abs=EXACT)
        assert flipped.digest != DaveMLAero().digest
