"""Renderers of the C sources written around CasADi's: the ``_eval`` wrappers and the example."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from sphere_ocp.export_c.exported import ExportedFunction, c_double, eval_signature, upper
from sphere_ocp.export_c.names import PUBLIC_PREFIX


def render_eval_source(funcs: Sequence[ExportedFunction], p_robot: Sequence[float]) -> str:
    """The text of ``sphere_eval.c``: ``sphere_p_robot_default`` and the ``_eval`` wrappers."""
    L = [
        "/* One-call wrappers of the sphere_ functions (see sphere.h). */",
        "#include <math.h>",
        '#include "sphere.h"',
        "",
        "/* The wrappers pass double arrays as casadi_real arrays. */",
        "typedef char sphere_casadi_real_is_double"
        "[sizeof(casadi_real) == sizeof(double) ? 1 : -1];",
        "",
        "static const double sphere_p_robot_values[SPHERE_N_PARAMS] = {",
    ]
    L += [f"  {c_double(x)}," for x in p_robot]
    L += [
        "};",
        "",
        "const double* sphere_p_robot_default(void) {",
        "  return sphere_p_robot_values;",
        "}",
        "",
        "/* 1 if |cos x| < SPHERE_COS_MARGIN: x is near a coordinate singularity. */",
        "static int sphere_near_singular(double x) {",
        "  return fabs(cos(x)) < SPHERE_COS_MARGIN;",
        "}",
        "",
        "/* 1 if all n entries of x are finite. */",
        "static int sphere_all_finite(const double* x, int n) {",
        "  int i;",
        "  for (i = 0; i < n; ++i) {",
        "    if (!isfinite(x[i])) return 0;",
        "  }",
        "  return 1;",
        "}",
    ]
    for ef in funcs:
        sig, ins, outs = eval_signature(ef)
        up = upper(ef.c_name)
        sz_arg, sz_res, sz_iw, sz_w = ef.work
        n = ef.c_name
        L += [
            "",
            sig + " {",
            f"  const casadi_real* arg_[{up}_SZ_ARG];",
            f"  casadi_real* res_[{up}_SZ_RES];",
            # C has no zero-length arrays: keep one entry where CasADi needs none.
            f"  casadi_int iw_[{max(sz_iw, 1)}];",
            f"  casadi_real w_[{max(sz_w, 1)}];",
            "  int mem_, flag_, status_ = 0;",
        ]
        L += [f"  arg_[{i}] = {name};" for i, name in enumerate(ins)]
        L += [f"  arg_[{i}] = 0;" for i in range(len(ins), sz_arg)]
        L += [f"  res_[{i}] = {name};" for i, name in enumerate(outs)]
        L += [f"  res_[{i}] = 0;" for i in range(len(outs), sz_res)]
        L += [
            f"  mem_ = {n}_checkout();",
            "  if (mem_ < 0) return -1;",
            f"  flag_ = {n}(arg_, res_, iw_, w_, mem_);",
            f"  {n}_release(mem_);",
            "  if (flag_ != 0) return flag_;",
            *[
                f"  if (!sphere_all_finite({name}, {ef.function.nnz_out(i)})) "
                "status_ |= SPHERE_NONFINITE;"
                for i, name in enumerate(outs)
            ],
            *[
                f"  if (sphere_near_singular({name}[{k}])) status_ |= SPHERE_NEAR_SINGULAR;"
                f"  /* {sym} */"
                for name, k, sym in ef.singular_entries
            ],
            "  return status_;",
            "}",
        ]
    L.append("")
    return "\n".join(L)


#: The sample state of the example program (paper coordinates).
EXAMPLE_STATE: dict[str, tuple[float, ...]] = {
    "q": (0.05, -0.1, 0.15, 0.3, -0.2),
    "dq": (0.12, -0.05, 0.1, 1.5, -0.7, 0.4),
    "tau": (0.2, -0.1, 0.05),
}


def render_example(funcs: Mapping[str, ExportedFunction], with_params: bool) -> str:
    """The text of ``example.c``: the forward dynamics at :data:`EXAMPLE_STATE`, both ways."""
    ef = funcs[PUBLIC_PREFIX + "forward_dynamics"]
    f = ef.function
    n_out = f.nnz_out(0)
    args = ", ".join(list(EXAMPLE_STATE) + (["p_robot"] if with_params else []) + ["ddq"])
    L = [
        "/* Evaluates the forward dynamics at a sample state and prints the result.",
        " * Build: make (or cmake), then run ./example. */",
        "#include <stdio.h>",
        "#include <math.h>",
        '#include "sphere.h"',
        "",
        "static void print_vector(const char* name, const double* x, int n) {",
        "  int i;",
        '  printf("%s =", name);',
        '  for (i = 0; i < n; ++i) printf(" %.17g", x[i]);',
        '  printf("\\n");',
        "}",
        "",
        "int main(void) {",
    ]
    for name, vals in EXAMPLE_STATE.items():
        L.append(
            f"  const double {name}[{len(vals)}] = {{{', '.join(c_double(v) for v in vals)}}};"
        )
    if with_params:
        L.append("  const double* p_robot = sphere_p_robot_default(); /* or your robot's */")
    up = upper(ef.c_name)
    L += [
        f"  double ddq[{n_out}], ddq_raw[{n_out}];",
        "  double max_diff = 0.0;",
        f"  const casadi_real* arg[{up}_SZ_ARG];",
        f"  casadi_real* res[{up}_SZ_RES];",
        f"  casadi_int iw[{up}_SZ_IW + 1];",
        f"  casadi_real w[{up}_SZ_W + 1];",
        "  int i, mem, flag;",
        "",
        "  /* 1. The one-call wrapper. */",
        f"  flag = {ef.c_name}_eval({args});",
        "  if (flag != 0) {",
        f'    fprintf(stderr, "{ef.c_name}_eval failed: %d\\n", flag);',
        "    return 1;",
        "  }",
        "",
        "  /* 2. CasADi's calling convention, with work arrays sized by the header. */",
    ]
    for i, name in enumerate(list(EXAMPLE_STATE) + (["p_robot"] if with_params else [])):
        L.append(f"  arg[{i}] = {name};")
    L += [
        "  res[0] = ddq_raw;",
        f"  mem = {ef.c_name}_checkout();",
        f"  flag = {ef.c_name}(arg, res, iw, w, mem);",
        f"  {ef.c_name}_release(mem);",
        "  if (flag != 0) {",
        f'    fprintf(stderr, "{ef.c_name} failed: %d\\n", flag);',
        "    return 1;",
        "  }",
        f"  for (i = 0; i < {n_out}; ++i) {{",
        "    double d = fabs(ddq[i] - ddq_raw[i]);",
        "    if (d > max_diff) max_diff = d;",
        "  }",
        "",
    ]
    for name, vals in EXAMPLE_STATE.items():
        L.append(f'  print_vector("{name}", {name}, {len(vals)});')
    L += [
        f'  print_vector("ddq", ddq, {n_out});',
        '  printf("max |eval - raw| = %.3g\\n", max_diff);',
        "  return max_diff == 0.0 ? 0 : 2;",
        "}",
        "",
    ]
    return "\n".join(L)
