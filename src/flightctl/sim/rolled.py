"""A step function rolled over time as one C loop, generated around CasADi's code of the step.

``run(z0[nz], R[nr x N], params[np]) -> (Z[keep x N], OUT[nout x N])`` with, at every step k,
``(z_{k+1}, out_k) = step(z_k, R[:, k], [params; prologue(params)])``: what
``step.mapaccum(N)`` computes, with the same C code of the step, so the same numbers to the
last bit. CasADi's ``mapaccum`` is a tree of nested MX calls that copies each step's input
state, command and parameters into its work vector and each result out again at every level of
the tree (and its parameters input is a column per step); this loop hands the step pointers
into the caller's buffers instead: it reads the previous state where it was written, writes
the next one in place, and computes the prologue (the command filter's discretisation) once
per call. On the adaptive paper run the copies were about 30 % of the run's time. A second
step can be taken at the steps a state entry marks (``hold``): with a controller slower than
the step, the steps between two samples skip the control law.

The library carries CasADi's external-function interface (``casadi.external``): a ``map``
over threads calls it concurrently (no static state; everything lives in the caller's work
vectors). ``keep`` < nz writes only the first ``keep`` rows of each state (the campaigns read
the plant and filter rows only).
"""

from __future__ import annotations

import casadi as ca


def _work(fun: ca.Function) -> tuple[int, int, int, int]:
    return fun.sz_arg(), fun.sz_res(), fun.sz_iw(), fun.sz_w()


def external_interface(
    name: str,
    names_in: tuple[str, ...],
    names_out: tuple[str, ...],
    sparsity: str,
    work: tuple[int, int, int, int],
) -> str:
    """C of CasADi's external-function interface of ``name`` (everything but the function
    itself): its inputs and outputs by name, their sparsity patterns (the arrays
    ``{sparsity}{io_name}`` the caller defines) and its work sizes (sz_arg, sz_res, sz_iw,
    sz_w)."""

    def switch(items, fmt):
        cases = "".join(f"    case {i}: return {fmt(v)};\n" for i, v in enumerate(items))
        return f"  switch (i) {{\n{cases}    default: return 0;\n  }}"

    sa, sr, siw, sw = work
    return f"""
CASADI_SYMBOL_EXPORT int {name}_checkout(void) {{ return 0; }}
CASADI_SYMBOL_EXPORT void {name}_release(int mem) {{ }}
CASADI_SYMBOL_EXPORT void {name}_incref(void) {{ }}
CASADI_SYMBOL_EXPORT void {name}_decref(void) {{ }}
CASADI_SYMBOL_EXPORT casadi_int {name}_n_in(void) {{ return {len(names_in)}; }}
CASADI_SYMBOL_EXPORT casadi_int {name}_n_out(void) {{ return {len(names_out)}; }}
CASADI_SYMBOL_EXPORT casadi_real {name}_default_in(casadi_int i) {{ return 0; }}

CASADI_SYMBOL_EXPORT const char* {name}_name_in(casadi_int i) {{
{switch(names_in, lambda v: f'"{v}"')}
}}

CASADI_SYMBOL_EXPORT const char* {name}_name_out(casadi_int i) {{
{switch(names_out, lambda v: f'"{v}"')}
}}

CASADI_SYMBOL_EXPORT const casadi_int* {name}_sparsity_in(casadi_int i) {{
{switch(names_in, lambda v: f"{sparsity}{v}")}
}}

CASADI_SYMBOL_EXPORT const casadi_int* {name}_sparsity_out(casadi_int i) {{
{switch(names_out, lambda v: f"{sparsity}{v}")}
}}

CASADI_SYMBOL_EXPORT int {name}_work(casadi_int* sz_arg, casadi_int* sz_res,
                                     casadi_int* sz_iw, casadi_int* sz_w) {{
  if (sz_arg) *sz_arg = {sa};
  if (sz_res) *sz_res = {sr};
  if (sz_iw) *sz_iw = {siw};
  if (sz_w) *sz_w = {sw};
  return 0;
}}
"""


def _check(step: ca.Function, prologue: ca.Function, steps: int, keep: int) -> None:
    if step.n_in() != 3 or step.n_out() != 2:
        raise ValueError("the step must be step(z, r, params_ext) -> (z_next, outputs)")
    if prologue.n_in() != 1 or prologue.n_out() != 1:
        raise ValueError("the prologue must be prologue(params) -> extra params")
    for f in (step, prologue):
        for i in range(f.n_in()):
            if not f.sparsity_in(i).is_dense() or f.size2_in(i) != 1:
                raise ValueError(f"{f.name()}: input {i} must be a dense column")
        for i in range(f.n_out()):
            if not f.sparsity_out(i).is_dense() or f.size2_out(i) != 1:
                raise ValueError(f"{f.name()}: output {i} must be a dense column")
    nz = step.size1_in(0)
    if step.size1_out(0) != nz:
        raise ValueError("the step's next state must have the size of its state")
    if step.size1_in(2) != prologue.size1_in(0) + prologue.size1_out(0):
        raise ValueError("the step's params must be the prologue's input, then its output")
    if steps < 1 or not 0 < keep <= nz:
        raise ValueError(f"steps = {steps} must be >= 1 and keep = {keep} within 1..{nz}")


