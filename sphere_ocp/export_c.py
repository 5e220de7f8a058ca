"""Standalone C99 export of the robot model: ``sphere.h``, sources and build files.

:func:`export_c` writes a directory that builds, with any C99 compiler and
without CasADi, into ``libsphere.a``, ``libsphere.so`` and an example program.
It holds the eleven model Functions and one fixed-step RK4 step of the
shell-singularity-free variant (:func:`rk4_step_function`), each under the
public prefix ``sphere_`` and with CasADi's calling convention, plus a
one-call wrapper ``sphere_<name>_eval`` per Function that needs no CasADi
knowledge.

CasADi's generated C is cleaned so that it compiles with
``-std=c99 -O2 -Wall -Wextra -Werror`` (see :func:`clean_generated_c`): the
function definitions are parsed, parameters a body never reads get a
``(void)`` cast, and internal helpers that CasADi leaves with external linkage
become ``static``. No warning is silenced by a pragma or a flag.

The module does not import the model: :func:`export_c` takes any object
with ``functions()``, ``functions_p()`` and ``params`` (a
:class:`~sphere_ocp.model.SphereRobot`). The inputs and outputs are
documented from the tables below (:data:`FUNCTION_DOCS`), which are checked
against the Functions' own names and sizes at export time, so a renamed or
resized input stops the export instead of mislabelling the header.
"""

from __future__ import annotations

import logging
import math
import os
import re
import shlex
import shutil
import subprocess
import textwrap
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import casadi as ca

from sphere_ocp import export_c_templates as templates
from sphere_ocp.errors import CompileError
from sphere_ocp.model.robot import FUNCTION_NAMES

if TYPE_CHECKING:
    from sphere_ocp.model import SphereRobot

log = logging.getLogger(__name__)

#: Every exported C symbol starts with this.
PUBLIC_PREFIX = "sphere_"
#: Flags the export is guaranteed to build with (gcc and clang).
STRICT_CFLAGS: tuple[str, ...] = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror")

HEADER_NAME = "sphere.h"
CASADI_SOURCE = "sphere_casadi.c"
EVAL_SOURCE = "sphere_eval.c"
EXAMPLE_SOURCE = "example.c"
SOURCES: tuple[str, ...] = (CASADI_SOURCE, EVAL_SOURCE)

#: Model Functions exported, in this order, then :data:`RK4_NAME`.
MODEL_FUNCTIONS: tuple[str, ...] = FUNCTION_NAMES
RK4_NAME = "rk4_step"

# Suffixes of the symbols CasADi generates per Function (C API, with_header docs).
_API_SUFFIXES = (
    "",
    "_alloc_mem",
    "_init_mem",
    "_free_mem",
    "_checkout",
    "_release",
    "_incref",
    "_decref",
    "_n_in",
    "_n_out",
    "_default_in",
    "_name_in",
    "_name_out",
    "_sparsity_in",
    "_sparsity_out",
    "_work",
    "_work_bytes",
)


# --------------------------------------------------------------------------- docs
@dataclass(frozen=True)
class IODoc:
    """Documentation of one input or output.

    Parameters
    ----------
    entries : tuple of (symbol, unit, meaning)
        One triple per stored entry, in storage order; empty for a matrix.
    layout : str
        For a matrix: how entries are stored and what their units are.
    """

    entries: tuple[tuple[str, str, str], ...] = ()
    layout: str = ""


@dataclass(frozen=True)
class FunctionDoc:
    """Documentation of one Function: a summary and its inputs and outputs by name."""

    summary: str
    inputs: dict[str, IODoc]
    outputs: dict[str, IODoc]


def _wheels(fmt: str, unit: str, meaning: str) -> tuple[tuple[str, str, str], ...]:
    return tuple((fmt.format(j), unit, meaning.format(j=j, k=j - 6)) for j in (7, 8, 9))


_PLATFORM = (
    ("q1", "rad", "platform yaw; R01 = Rz(q1) Rx(q2) Ry(q3)"),
    ("q2", "rad", "platform roll; cos(q2) = 0 is singular"),
    ("q3", "rad", "platform pitch"),
)
_Q = _PLATFORM + (
    ("q4", "rad", "shell heading; R02 = Rz(q4) Rx(q5) Ry(q6)"),
    ("q5", "rad", "shell second Euler angle; cos(q5) = 0 is singular"),
)
_Q_FULL = (
    ("x", "m", "shell centre, world x"),
    ("y", "m", "shell centre, world y"),
    *_Q,
    ("q6", "rad", "shell third Euler angle"),
    *_wheels("q{}", "rad", "wheel {j} angle about its axis a_{k}, relative to the platform"),
)
_WHEEL_RATES = _wheels("q{}'", "rad/s", "wheel {j} spin rate relative to the platform")
_WHEEL_ACC = _wheels("q{}''", "rad/s^2", "wheel {j} spin acceleration")
_DQ = (
    ("x'", "m/s", "shell centre velocity, world x"),
    ("y'", "m/s", "shell centre velocity, world y"),
    ("q4'", "rad/s", "shell heading rate"),
    *_WHEEL_RATES,
)
_DDQ = (
    ("x''", "m/s^2", "shell centre acceleration, world x"),
    ("y''", "m/s^2", "shell centre acceleration, world y"),
    ("q4''", "rad/s^2", "shell heading acceleration"),
    *_WHEEL_ACC,
)
_V = (
    ("x'", "m/s", "shell centre velocity, world x"),
    ("y'", "m/s", "shell centre velocity, world y"),
    ("w2z", "rad/s", "shell angular velocity, world z component"),
    *_WHEEL_RATES,
)
_DV = (
    ("x''", "m/s^2", "shell centre acceleration, world x"),
    ("y''", "m/s^2", "shell centre acceleration, world y"),
    ("w2z'", "rad/s^2", "derivative of w2z"),
    *_WHEEL_ACC,
)
_TAU = _wheels("tau{}", "N m", "motor torque on wheel {j} about its axis (platform to wheel)")


def _gen_forces(third: str, prefix: str = "Q_", meaning: str = "") -> tuple:
    """Rows of a generalized-force vector: (x, y, ``third``, q7, q8, q9)."""
    rows = (("x", "N"), ("y", "N"), (third, "N m"), ("q7", "N m"), ("q8", "N m"), ("q9", "N m"))
    return tuple(
        (prefix + c, u, meaning or (f"conjugate to {c}" + (" (unactuated)" if k < 3 else "")))
        for k, (c, u) in enumerate(rows)
    )


