"""Renderer of ``sphere.h``: the API, every input and output documented entry by entry."""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence

import casadi as ca

from sphere_ocp.export_c.docs import P_ROBOT_DOC, IODoc
from sphere_ocp.export_c.exported import (
    ExportedFunction,
    c_double,
    comment_safe,
    eval_signature,
    regen_command,
    upper,
)
from sphere_ocp.export_c.tracker import TrackerTables
from sphere_ocp.export_c.tracker_docs import tracker_header_note
from sphere_ocp.sim.checks import COS_MARGIN
from sphere_ocp.state import WHEELS


def _io_lines(label: str, name: str, sp: ca.Sparsity, d: IODoc) -> list[str]:
    shape = f"{sp.size1()}x{sp.size2()}"
    dens = "dense" if sp.is_dense() else f"sparse, {sp.nnz()} stored entries"
    lines = [f" *   {label} {name}[{sp.nnz()}] ({shape}, {dens})"]
    if d.layout:
        lines += [f" *       {t}" for t in textwrap.wrap(comment_safe(d.layout), 80)]
    for k, (sym, unit, meaning) in enumerate(d.entries):
        tail = f"  {meaning}" if meaning else ""
        lines.append(f" *       [{k:2d}] {sym} [{unit}]{tail}".rstrip())
    return lines