def loop_source(
    name: str,
    step: ca.Function,
    prologue: ca.Function,
    steps: int,
    keep: int | None = None,
    hold: tuple[ca.Function, int] | None = None,
) -> str:
    """C source of the rolled ``step`` over ``steps`` steps as the external function ``name``
    (module docstring); ``prologue(params)`` gives the tail of the step's params.

    ``hold = (other, i)``: ``other`` (the same inputs and outputs as ``step``) is taken instead
    of ``step`` at the steps where the state's entry ``i`` is >= 0.5 (sampled-data control: the
    steps between two samples, which need not evaluate the control law)."""
    nz = step.size1_in(0)
    keep = nz if keep is None else int(keep)
    _check(step, prologue, steps, keep)
    funs = [step, prologue]
    if hold is not None:
        other, phase = hold
        _check(other, prologue, steps, keep)
        if [other.size_in(i) for i in range(3)] != [step.size_in(i) for i in range(3)] or [
            other.size_out(i) for i in range(2)
        ] != [step.size_out(i) for i in range(2)]:
            raise ValueError("the hold step must have the inputs and outputs of the step")
        if not 0 <= int(phase) < nz:
            raise ValueError(f"the phase index {phase} is outside the state (0..{nz - 1})")
        funs.append(other)
    if len({name, *(f.name() for f in funs)}) != len(funs) + 1:
        raise ValueError("the loop and the functions it calls need different names")
    gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    for f in funs:
        gen.add(f)
    nr, npar = step.size1_in(1), prologue.size1_in(0)
    npe, nout = step.size1_in(2), step.size1_out(1)
    sa, sr, siw, sw = (max(sizes) for sizes in zip(*(_work(f) for f in funs), strict=True))
    if hold is None:
        call = f"{step.name()}(sarg, sres, iw, sw, 0)"
    else:
        # z is NULL only at k = 0 for a NULL z0, i.e. a zero phase: a sample instant
        call = (
            f"((z && z[{int(hold[1])}] >= 0.5) ? {hold[0].name()}(sarg, sres, iw, sw, 0)"
            f" : {step.name()}(sarg, sres, iw, sw, 0))"
        )
    w_total = npe + 2 * nz + sw
    # The state is written in place into the result when it is kept whole, else into two
    # alternating columns of the work vector (a step must not read what it writes).
    whole = "1" if keep == nz else "0"
    names_in, names_out = ("z0", "r", "params"), ("z", "outputs")
    sp = {
        "z0": (nz, 1),
        "r": (nr, steps),
        "params": (npar, 1),
        "z": (keep, steps),
        "outputs": (nout, steps),
    }
    sp_c = "\n".join(
        f"static const casadi_int fc_sp_{k}[3] = {{{r}, {c}, 1}};" for k, (r, c) in sp.items()
    )

    driver = f"""
/* flightctl.sim.rolled: {name} = {step.name()} rolled over {steps} steps in place. */
{sp_c}

CASADI_SYMBOL_EXPORT int {name}(const casadi_real** arg, casadi_real** res,
                                casadi_int* iw, casadi_real* w, int mem) {{
  const casadi_real** sarg = arg + 3;
  casadi_real** sres = res + 2;
  casadi_real* pext = w;
  casadi_real* zbuf = w + {npe};
  casadi_real* sw = zbuf + {2 * nz};
  const casadi_real* z = arg[0];
  casadi_real* zn;
  casadi_int k, i;
  for (i = 0; i < {npar}; ++i) pext[i] = arg[2] ? arg[2][i] : 0;
  sarg[0] = pext;
  sres[0] = pext + {npar};
  if ({prologue.name()}(sarg, sres, iw, sw, 0)) return 1;
  for (k = 0; k < {steps}; ++k) {{
    zn = ({whole} && res[0]) ? res[0] + k * {nz} : zbuf + (k & 1) * {nz};
    sarg[0] = z;
    sarg[1] = arg[1] ? arg[1] + k * {nr} : 0;
    sarg[2] = pext;
    sres[0] = zn;
    sres[1] = res[1] ? res[1] + k * {nout} : 0;
    if ({call}) return 1;
    if (!{whole} && res[0]) for (i = 0; i < {keep}; ++i) res[0][k * {keep} + i] = zn[i];
    z = zn;
  }}
  return 0;
}}
"""
    interface = external_interface(
        name, names_in, names_out, "fc_sp_", (3 + sa, 2 + sr, siw, w_total)
    )
    return gen.dump() + driver + interface


def loop_mx(
    name: str, step: ca.Function, prologue: ca.Function, steps: int, keep: int | None = None
) -> ca.Function:
    """The same function as ``loop_source``, as CasADi MX (its virtual machine, and the
    reference the C loop is tested against)."""
    nz = step.size1_in(0)
    keep = nz if keep is None else int(keep)
    _check(step, prologue, steps, keep)
    # base 64: fewer levels of nested calls, each of which copies the state history
    rolled = step.mapaccum(f"{name}_steps", steps, {"base": 64})
    z0 = ca.MX.sym("z0", nz)
    cmds = ca.MX.sym("r", step.size1_in(1), steps)
    params = ca.MX.sym("params", prologue.size1_in(0))
    params_ext = ca.vertcat(params, prologue(params))
    zs, outs = rolled(z0, cmds, ca.repmat(params_ext, 1, steps))
    return ca.Function(
        name, [z0, cmds, params], [zs[:keep, :], outs], ["z0", "r", "params"], ["z", "outputs"]
    )


__all__ = ["loop_mx", "loop_source"]