_QGEN = _gen_forces("q4")[:3] + _TAU
_QGEN_SF = _gen_forces("w2z")[:3] + _TAU
_QUAT = (
    ("quat_w", "1", "shell orientation, unit quaternion (scalar first), shell to world"),
    ("quat_x", "1", ""),
    ("quat_y", "1", ""),
    ("quat_z", "1", ""),
)
_DQUAT = tuple(
    (f"d{s}", "1/s", "time derivative" if i == 0 else "") for i, (s, _, _) in enumerate(_QUAT)
)
_ENERGY = {
    "T": IODoc((("T", "J", "kinetic energy"),)),
    "V": IODoc((("V", "J", "potential energy, zero with all masses at the shell centre height"),)),
}

#: The 18 entries of ``p_robot`` (the spec's order), with units.
P_ROBOT_DOC = IODoc(
    (
        ("r", "m", "omnidirectional wheel radius"),
        ("l", "m", "shell centre to wheel centre (= L2); shell radius R = l + r"),
        ("L1", "m", "shell centre down to the platform's centre of gravity"),
        ("m1", "kg", "platform mass"),
        ("m2", "kg", "shell mass"),
        ("m3", "kg", "mass of each wheel"),
        ("J_B1_xx", "kg m^2", "platform inertia about its COG, platform frame"),
        ("J_B1_xy", "kg m^2", ""),
        ("J_B1_xz", "kg m^2", ""),
        ("J_B1_yy", "kg m^2", ""),
        ("J_B1_yz", "kg m^2", ""),
        ("J_B1_zz", "kg m^2", ""),
        ("J_B2", "kg m^2", "shell inertia about its centre (isotropic)"),
        ("J_B3_transverse", "kg m^2", "wheel inertia about a diameter"),
        ("J_B3_axial", "kg m^2", "wheel inertia about its spin axis"),
        ("alpha", "rad", "elevation of the wheel centres above the platform's equator"),
        ("psi0", "rad", "azimuth of wheel 7 in the platform frame"),
        ("g", "m/s^2", "gravitational acceleration"),
    )
)

#: The 18 entries of the RK4 state X.
RK4_STATE_DOC = IODoc(
    (
        ("x", "m", "shell centre, world x"),
        ("y", "m", "shell centre, world y"),
        *_PLATFORM,
        *_QUAT,
        *_wheels("q{}", "rad", "wheel {j} angle relative to the platform"),
        *_V,
    )
)

_D_LAYOUT = (
    "6x6 mass matrix, column-major: D[i + 6*j] = D(i, j); rows and columns in the order "
    "of dq (x', y', q4', q7', q8', q9'); symmetric. Units: kg where i and j are both "
    "in {0, 1}, kg m where one of them is, kg m^2 otherwise"
)

FUNCTION_DOCS: dict[str, FunctionDoc] = {
    "dynamics_terms": FunctionDoc(
        "Terms of D(q) ddq + C(q, dq) dq + G(q) = Q in the paper's speeds dq.",
        {"q": IODoc(_Q), "dq": IODoc(_DQ)},
        {
            "D": IODoc(layout=_D_LAYOUT),
            "Cdq": IODoc(_gen_forces("q4", "Cdq_", "row of C(q, dq) dq, same rows as Q")),
            "G": IODoc(_gen_forces("q4", "G_", "row of G(q), same rows as Q")),
        },
    ),
    "forward_dynamics": FunctionDoc(
        "Accelerations ddq from D ddq = Q - C dq - G, Q = (0, 0, 0, tau7, tau8, tau9).",
        {"q": IODoc(_Q), "dq": IODoc(_DQ), "tau": IODoc(_TAU)},
        {"ddq": IODoc(_DDQ)},
    ),
    "inverse_dynamics": FunctionDoc(
        "Generalized forces Q = D ddq + C dq + G (rows 0-2 vanish on a feasible motion).",
        {"q": IODoc(_Q), "dq": IODoc(_DQ), "ddq": IODoc(_DDQ)},
        {"Q": IODoc(_QGEN)},
    ),
    "underactuated_inverse": FunctionDoc(
        "The paper's eqs. (26)-(28): from the shell's accelerations ddq_u, the wheel "
        "accelerations ddq_a the unactuated rows require and the motor torques tau.",
        {"q": IODoc(_Q), "dq": IODoc(_DQ), "ddq_u": IODoc(_DDQ[:3])},
        {"ddq_a": IODoc(_DDQ[3:]), "tau": IODoc(_TAU)},
    ),
    "dependent_rates": FunctionDoc(
        "Dependent rates from the wheel contact and rolling constraints.",
        {"q": IODoc(_Q), "dq": IODoc(_DQ)},
        {
            "rates": IODoc(
                (
                    ("q1'", "rad/s", "platform Euler-angle rates"),
                    ("q2'", "rad/s", ""),
                    ("q3'", "rad/s", ""),
                    ("q5'", "rad/s", "shell Euler-angle rates (rolling)"),
                    ("q6'", "rad/s", ""),
                )
            )
        },
    ),
    "full_rates": FunctionDoc(
        "Time derivative of the 11 full coordinates from the independent speeds.",
        {"q_full": IODoc(_Q_FULL), "dq": IODoc(_DQ)},
        {
            "dq_full": IODoc(
                tuple(
                    (s + "'", u + "/s", "time derivative" if i == 0 else "")
                    for i, (s, u, _) in enumerate(_Q_FULL)
                )
            )
        },
    ),
    "energy": FunctionDoc(
        "Kinetic and potential energy in the paper's coordinates.",
        {"q": IODoc(_Q), "dq": IODoc(_DQ)},
        dict(_ENERGY),
    ),
    "forward_dynamics_sf": FunctionDoc(
        "Shell-singularity-free variant: dv from D(p) dv = Q - C v - G, "
        "Q = (0, 0, 0, tau7, tau8, tau9).",
        {"p": IODoc(_PLATFORM), "v": IODoc(_V), "tau": IODoc(_TAU)},
        {"dv": IODoc(_DV)},
    ),
    "inverse_dynamics_sf": FunctionDoc(
        "Shell-singularity-free variant: Q = D(p) dv + C v + G.",
        {"p": IODoc(_PLATFORM), "v": IODoc(_V), "dv": IODoc(_DV)},
        {"Q": IODoc(_QGEN_SF)},
    ),
    "energy_sf": FunctionDoc(
        "Shell-singularity-free variant: kinetic and potential energy.",
        {"p": IODoc(_PLATFORM), "v": IODoc(_V)},
        dict(_ENERGY),
    ),
    "rates_sf": FunctionDoc(
        "Kinematics of the variant: platform Euler-angle rates and the shell quaternion's "
        "derivative dquat = 1/2 (0, w2) * quat (w2 in the world frame).",
        {"p": IODoc(_PLATFORM), "v": IODoc(_V), "quat": IODoc(_QUAT)},
        {
            "dp": IODoc(tuple((s + "'", "rad/s", "") for s, _, _ in _PLATFORM)),
            "dquat": IODoc(_DQUAT),
        },
    ),
    RK4_NAME: FunctionDoc(
        "One classical fixed-step RK4 step of the shell-singularity-free variant, "
        "dX/dt = (x', y', dp, dquat, q7', q8', q9', dv) from rates_sf and "
        "forward_dynamics_sf, tau held constant over the step. The quaternion of "
        "X_next is renormalized to unit length after the step (the RK4 combination "
        "itself is not, and the input quaternion is used as given).",
        {
            "X": RK4_STATE_DOC,
            "tau": IODoc(_TAU),
            "h": IODoc((("h", "s", "step length"),)),
        },
        {"X_next": RK4_STATE_DOC},
    ),
}


