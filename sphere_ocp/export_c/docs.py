"""Documentation tables of the exported Functions: every input and output, entry by entry.

The tables (:data:`FUNCTION_DOCS`, :data:`P_ROBOT_DOC`, :data:`RK4_STATE_DOC`)
give each stored entry a symbol, a unit and a meaning; the header and the
README are written from them. :func:`check_doc` compares them with the
Functions' own names and sizes at export time, so a renamed or resized input
stops the export instead of mislabelling the header.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from sphere_ocp.export_c.names import RK4_NAME
from sphere_ocp.state import (
    N_STATE,
    PLATFORM,
    QUAT,
    SPEEDS,
    STATE_NAMES,
    WHEEL_ANGLES,
    WHEELS,
    XY,
)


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


#: The input angles whose cosine vanishing is a coordinate singularity: the
#: platform's roll q2 and the shell's second Euler angle q5 (paper coordinates).
SINGULAR_ANGLES: tuple[str, ...] = ("q2", "q5")


@dataclass(frozen=True)
class FunctionDoc:
    """Documentation of one Function: a summary and its inputs and outputs by name.

    ``singular`` names the angles of :data:`SINGULAR_ANGLES` at whose ``cos = 0``
    this Function's outputs blow up (for example the variant's dynamics stay regular
    at cos q2 = 0, its kinematics ``rates_sf`` do not). The ``_eval``
    wrapper flags an input entry with one of these symbols whose ``|cos|`` is below
    ``SPHERE_COS_MARGIN``.
    """

    summary: str
    inputs: dict[str, IODoc]
    outputs: dict[str, IODoc]
    singular: tuple[str, ...] = ()


Entry = tuple[str, str, str]
"""(symbol, unit, meaning) of one stored entry."""


def _wheels(fmt: str, unit: str, meaning: str) -> tuple[Entry, ...]:
    """One entry per wheel j of ``WHEELS``; ``{j}`` is its number, ``{k}`` its axis (1, 2, 3)."""
    return tuple(
        (fmt.format(j), unit, meaning.format(j=j, k=k)) for k, j in enumerate(WHEELS, start=1)
    )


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


def _gen_forces(third: str, prefix: str = "Q_", meaning: str = "") -> tuple[Entry, ...]:
    """Rows of a generalized-force vector: (x, y, ``third``, q7, q8, q9)."""
    rows = (("x", "N"), ("y", "N"), (third, "N m"), *((f"q{j}", "N m") for j in WHEELS))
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


def _state_entries() -> tuple[Entry, ...]:
    """The RK4 state's entries, placed by the slices of :mod:`sphere_ocp.state`."""
    entries: list[Entry | None] = [None] * N_STATE
    entries[XY] = (("x", "m", "shell centre, world x"), ("y", "m", "shell centre, world y"))
    entries[PLATFORM] = _PLATFORM
    entries[QUAT] = _QUAT
    entries[WHEEL_ANGLES] = _wheels("q{}", "rad", "wheel {j} angle relative to the platform")
    entries[SPEEDS] = _V
    missing = [STATE_NAMES[i] for i, e in enumerate(entries) if e is None]
    if missing:
        raise ValueError(f"state entries without documentation: {missing}")
    return tuple(e for e in entries if e is not None)


#: The 18 entries of the RK4 state X (the layout of :mod:`sphere_ocp.state`).
RK4_STATE_DOC = IODoc(_state_entries())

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
        singular=("q5",),
    ),
    "forward_dynamics": FunctionDoc(
        "Accelerations ddq from D ddq = Q - C dq - G, Q = (0, 0, 0, tau7, tau8, tau9).",
        {"q": IODoc(_Q), "dq": IODoc(_DQ), "tau": IODoc(_TAU)},
        {"ddq": IODoc(_DDQ)},
        singular=("q5",),
    ),
    "inverse_dynamics": FunctionDoc(
        "Generalized forces Q = D ddq + C dq + G (rows 0-2 vanish on a feasible motion).",
        {"q": IODoc(_Q), "dq": IODoc(_DQ), "ddq": IODoc(_DDQ)},
        {"Q": IODoc(_QGEN)},
        singular=("q5",),
    ),
    "underactuated_inverse": FunctionDoc(
        "The paper's eqs. (26)-(28): from the shell's accelerations ddq_u, the wheel "
        "accelerations ddq_a the unactuated rows require and the motor torques tau.",
        {"q": IODoc(_Q), "dq": IODoc(_DQ), "ddq_u": IODoc(_DDQ[:3])},
        {"ddq_a": IODoc(_DDQ[3:]), "tau": IODoc(_TAU)},
        singular=("q5",),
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
        singular=("q2", "q5"),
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
        singular=("q2", "q5"),
    ),
    "energy": FunctionDoc(
        "Kinetic and potential energy in the paper's coordinates.",
        {"q": IODoc(_Q), "dq": IODoc(_DQ)},
        dict(_ENERGY),
        singular=("q5",),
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
        singular=("q2",),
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
        singular=("q2",),
    ),
}


def check_doc(name: str, f: ca.Function, doc: FunctionDoc, with_params: bool) -> None:
    """Raise ``ValueError`` unless ``f``'s input/output names and sizes are those of ``doc``.

    With ``with_params`` the last input must be ``p_robot`` (:data:`P_ROBOT_DOC`).
    """
    names_in = list(f.name_in())
    expected_in = list(doc.inputs) + (["p_robot"] if with_params else [])
    if names_in != expected_in or list(f.name_out()) != list(doc.outputs):
        raise ValueError(
            f"{name}: inputs/outputs {names_in} -> {list(f.name_out())} do not match the "
            f"documented {expected_in} -> {list(doc.outputs)}"
        )
    docs = list(doc.inputs.values()) + ([P_ROBOT_DOC] if with_params else [])
    symbols = {e[0] for d in doc.inputs.values() for e in d.entries}
    for angle in doc.singular:
        if angle not in SINGULAR_ANGLES or angle not in symbols:
            raise ValueError(
                f"{name}: singular angle {angle!r} must be one of {SINGULAR_ANGLES} "
                "and an input entry"
            )
    for io, sp, d in [(f"input {n}", f.sparsity_in(i), docs[i]) for i, n in enumerate(names_in)] + [
        (f"output {n}", f.sparsity_out(i), d)
        for i, (n, d) in enumerate(zip(f.name_out(), doc.outputs.values(), strict=True))
    ]:
        if d.entries and len(d.entries) != sp.numel():
            raise ValueError(f"{name}: {io} has {sp.numel()} entries, {len(d.entries)} documented")