def render_header(
    funcs: Sequence[ExportedFunction],
    protos: Mapping[str, list[str]],
    library_protos: list[str],
    *,
    with_params: bool,
    robot_source: str,
    p_robot: Sequence[float],
    tracker: TrackerTables | None = None,
) -> str:
    """The text of ``sphere.h``.

    Parameters
    ----------
    funcs : sequence of ExportedFunction
        In header order.
    protos : mapping of str to list of str
        The generated prototypes of each function, by C name.
    library_protos : list of str
        Prototypes that belong to no function (CasADi's version functions).
    with_params : bool
        True if every function takes ``p_robot`` last.
    robot_source : str
        Where the numbers came from.
    p_robot : sequence of float
        The robot's 18 parameters.
    tracker : TrackerTables, optional
        The plan's tracker written beside the model (named in the file comment).
    """
    tracker_args = "" if tracker is None else tracker.regen_args
    L: list[str] = []
    L += [
        "/* sphere.h: standalone C99 library of the spherical robot model",
        " * (robot driven by three omnidirectional wheels; sphere_ocp).",
        " *",
        f" * Generated from CasADi {ca.CasadiMeta.version()} Functions by sphere_ocp.export_c.",
        " * Regenerate with: "
        + comment_safe(regen_command(robot_source, with_params, tracker_args)),
        f" * Robot file: {comment_safe(robot_source)}",
    ]
    if tracker is not None:
        L.append(f" * {comment_safe(tracker_header_note(tracker))}")
    L.append(" *")
    if with_params:
        L += [
            " * Parameters are an INPUT: every function takes p_robot[18] as its LAST",
            " * input. sphere_p_robot_default() returns the robot above, for convenience.",
        ]
    else:
        L += [
            " * Parameters are BUILT IN (they are the numbers of the robot file above):",
        ]
    L += [" * p_robot, 18 entries in this order (SI units, angles in rad):"]
    for k, (sym, unit, meaning) in enumerate(P_ROBOT_DOC.entries):
        val = c_double(p_robot[k])
        L.append(f" *   [{k:2d}] {sym:<16} = {val:<20} [{unit}] {meaning}".rstrip())
    L += [
        " *",
        " * Conventions: SI units, angles in rad. q = (q1..q5), dq = (x', y', q4', q7', q8',",
        " * q9'); variant: p = (q1, q2, q3), v = (x', y', w2z, q7', q8', q9'), quat = (w, x,",
        " * y, z) scalar first, shell to world. Wheels are numbered "
        + ", ".join(map(str, WHEELS))
        + " as in the paper.",
        " * Matrices are stored column-major. All inputs and outputs are dense.",
        " * Singular configurations (cos q2 = 0; cos q5 = 0 in the paper's coordinates)",
        " * give inf/NaN, and huge FINITE values at and near them (about 1e46 at",
        " * q5 = pi/2 exactly): the _eval wrappers flag them, see below. Each function",
        ' * lists the angles it is singular in ("Singular at"); the others are regular.',
        " *",
        " * Two ways to call each function NAME:",
        " *  1. int NAME_eval(inputs..., outputs...): plain double arrays of the sizes",
        " *     given in the prototype. The outputs are always written. Returns 0 on",
        " *     success, else the bitwise OR of:",
        " *       SPHERE_NONFINITE (1): an output is NaN or inf (a non-finite input",
        " *         or an exact singularity);",
        " *       SPHERE_NEAR_SINGULAR (2): an input angle the function is singular",
        " *         in has |cos| < SPHERE_COS_MARGIN (0.02, the margin sphere_ocp's",
        " *         own simulations stop at): the outputs may be huge and inaccurate;",
        " *     or -1 if no memory could be checked out, or the generated function's",
        " *     own nonzero flag (returned alone). Compile with -DSPHERE_COS_MARGIN=x",
        " *     for another margin. Its work arrays live on the stack, so it is",
        " *     reentrant and thread-safe.",
        " *  2. CasADi's calling convention: int NAME(const casadi_real** arg,",
        " *     casadi_real** res, casadi_int* iw, casadi_real* w, int mem) with",
        " *     arg of NAME_SZ_ARG pointers (inputs first, in order), res of NAME_SZ_RES",
        " *     pointers (outputs first), iw of NAME_SZ_IW and w of NAME_SZ_W entries",
        " *     (macros named in upper case, e.g. SPHERE_FORWARD_DYNAMICS_SZ_W;",
        " *     NAME_work() returns the same numbers), mem from NAME_checkout() and",
        " *     given back with NAME_release(). A null res[i] skips output i; a null",
        " *     arg[i] means all zeros. The generated code keeps no state between calls",
        " *     (checkout returns 0, incref/decref do nothing), so concurrent calls are",
        " *     safe as long as each has its own arg, res, iw and w arrays.",
        " *  casadi.external('NAME', 'libsphere.so') loads the library in CasADi.",
        " *",
        " * Types: casadi_real is double and casadi_int is long long int, as the",
        " * library was compiled; do not redefine them.",
        " */",
        "#ifndef SPHERE_H",
        "#define SPHERE_H",
        "",
        "#ifdef __cplusplus",
        'extern "C" {',
        "#endif",
        "",
        "#ifndef casadi_real",
        "#define casadi_real double",
        "#endif",
        "#ifndef casadi_int",
        "#define casadi_int long long int",
        "#endif",
        "",
        "/* 1 if every function takes p_robot[SPHERE_N_PARAMS] as its last input. */",
        f"#define SPHERE_WITH_PARAMS {1 if with_params else 0}",
        "#define SPHERE_N_PARAMS 18",
        "",
        "/* Bits of the _eval wrappers' status: an output is NaN or inf; an input angle",
        " * is within SPHERE_COS_MARGIN of a singularity of the function (|cos| below it). */",
        "#define SPHERE_NONFINITE 1",
        "#define SPHERE_NEAR_SINGULAR 2",
        "#ifndef SPHERE_COS_MARGIN",
        f"#define SPHERE_COS_MARGIN {c_double(COS_MARGIN)}",
        "#endif",
        "",
        "/* The robot's 18 parameters (order above): "
        + ("the default p_robot input. */" if with_params else "the numbers built in. */"),
        "const double* sphere_p_robot_default(void);",
        "",
        "/* CasADi version and the sizes of casadi_int, casadi_real the code was made with. */",
    ]
    L += library_protos
    for ef in funcs:
        f = ef.function
        sz_arg, sz_res, sz_iw, sz_w = ef.work
        up = upper(ef.c_name)
        d = ef.doc
        in_docs = list(d.inputs.values()) + ([P_ROBOT_DOC] if with_params else [])
        sig = ", ".join(f"{f.name_in(i)}[{f.nnz_in(i)}]" for i in range(f.n_in()))
        sig_out = ", ".join(f"{f.name_out(i)}[{f.nnz_out(i)}]" for i in range(f.n_out()))
        L += [
            "",
            "/* " + "-" * 74,
            f" * {ef.c_name}: ({sig}) -> ({sig_out})",
        ]
        L += [f" *   {t}" for t in textwrap.wrap(comment_safe(d.summary), 80)]
        for i in range(f.n_in()):
            label = f"arg[{i}]"
            L += _io_lines(label, f.name_in(i), f.sparsity_in(i), in_docs[i])
        for i, od in enumerate(d.outputs.values()):
            L += _io_lines(f"res[{i}]", f.name_out(i), f.sparsity_out(i), od)
        if with_params:
            L.append(" *   (p_robot: see the list at the top of this file)")
        checked = ", ".join(f"cos {sym} = 0 ({name}[{k}])" for name, k, sym in ef.singular_entries)
        L.append(
            f" *   Singular at: {checked}; _eval flags SPHERE_NEAR_SINGULAR near it"
            if checked
            else " *   Singular at: none of cos q2 = 0, cos q5 = 0 (regular there)"
        )
        L += [
            f" *   Work: sz_arg = {sz_arg}, sz_res = {sz_res}, sz_iw = {sz_iw}, sz_w = {sz_w}",
            " */",
            f"#define {up}_N_IN {f.n_in()}",
            f"#define {up}_N_OUT {f.n_out()}",
            f"#define {up}_SZ_ARG {sz_arg}",
            f"#define {up}_SZ_RES {sz_res}",
            f"#define {up}_SZ_IW {sz_iw}",
            f"#define {up}_SZ_W {sz_w}",
        ]
        L += protos.get(ef.c_name, [])
        L.append(eval_signature(ef)[0] + ";")
    L += ["", "#ifdef __cplusplus", '} /* extern "C" */', "#endif", "", "#endif /* SPHERE_H */", ""]
    return "\n".join(L)