# --------------------------------------------------------------------------- RK4
def rk4_step_function(
    forward_dynamics_sf: ca.Function,
    rates_sf: ca.Function,
    *,
    name: str = RK4_NAME,
) -> ca.Function:
    """One classical RK4 step of the variant's full state, as an SX Function.

    Parameters
    ----------
    forward_dynamics_sf : casadi.Function
        ``(p[3], v[6], tau[3] [, p_robot]) -> dv[6]``.
    rates_sf : casadi.Function
        ``(p[3], v[6], quat[4] [, p_robot]) -> (dp[3], dquat[4])``; must take the
        same extra inputs as ``forward_dynamics_sf`` (none, or ``p_robot``).
    name : str
        Name of the returned Function.

    Returns
    -------
    casadi.Function
        ``(X[18], tau[3], h [, p_robot]) -> X_next[18]`` with
        ``X = (x, y, q1, q2, q3, quat_w, quat_x, quat_y, quat_z, q7, q8, q9,
        x', y', w2z, q7', q8', q9')`` (SI units, rad, h in s). The rates of x, y
        are x', y' and those of q7, q8, q9 the wheel speeds. The quaternion of
        ``X_next`` is divided by its norm after the step.
    """
    n_extra = forward_dynamics_sf.n_in() - 3
    if n_extra not in (0, 1) or rates_sf.n_in() - 3 != n_extra:
        raise ValueError("forward_dynamics_sf and rates_sf must both take 3 or both take 4 inputs")
    X = ca.SX.sym("X", 18)
    tau = ca.SX.sym("tau", 3)
    h = ca.SX.sym("h")
    extra = [
        ca.SX.sym(forward_dynamics_sf.name_in(i), forward_dynamics_sf.sparsity_in(i))
        for i in range(3, 3 + n_extra)
    ]

    def rhs(x):
        p, quat, v = x[2:5], x[5:9], x[12:18]
        dv = forward_dynamics_sf(p, v, tau, *extra)
        dp, dquat = rates_sf(p, v, quat, *extra)
        return ca.vertcat(v[0], v[1], dp, dquat, v[3:6], dv)

    k1 = rhs(X)
    k2 = rhs(X + h / 2 * k1)
    k3 = rhs(X + h / 2 * k2)
    k4 = rhs(X + h * k3)
    xn = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    quat = xn[5:9]
    xn = ca.vertcat(xn[0:5], quat / ca.norm_2(quat), xn[9:18])
    names_in = ["X", "tau", "h"] + [forward_dynamics_sf.name_in(i) for i in range(3, 3 + n_extra)]
    return ca.Function(name, [X, tau, h, *extra], [ca.cse(xn)], names_in, ["X_next"])


# --------------------------------------------------------------------------- C cleanup
@dataclass(frozen=True)
class _CFunction:
    """A top-level C function definition (or prototype) found in a source."""

    name: str
    start: int  # start of the declaration (first token)
    name_pos: int
    params: tuple[str, ...]  # parameter names, "" where none could be read
    body_open: int  # index of "{" (-1 for a prototype)
    end: int  # index past "}" (or past ";")
    qualifiers: tuple[str, ...]


def _mask_c(code: str) -> str:
    """Copy of ``code`` with comments, literals and preprocessor lines blanked.

    Every blanked character becomes a space (newlines stay), so indices into
    the mask are indices into ``code``.
    """
    out = list(code)
    n = len(code)
    i = 0
    line_start = True

    def blank(a: int, b: int) -> None:
        for k in range(a, min(b, n)):
            if out[k] != "\n":
                out[k] = " "

    while i < n:
        c = code[i]
        if c == "\n":
            line_start = True
            i += 1
            continue
        if line_start and c in " \t":
            i += 1
            continue
        if line_start and c == "#":
            j = i
            while j < n and code[j] != "\n":
                if code[j] == "\\" and j + 1 < n and code[j + 1] == "\n":
                    j += 2
                    continue
                if code.startswith("/*", j):
                    k = code.find("*/", j + 2)
                    j = n if k < 0 else k + 2
                    continue
                j += 1
            blank(i, j)
            i = j
            continue
        line_start = False
        if code.startswith("/*", i):
            j = code.find("*/", i + 2)
            j = n if j < 0 else j + 2
            blank(i, j)
            i = j
        elif code.startswith("//", i):
            j = code.find("\n", i)
            j = n if j < 0 else j
            blank(i, j)
            i = j
        elif c in "\"'":
            j = i + 1
            while j < n and code[j] != c and code[j] != "\n":
                j += 2 if code[j] == "\\" else 1
            blank(i, j + 1)
            i = j + 1
        else:
            i += 1
    return "".join(out)


_IDENT = re.compile(r"[A-Za-z_]\w*")
_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto "
    "if inline int long register restrict return short signed sizeof static struct switch "
    "typedef union unsigned void volatile while".split()
)


