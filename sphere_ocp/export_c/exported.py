"""An exported Function and the C spelling helpers the renderers share."""

from __future__ import annotations

import math
import re
import shlex
from dataclasses import dataclass

import casadi as ca

from sphere_ocp.codegen.cclean import C_KEYWORDS
from sphere_ocp.export_c.docs import FunctionDoc


@dataclass(frozen=True)
class ExportedFunction:
    """One exported Function: its C name, the Function as generated, and its docs."""

    c_name: str
    function: ca.Function
    doc: FunctionDoc

    @property
    def work(self) -> tuple[int, int, int, int]:
        """``(sz_arg, sz_res, sz_iw, sz_w)`` of the generated code."""
        f = self.function
        return int(f.sz_arg()), int(f.sz_res()), int(f.sz_iw()), int(f.sz_w())

    @property
    def singular_entries(self) -> tuple[tuple[str, int, str], ...]:
        """``(input name, entry index, angle)`` of each input the ``_eval`` wrapper checks.

        The entries whose symbol is one of ``doc.singular``: the wrapper returns
        ``SPHERE_NEAR_SINGULAR`` when the cosine of one of them is below
        ``SPHERE_COS_MARGIN`` in magnitude.
        """
        return tuple(
            (name, k, sym)
            for name, io in self.doc.inputs.items()
            for k, (sym, _, _) in enumerate(io.entries)
            if sym in self.doc.singular
        )


def comment_safe(text: str) -> str:
    """``text`` on one line, safe inside a C block comment."""
    return str(text).replace("*/", "* /").replace("\n", " ")


def c_double(x: float) -> str:
    """A C double literal that reads back as exactly ``x`` (``repr``); finite only."""
    if not math.isfinite(x):
        raise ValueError(f"non-finite parameter {x!r}")
    return repr(float(x))


def regen_command(robot_source: str, with_params: bool, tracker_args: str = "") -> str:
    """The command line that writes the same export again; ``tracker_args`` (the
    ``--tracker`` arguments) replace ``--robot``, since the plan gives the robot."""
    cmd = "sphere-ocp export-c --out DIR"
    if tracker_args:
        cmd += f" {tracker_args}"
    elif robot_source != "paper":
        cmd += f" --robot {shlex.quote(robot_source)}"
    return cmd + (" --with-params" if with_params else "")


def upper(c_name: str) -> str:
    """Prefix of the header's macros for ``c_name`` (``SPHERE_FORWARD_DYNAMICS``...)."""
    return c_name.upper()


def eval_signature(ef: ExportedFunction) -> tuple[str, list[str], list[str]]:
    """C prototype of the one-call wrapper, with its parameter names (in, out)."""
    f = ef.function
    ins = list(f.name_in())
    outs = list(f.name_out())
    taken = set(ins)
    outs_c = []
    for n in outs:
        outs_c.append(n + "_out" if n in taken else n)
        taken.add(outs_c[-1])
    for n in ins + outs_c:
        if not re.fullmatch(r"[A-Za-z_]\w*", n) or n in C_KEYWORDS or n.endswith("__"):
            raise ValueError(f"{ef.c_name}: {n!r} is not usable as a C parameter name")
    params = [f"const double {n}[{f.nnz_in(i)}]" for i, n in enumerate(ins)]
    params += [f"double {n}[{f.nnz_out(i)}]" for i, n in enumerate(outs_c)]
    return f"int {ef.c_name}_eval({', '.join(params)})", ins, outs_c