def _parse_declarator(masked: str, start: int, stop: int) -> tuple[str, int, tuple, tuple] | None:
    """Read ``quals name(params)`` from ``masked[start:stop]``; None if it is not one."""
    text = masked[start:stop].rstrip()
    if not text.endswith(")") or "=" in text:
        return None
    close = start + len(text) - 1
    depth = 0
    k = close
    while k >= start:
        if masked[k] == ")":
            depth += 1
        elif masked[k] == "(":
            depth -= 1
            if depth == 0:
                break
        k -= 1
    if k < start:
        return None
    m = re.search(r"([A-Za-z_]\w*)\s*$", masked[start:k])
    if not m:
        return None
    name = m.group(1)
    name_pos = start + m.start(1)
    qualifiers = tuple(_IDENT.findall(masked[start:name_pos]))
    if not qualifiers or name in _C_KEYWORDS:
        return None
    params = []
    inner = masked[k + 1 : close]
    pieces, depth, cur = [], 0, []
    for ch in inner:
        if ch in "([":
            depth += 1
        elif ch in ")]":
            depth -= 1
        if ch == "," and depth == 0:
            pieces.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    pieces.append("".join(cur))
    for piece in pieces:
        piece = piece.strip()
        if not piece or piece == "void" or piece == "...":
            continue
        if "(" in piece:  # function pointer: leave it alone
            params.append("")
            continue
        pm = re.search(r"([A-Za-z_]\w*)\s*(\[[^\]]*\]\s*)*$", piece)
        ident = pm.group(1) if pm else ""
        params.append("" if ident in _C_KEYWORDS else ident)
    return name, name_pos, tuple(params), qualifiers


def _top_level(code: str, masked: str) -> list[tuple[int, int, int]]:
    """Top-level declarations as ``(start, brace, end)``, in file order.

    ``start`` is the first non-blank character, ``brace`` the index of the
    opening ``{`` of a body or initializer (-1 for a plain ``...;``) and
    ``end`` the index past its ``}`` or ``;``. ``extern "C" {`` blocks are
    transparent: their contents count as top level.
    """
    out: list[tuple[int, int, int]] = []
    depth = 0
    seg = 0  # start of the current top-level segment
    brace = -1
    linkage = 0  # open `extern "C" {` blocks

    def first(a: int, b: int) -> int:
        return a + (len(masked[a:b]) - len(masked[a:b].lstrip()))

    for i, ch in enumerate(masked):
        if ch == "{":
            if depth == 0:
                if masked[seg:i].split() == ["extern"] and '"C"' in code[seg:i]:
                    linkage += 1
                    seg = i + 1
                    continue
                brace = i
            depth += 1
        elif ch == "}":
            if depth == 0:
                if linkage:
                    linkage -= 1
                    seg = i + 1
                    continue
                raise ValueError(f"unbalanced '}}' at offset {i} of the generated C")
            depth -= 1
            if depth == 0:
                out.append((first(seg, brace), brace, i + 1))
                seg = i + 1
        elif ch == ";" and depth == 0:
            if masked[seg:i].strip():
                out.append((first(seg, i), -1, i + 1))
            seg = i + 1
    if depth != 0:
        raise ValueError("unbalanced '{' in the generated C")
    return out


def _scan_functions(code: str, masked: str) -> list[_CFunction]:
    """Top-level function definitions and prototypes, in file order."""
    found: list[_CFunction] = []
    for start, brace, end in _top_level(code, masked):
        decl = _parse_declarator(masked, start, brace if brace >= 0 else end - 1)
        if decl is not None:
            name, name_pos, params, quals = decl
            found.append(_CFunction(name, start, name_pos, params, brace, end, quals))
    return found


def _mutable_statics(code: str) -> list[str]:
    """Top-level ``static`` variables that are not ``const`` (state kept between calls)."""
    masked = _mask_c(code)
    found = []
    for start, brace, end in _top_level(code, masked):
        head = masked[start : brace if brace >= 0 else end - 1]
        words = _IDENT.findall(head)
        is_function = (brace >= 0 and "=" not in head) or (brace < 0 and "(" in head)
        if "static" in words and "const" not in words and not is_function:
            found.append(" ".join(head.split()))
    return found


# Tokens that can start a declaration in CasADi's generated bodies.
_DECL_START = frozenset(
    "casadi_real casadi_int const volatile static register int long short char double float "
    "unsigned signed void struct union enum size_t".split()
)


def _declarations_end(body: str) -> int:
    """Offset in a (masked) function body just past its leading declarations.

    The ``(void)`` casts go there, so that declarations still come first
    (C89 style, clean under ``-Wdeclaration-after-statement`` too). A
    statement counts as a declaration when its first token is a type or a
    qualifier; anything else (an assignment, a call, ``return``, a block)
    ends the scan. A misjudged statement only moves the casts, which are valid
    C99 anywhere.
    """
    pos = 0
    end = 0
    n = len(body)
    while pos < n:
        stmt_start = pos
        depth = 0
        while pos < n and not (body[pos] == ";" and depth == 0):
            if body[pos] in "([":
                depth += 1
            elif body[pos] in ")]":
                depth -= 1
            elif body[pos] == "{" and depth == 0:
                return end
            pos += 1
        if pos >= n:
            return end
        m = re.match(r"\s*([A-Za-z_]\w*)", body[stmt_start:pos])
        if not m or m.group(1) not in _DECL_START:
            return end
        pos += 1
        end = pos
    return end


def clean_generated_c(code: str, export_macro: str = "CASADI_SYMBOL_EXPORT") -> str:
    """Make CasADi's generated C compile cleanly under ``-Wall -Wextra -Werror``.

    The source is parsed (comments, literals and preprocessor lines masked;
    top-level definitions found by brace matching), then:

    * every parameter that a function body never names gets ``(void)name;``
      right after the body's leading declarations;
    * every function defined without ``export_macro`` and without ``static``
      (CasADi's helpers such as ``casadi_sq``) becomes ``static``, and so do
      its prototypes; one that nothing calls is removed, since a static
      function nobody calls is a warning of its own.

    Exported definitions (with ``export_macro``) keep external linkage.

    Parameters
    ----------
    code : str
        C source as written by :class:`casadi.CodeGenerator`.
    export_macro : str
        The token that marks exported definitions.

    Returns
    -------
    str
        The cleaned source.
    """
    masked = _mask_c(code)
    funcs = _scan_functions(code, masked)
    defined = {f.name for f in funcs if f.body_open >= 0}
    internal = {
        f.name
        for f in funcs
        if f.body_open >= 0 and export_macro not in f.qualifiers and "static" not in f.qualifiers
    }
    # Ranges of each definition, to count uses outside it.
    spans = {f.name: (f.start, f.end) for f in funcs if f.body_open >= 0}
    unused = set()
    statics = {f.name for f in funcs if "static" in f.qualifiers} & defined
    for name in internal | statics:
        a, b = spans[name]
        outside = masked[:a] + masked[b:]
        uses = len(re.findall(rf"\b{re.escape(name)}\b", outside))
        # Prototypes of the function itself do not count as uses.
        protos = sum(1 for f in funcs if f.name == name and f.body_open < 0)
        if uses <= protos:
            unused.add(name)

    edits: list[tuple[int, int, str]] = []  # (start, end, replacement)
    for f in funcs:
        if f.name in unused:
            edits.append((f.start, f.end, ""))
            continue
        if f.name in internal and "static" not in f.qualifiers:
            edits.append((f.start, f.start, "static "))
        if f.body_open < 0:
            continue
        body = masked[f.body_open + 1 : f.end - 1]
        casts = [p for p in f.params if p and not re.search(rf"\b{re.escape(p)}\b", body)]
        if casts:
            text = "".join(f"\n  (void){p};" for p in casts)
            at = f.body_open + 1 + _declarations_end(body)
            edits.append((at, at, text))
    out = code
    for a, b, text in sorted(edits, key=lambda e: (e[0], e[1]), reverse=True):
        out = out[:a] + text + out[b:]
    return out


def exported_definitions(code: str, export_macro: str = "CASADI_SYMBOL_EXPORT") -> list[str]:
    """Prototypes (``...;``) of the functions defined with ``export_macro``, in file order."""
    masked = _mask_c(code)
    protos = []
    for f in _scan_functions(code, masked):
        if f.body_open >= 0 and export_macro in f.qualifiers:
            sig = masked[f.start : f.body_open]
            sig = " ".join(tok for tok in sig.split() if tok != export_macro)
            sig = re.sub(r"\s*\*\s*", "* ", sig).replace("* *", "**")
            sig = re.sub(r"\(\s+", "(", re.sub(r"\s+\)", ")", sig))
            protos.append(sig + ";")
    return protos


def function_bodies(code: str) -> dict[str, str]:
    """Body text (between the braces, comments kept) of every top-level definition."""
    masked = _mask_c(code)
    return {
        f.name: code[f.body_open + 1 : f.end - 1]
        for f in _scan_functions(code, masked)
        if f.body_open >= 0
    }


# --------------------------------------------------------------------------- export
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


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export_c` wrote.

    Attributes
    ----------
    out_dir : Path
        The export directory.
    header : Path
        ``sphere.h``.
    sources : tuple of Path
        The library's C sources (``sphere_casadi.c``, ``sphere_eval.c``).
    files : tuple of Path
        Every file written (sources, header, example, build files, README).
    functions : dict of str to ExportedFunction
        By C name (``sphere_forward_dynamics`` ...), in header order.
    with_params : bool
        True if every Function takes ``p_robot`` as its last input.
    robot_source : str
        Where the robot's numbers came from (a file name or ``"paper"``).
    p_robot : tuple of float
        The robot's 18 parameters: built in, or the example's default input.
    """

    out_dir: Path
    header: Path
    sources: tuple[Path, ...]
    files: tuple[Path, ...]
    functions: dict[str, ExportedFunction] = field(repr=False)
    with_params: bool
    robot_source: str
    p_robot: tuple[float, ...]


def _as_sx(f: ca.Function, c_name: str) -> ca.Function:
    """``f`` renamed to ``c_name`` as a flat SX Function with dense outputs."""
    if not f.is_a("SXFunction"):
        try:
            f = f.expand()
        except Exception as exc:  # casadi raises RuntimeError subclasses only
            raise ValueError(f"{f.name()}: cannot be expanded to SX for export: {exc}") from exc
    for i in range(f.n_in()):
        if not f.sparsity_in(i).is_dense():
            raise ValueError(f"{f.name()}: input {f.name_in(i)!r} is sparse; dense expected")
    ins = f.sx_in()
    outs = [ca.densify(o) for o in f.call(ins)]
    return ca.Function(c_name, ins, outs, f.name_in(), f.name_out())


def _check_doc(name: str, f: ca.Function, doc: FunctionDoc, with_params: bool) -> None:
    names_in = list(f.name_in())
    expected_in = list(doc.inputs) + (["p_robot"] if with_params else [])
    if names_in != expected_in or list(f.name_out()) != list(doc.outputs):
        raise ValueError(
            f"{name}: inputs/outputs {names_in} -> {list(f.name_out())} do not match the "
            f"documented {expected_in} -> {list(doc.outputs)}"
        )
    docs = list(doc.inputs.values()) + ([P_ROBOT_DOC] if with_params else [])
    for io, sp, d in [(f"input {n}", f.sparsity_in(i), docs[i]) for i, n in enumerate(names_in)] + [
        (f"output {n}", f.sparsity_out(i), d)
        for i, (n, d) in enumerate(zip(f.name_out(), doc.outputs.values(), strict=True))
    ]:
        if d.entries and len(d.entries) != sp.numel():
            raise ValueError(f"{name}: {io} has {sp.numel()} entries, {len(d.entries)} documented")


def _comment_safe(text: str) -> str:
    return str(text).replace("*/", "* /").replace("\n", " ")


def _c_double(x: float) -> str:
    if not math.isfinite(x):
        raise ValueError(f"non-finite parameter {x!r}")
    return repr(float(x))


def _io_lines(label: str, name: str, sp: ca.Sparsity, d: IODoc) -> list[str]:
    shape = f"{sp.size1()}x{sp.size2()}"
    dens = "dense" if sp.is_dense() else f"sparse, {sp.nnz()} stored entries"
    lines = [f" *   {label} {name}[{sp.nnz()}] ({shape}, {dens})"]
    if d.layout:
        lines += [f" *       {t}" for t in textwrap.wrap(_comment_safe(d.layout), 80)]
    for k, (sym, unit, meaning) in enumerate(d.entries):
        tail = f"  {meaning}" if meaning else ""
        lines.append(f" *       [{k:2d}] {sym} [{unit}]{tail}".rstrip())
    return lines


def _regen_command(robot_source: str, with_params: bool) -> str:
    cmd = "sphere-ocp export-c --out DIR"
    if robot_source != "paper":
        cmd += f" --robot {shlex.quote(robot_source)}"
    return cmd + (" --with-params" if with_params else "")


def _upper(c_name: str) -> str:
    return c_name.upper()


def _eval_signature(ef: ExportedFunction) -> tuple[str, list[str], list[str]]:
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
        if not re.fullmatch(r"[A-Za-z_]\w*", n) or n in _C_KEYWORDS or n.endswith("__"):
            raise ValueError(f"{ef.c_name}: {n!r} is not usable as a C parameter name")
    params = [f"const double {n}[{f.nnz_in(i)}]" for i, n in enumerate(ins)]
    params += [f"double {n}[{f.nnz_out(i)}]" for i, n in enumerate(outs_c)]
    return f"int {ef.c_name}_eval({', '.join(params)})", ins, outs_c


def _header(
    funcs: Sequence[ExportedFunction],
    protos: Mapping[str, list[str]],
    library_protos: list[str],
    *,
    with_params: bool,
    robot_source: str,
    p_robot: Sequence[float],
) -> str:
    L: list[str] = []
    L += [
        "/* sphere.h: standalone C99 library of the spherical robot model",
        " * (robot driven by three omnidirectional wheels; sphere_ocp).",
        " *",
        f" * Generated from CasADi {ca.__version__} Functions by sphere_ocp.export_c.",
        " * Regenerate with: " + _comment_safe(_regen_command(robot_source, with_params)),
        f" * Robot file: {_comment_safe(robot_source)}",
        " *",
    ]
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
        val = _c_double(p_robot[k])
        L.append(f" *   [{k:2d}] {sym:<16} = {val:<20} [{unit}] {meaning}".rstrip())
    L += [
        " *",
        " * Conventions: SI units, angles in rad. q = (q1..q5), dq = (x', y', q4', q7', q8',",
        " * q9'); variant: p = (q1, q2, q3), v = (x', y', w2z, q7', q8', q9'), quat = (w, x,",
        " * y, z) scalar first, shell to world. Wheels are numbered 7, 8, 9 as in the paper.",
        " * Matrices are stored column-major. All inputs and outputs are dense.",
        " * Singular configurations (cos q2 = 0; cos q5 = 0 in the paper's coordinates)",
        " * give inf/NaN, and huge values near them: check the inputs (the _eval",
        " * wrappers report non-finite outputs, see below).",
        " *",
        " * Two ways to call each function NAME:",
        " *  1. int NAME_eval(inputs..., outputs...): plain double arrays of the sizes",
        " *     given in the prototype. Returns 0 on success, SPHERE_NONFINITE if an",
        " *     output is NaN or inf (non-finite input or an exact singularity; the",
        " *     outputs are still written), -1 if no memory could be checked out, or",
        " *     the generated function's own nonzero flag. Its work arrays live on",
        " *     the stack, so it is reentrant and thread-safe.",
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
        "/* Returned by the _eval wrappers when an output is NaN or inf. */",
        "#define SPHERE_NONFINITE 1",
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
        up = _upper(ef.c_name)
        d = ef.doc
        in_docs = list(d.inputs.values()) + ([P_ROBOT_DOC] if with_params else [])
        sig = ", ".join(f"{f.name_in(i)}[{f.nnz_in(i)}]" for i in range(f.n_in()))
        sig_out = ", ".join(f"{f.name_out(i)}[{f.nnz_out(i)}]" for i in range(f.n_out()))
        L += [
            "",
            "/* " + "-" * 74,
            f" * {ef.c_name}: ({sig}) -> ({sig_out})",
        ]
        L += [f" *   {t}" for t in textwrap.wrap(_comment_safe(d.summary), 80)]
        for i in range(f.n_in()):
            label = f"arg[{i}]"
            L += _io_lines(label, f.name_in(i), f.sparsity_in(i), in_docs[i])
        for i, od in enumerate(d.outputs.values()):
            L += _io_lines(f"res[{i}]", f.name_out(i), f.sparsity_out(i), od)
        if with_params:
            L.append(" *   (p_robot: see the list at the top of this file)")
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
        L.append(_eval_signature(ef)[0] + ";")
    L += ["", "#ifdef __cplusplus", '} /* extern "C" */', "#endif", "", "#endif /* SPHERE_H */", ""]
    return "\n".join(L)


def _eval_source(funcs: Sequence[ExportedFunction], p_robot: Sequence[float]) -> str:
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
    L += [f"  {_c_double(x)}," for x in p_robot]
    L += [
        "};",
        "",
        "const double* sphere_p_robot_default(void) {",
        "  return sphere_p_robot_values;",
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
        sig, ins, outs = _eval_signature(ef)
        up = _upper(ef.c_name)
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
            "  int mem_, flag_;",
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
                "return SPHERE_NONFINITE;"
                for i, name in enumerate(outs)
            ],
            "  return 0;",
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


def _example_source(funcs: Mapping[str, ExportedFunction], with_params: bool) -> str:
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
            f"  const double {name}[{len(vals)}] = {{{', '.join(_c_double(v) for v in vals)}}};"
        )
    if with_params:
        L.append("  const double* p_robot = sphere_p_robot_default(); /* or your robot's */")
    up = _upper(ef.c_name)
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


def _readme(funcs: Sequence[ExportedFunction], *, with_params: bool, robot_source: str) -> str:
    rows = []
    for ef in funcs:
        f = ef.function
        ins = ", ".join(f"{f.name_in(i)}[{f.nnz_in(i)}]" for i in range(f.n_in()))
        outs = ", ".join(f"{f.name_out(i)}[{f.nnz_out(i)}]" for i in range(f.n_out()))
        rows.append(f"| `{ef.c_name}` | ({ins}) -> ({outs}) | {ef.doc.summary} |")
    params_text = (
        "Every function takes the robot's parameter vector `p_robot[18]` as its **last** "
        "input (order in `sphere.h`); `sphere_p_robot_default()` returns the robot the "
        "export was made from."
        if with_params
        else "The robot's numbers are **built in**; `sphere.h` lists them. "
        "`sphere_p_robot_default()` returns them as the 18-entry vector."
    )
    regen = _regen_command(robot_source, with_params)
    pr_arg = ", sphere_p_robot_default()" if with_params else ""
    return f"""# sphere: the spherical robot model in C99

Standalone C library of the model of a spherical robot driven by three
omnidirectional wheels, exported by `sphere_ocp` from CasADi {ca.__version__}.
It needs a C99 compiler and libm, nothing else (no CasADi).

Robot file: `{robot_source}`. {params_text}
Regenerate with `{regen}`; `--robot FILE` selects another robot.

## Files

| file | what |
|---|---|
| `sphere.h` | the API: every function, its inputs and outputs (sizes, order, units), work sizes |
| `sphere_casadi.c` | the functions (generated by CasADi, warnings cleaned) |
| `sphere_eval.c` | one-call wrappers `sphere_<name>_eval` |
| `example.c` | evaluates the forward dynamics at a sample state |
| `Makefile`, `CMakeLists.txt` | build `libsphere.a`, `libsphere.so` and `example` |

## Build

```sh
make                      # cc -std=c99 -O2 -Wall -Wextra -Werror
./example
make CC=clang CFLAGS=-O3  # another compiler or flags
cmake -S . -B build && cmake --build build   # the same with CMake
```

or by hand: `cc -std=c99 -O2 -c sphere_casadi.c sphere_eval.c` and link with `-lm`.

## Use

```c
#include <stdio.h>
#include "sphere.h"

int main(void) {{
  const double q[5] = {{0}}, dq[6] = {{0}}, tau[3] = {{0.1, 0.0, 0.0}};
  double ddq[6];
  if (sphere_forward_dynamics_eval(q, dq, tau{pr_arg}, ddq) != 0) return 1;
  printf("x'' = %g m/s^2, q7'' = %g rad/s^2\\n", ddq[0], ddq[3]);
  return 0;
}}
```

Build it with `cc -std=c99 -O2 main.c libsphere.a -lm`.

Every function `NAME` also keeps CasADi's calling convention,
`int NAME(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem)`,
with `NAME_work`, `NAME_checkout`/`NAME_release`, `NAME_incref`/`NAME_decref`,
`NAME_n_in`/`NAME_n_out`, `NAME_name_in`/`NAME_name_out` and
`NAME_sparsity_in`/`NAME_sparsity_out`; the header gives the work sizes as
`NAME_SZ_ARG`, `NAME_SZ_RES`, `NAME_SZ_IW`, `NAME_SZ_W` (upper case). From
Python, `casadi.external("sphere_forward_dynamics", "./libsphere.so")` loads it.

Thread safety: the `_eval` wrappers keep their work arrays on the stack and are
reentrant; the generated functions keep no state, so concurrent calls are safe
when each call has its own `arg`, `res`, `iw` and `w`.

All inputs and outputs are dense; matrices are column-major. SI units, angles
in rad. At singular configurations (cos q2 = 0; cos q5 = 0 in the paper's
coordinates) the results are inf or NaN, and huge near them. The `_eval`
wrappers return `SPHERE_NONFINITE` when an output is not finite; the raw
functions do not check. Check the configuration before trusting a result near
a singularity.

`sphere_rk4_step` is one classical RK4 step of the shell-singularity-free
variant's 18-entry state; it renormalizes the quaternion after the step.

## Functions

| function | signature | what |
|---|---|---|
{chr(10).join(rows)}
"""


def export_functions(
    out_dir: str | Path,
    functions: Mapping[str, ca.Function],
    *,
    with_params: bool,
    robot_source: str,
    p_robot: Sequence[float],
    docs: Mapping[str, FunctionDoc] | None = None,
) -> ExportResult:
    """Write the C export of ``functions`` (already including the RK4 step).

    Parameters
    ----------
    out_dir : str or Path
        Created if missing; files of the same names are overwritten.
    functions : mapping of str to casadi.Function
        By base name (``forward_dynamics``, ...); exported as ``sphere_<name>``.
    with_params : bool
        True if each Function takes ``p_robot`` as its last input.
    robot_source : str
        Where the numbers came from, for the header.
    p_robot : sequence of float
        The robot's 18 parameters.
    docs : mapping, optional
        Documentation by base name; defaults to :data:`FUNCTION_DOCS`.

    Returns
    -------
    ExportResult
    """
    docs = FUNCTION_DOCS if docs is None else docs
    p_robot = tuple(float(x) for x in p_robot)
    if len(p_robot) != len(P_ROBOT_DOC.entries):
        raise ValueError(f"p_robot must have {len(P_ROBOT_DOC.entries)} entries")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    exported: dict[str, ExportedFunction] = {}
    for base, f in functions.items():
        if base not in docs:
            raise ValueError(f"no documentation for function {base!r}")
        c_name = PUBLIC_PREFIX + base
        g = _as_sx(f, c_name)
        _check_doc(base, g, docs[base], with_params)
        exported[c_name] = ExportedFunction(c_name, g, docs[base])

    cg = ca.CodeGenerator(
        CASADI_SOURCE,
        {
            # internal symbols become sphere_f0, sphere_s0, ...; the library-wide
            # version functions sphere_casadi_version, ...
            "prefix": PUBLIC_PREFIX.rstrip("_"),
            "verbose": False,
            "with_header": False,
            "casadi_real": "double",
            "casadi_int": "long long int",
        },
    )
    for ef in exported.values():
        cg.add(ef.function)
    code = clean_generated_c(cg.dump())
    bodies = function_bodies(code)
    for c_name in exported:
        body = bodies.get(c_name + "_checkout", "")
        if " ".join(_mask_c(body).split()) != "return 0;":
            raise ValueError(
                f"{c_name}_checkout keeps memory; the header's thread-safety note would be wrong"
            )
    mutable = _mutable_statics(code)
    if mutable:
        raise ValueError(
            f"generated code has mutable static state ({mutable[0]!r}); "
            "the header's thread-safety note would be wrong"
        )
    code = (
        "/* sphere_casadi.c: the sphere_ functions, generated by CasADi and cleaned by\n"
        " * sphere_ocp.export_c (see sphere.h for the API). */\n"
        f'#include "{HEADER_NAME}"\n\n' + code
    )

    # Group the exported prototypes by function (longest name wins: sphere_energy_sf_*
    # belongs to sphere_energy_sf, not to sphere_energy).
    protos: dict[str, list[str]] = {n: [] for n in exported}
    library: list[str] = []
    by_length = sorted(exported, key=len, reverse=True)
    for proto in exported_definitions(code):
        m = re.search(r"([A-Za-z_]\w*)\s*\(", proto)
        sym = m.group(1) if m else ""
        if not sym.startswith(PUBLIC_PREFIX):
            raise ValueError(f"generated symbol {sym!r} lacks the prefix {PUBLIC_PREFIX!r}")
        owner = next(
            (
                n
                for n in by_length
                if sym == n or (sym.startswith(n + "_") and sym[len(n) :] in _API_SUFFIXES)
            ),
            None,
        )
        (protos[owner] if owner else library).append(proto)

    order = list(exported.values())
    files = {
        HEADER_NAME: _header(
            order,
            protos,
            library,
            with_params=with_params,
            robot_source=robot_source,
            p_robot=p_robot,
        ),
        CASADI_SOURCE: code,
        EVAL_SOURCE: _eval_source(order, p_robot),
        EXAMPLE_SOURCE: _example_source(exported, with_params),
        "Makefile": templates.fill(templates.MAKEFILE, SOURCES=" ".join(SOURCES)),
        "CMakeLists.txt": templates.fill(templates.CMAKELISTS, SOURCES=" ".join(SOURCES)),
        "README.md": _readme(order, with_params=with_params, robot_source=robot_source),
    }
    written = []
    for name, text in files.items():
        path = out / name
        path.write_text(text)
        written.append(path)
    log.info("wrote the C export (%d functions) to %s", len(exported), out)
    return ExportResult(
        out_dir=out,
        header=out / HEADER_NAME,
        sources=tuple(out / s for s in SOURCES),
        files=tuple(written),
        functions=exported,
        with_params=with_params,
        robot_source=robot_source,
        p_robot=p_robot,
    )


def export_c(
    out_dir: str | Path,
    robot: SphereRobot,
    *,
    with_params: bool = False,
    robot_source: str = "paper",
) -> ExportResult:
    """Write the standalone C99 library of ``robot`` to ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Export directory (created if missing).
    robot : SphereRobot
        Gives the Functions (``functions()`` or ``functions_p()``) and the
        parameters (``params.to_vector()``).
    with_params : bool
        False: the robot's numbers are built in. True: every function takes
        ``p_robot[18]`` as its last input (same C names).
    robot_source : str
        The robot file the numbers came from (``"paper"`` for the default),
        written into the header.

    Returns
    -------
    ExportResult
        The files written; compile them with :func:`build_export` or the
        ``Makefile``/``CMakeLists.txt`` of the export.
    """
    if with_params:
        fp = robot.functions_p()
        funcs = {n: fp[n + "_p"] for n in MODEL_FUNCTIONS}
    else:
        fx = robot.functions()
        funcs = {n: fx[n] for n in MODEL_FUNCTIONS}
    funcs[RK4_NAME] = rk4_step_function(funcs["forward_dynamics_sf"], funcs["rates_sf"])
    return export_functions(
        out_dir,
        funcs,
        with_params=with_params,
        robot_source=robot_source,
        p_robot=robot.params.to_vector(),
    )


# --------------------------------------------------------------------------- build
@dataclass(frozen=True)
class BuildResult:
    """Products of :func:`build_export` (paths) and how long compiling took."""

    static_lib: Path
    shared_lib: Path
    example: Path | None
    compiler: str
    cflags: tuple[str, ...]
    compile_time_s: float


def find_c_compiler(preferred: str | None = None) -> list[str] | None:
    """The C compiler command: ``preferred``, else ``$CC``, ``cc``, ``gcc``, ``clang``."""
    for cand in (preferred, os.environ.get("CC"), "cc", "gcc", "clang"):
        if not cand:
            continue
        argv = shlex.split(cand)
        if argv and shutil.which(argv[0]):
            return [shutil.which(argv[0]) or argv[0], *argv[1:]]
    return None


def _run(cmd: list[str], cwd: Path, timeout: float) -> None:
    try:
        proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired as exc:
        raise CompileError(f"timed out after {timeout} s: {shlex.join(cmd)}") from exc
    if proc.returncode != 0:
        raise CompileError(
            f"{shlex.join(cmd)} failed (exit {proc.returncode}):\n{proc.stdout}{proc.stderr}"
        )


def build_export(
    out_dir: str | Path,
    *,
    cc: str | None = None,
    cflags: Sequence[str] = STRICT_CFLAGS,
    example: bool = True,
    timeout: float = 300.0,
) -> BuildResult:
    """Compile an export directly (no make): ``libsphere.a``, ``libsphere.so``, ``example``.

    Parameters
    ----------
    out_dir : str or Path
        A directory written by :func:`export_c`.
    cc : str, optional
        Compiler command; default :func:`find_c_compiler`.
    cflags : sequence of str
        Compile flags; the default is the strict set the export guarantees.
    example : bool
        Also build the example program.
    timeout : float
        Seconds allowed per compiler call.

    Raises
    ------
    CompileError
        No compiler, or a compiler call failed (its output is in the message).
    """
    out = Path(out_dir)
    compiler = find_c_compiler(cc)
    if compiler is None:
        raise CompileError("no C compiler found (set CC or install cc/gcc/clang)")
    ar = shutil.which("ar")
    if ar is None:
        raise CompileError("no 'ar' found to make the static library")
    cflags = tuple(cflags)
    t0 = time.perf_counter()
    objects = []
    procs = []
    for src in SOURCES:
        obj = Path(src).with_suffix(".o").name
        cmd = [*compiler, *cflags, "-fPIC", "-c", src, "-o", obj]
        procs.append(
            (
                cmd,
                subprocess.Popen(
                    cmd, cwd=out, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
                ),
            )
        )
        objects.append(obj)
    errors = []
    for cmd, proc in procs:
        try:
            text, _ = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
            errors.append(f"timed out after {timeout} s: {shlex.join(cmd)}")
            continue
        if proc.returncode != 0:
            errors.append(f"{shlex.join(cmd)} failed (exit {proc.returncode}):\n{text}")
    if errors:
        raise CompileError("\n".join(errors))
    static_lib = out / "libsphere.a"
    static_lib.unlink(missing_ok=True)
    _run([ar, "rcs", static_lib.name, *objects], out, timeout)
    _run([*compiler, *cflags, "-shared", "-o", "libsphere.so", *objects, "-lm"], out, timeout)
    exe = None
    if example:
        _run(
            [*compiler, *cflags, "-o", "example", EXAMPLE_SOURCE, static_lib.name, "-lm"],
            out,
            timeout,
        )
        exe = out / "example"
    return BuildResult(
        static_lib=static_lib,
        shared_lib=out / "libsphere.so",
        example=exe,
        compiler=" ".join(compiler),
        cflags=cflags,
        compile_time_s=time.perf_counter() - t0,
    )
