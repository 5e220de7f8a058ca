"""``SphereRobot``: the model as named CasADi Functions.

Coordinates (the paper's):

* ``q``      = (q1, q2, q3, q4, q5) [rad], the configuration the dynamics depend on;
* ``dq``     = (x', y' [m/s], q4', q7', q8', q9' [rad/s]), the independent speeds;
* ``q_full`` = (x, y [m], q1, ..., q9 [rad]).

Shell-singularity-free variant (used by the planner):

* ``p``    = (q1, q2, q3) [rad], platform angles;
* ``v``    = (x', y' [m/s], w2z, q7', q8', q9' [rad/s]); w2z is the world-vertical
  component of the shell's angular velocity;
* ``quat`` = shell orientation, unit quaternion (w, x, y, z), shell -> world.

Every Function has a ``*_p`` twin taking the 18-entry parameter vector
``p_robot`` (order: ``sphere_ocp.model.params.PARAM_NAMES``) as its last input.
"""

from __future__ import annotations

from functools import cached_property
from typing import overload

import casadi as ca
import numpy as np

from sphere_ocp.model.dynamics import (
    paper_speed_map,
    platform_rates,
    shell_rates,
    spd_solve,
)
from sphere_ocp.model.dynamics import sf_terms as _sf_terms
from sphere_ocp.model.kinematics import quat_rate
from sphere_ocp.model.params import N_DRIVE, N_PARAMS, DriveParams, RobotParams

#: Where the paper's configuration ``q`` = (q1, ..., q5) sits in ``q_full`` = (x, y, q1, ..., q9).
Q_IN_Q_FULL = slice(2, 7)

#: Names of the model Functions, in a stable order (the C export follows it).
FUNCTION_NAMES: tuple[str, ...] = (
    "dynamics_terms",
    "forward_dynamics",
    "inverse_dynamics",
    "underactuated_inverse",
    "dependent_rates",
    "full_rates",
    "energy",
    "forward_dynamics_sf",
    "inverse_dynamics_sf",
    "energy_sf",
    "rates_sf",
)

#: Input/output sizes and units, for documentation and the C header.
SIGNATURES: dict[str, dict[str, list[tuple[str, int, str]]]] = {
    "dynamics_terms": {
        "in": [("q", 5, "rad"), ("dq", 6, "m/s, rad/s")],
        "out": [("D", 36, "kg, kg m, kg m^2"), ("Cdq", 6, "N, N m"), ("G", 6, "N, N m")],
    },
    "forward_dynamics": {
        "in": [("q", 5, "rad"), ("dq", 6, "m/s, rad/s"), ("tau", 3, "N m")],
        "out": [("ddq", 6, "m/s^2, rad/s^2")],
    },
    "inverse_dynamics": {
        "in": [("q", 5, "rad"), ("dq", 6, "m/s, rad/s"), ("ddq", 6, "m/s^2, rad/s^2")],
        "out": [("Q", 6, "N, N m")],
    },
    "underactuated_inverse": {
        "in": [("q", 5, "rad"), ("dq", 6, "m/s, rad/s"), ("ddq_u", 3, "m/s^2, rad/s^2")],
        "out": [("ddq_a", 3, "rad/s^2"), ("tau", 3, "N m")],
    },
    "dependent_rates": {
        "in": [("q", 5, "rad"), ("dq", 6, "m/s, rad/s")],
        "out": [("rates", 5, "rad/s")],
    },
    "full_rates": {
        "in": [("q_full", 11, "m, rad"), ("dq", 6, "m/s, rad/s")],
        "out": [("dq_full", 11, "m/s, rad/s")],
    },
    "energy": {
        "in": [("q", 5, "rad"), ("dq", 6, "m/s, rad/s")],
        "out": [("T", 1, "J"), ("V", 1, "J")],
    },
    "forward_dynamics_sf": {
        "in": [("p", 3, "rad"), ("v", 6, "m/s, rad/s"), ("tau", 3, "N m")],
        "out": [("dv", 6, "m/s^2, rad/s^2")],
    },
    "inverse_dynamics_sf": {
        "in": [("p", 3, "rad"), ("v", 6, "m/s, rad/s"), ("dv", 6, "m/s^2, rad/s^2")],
        "out": [("Q", 6, "N, N m")],
    },
    "energy_sf": {
        "in": [("p", 3, "rad"), ("v", 6, "m/s, rad/s")],
        "out": [("T", 1, "J"), ("V", 1, "J")],
    },
    "rates_sf": {
        "in": [("p", 3, "rad"), ("v", 6, "m/s, rad/s"), ("quat", 4, "1")],
        "out": [("dp", 3, "rad/s"), ("dquat", 4, "1/s")],
    },
}


def _build_parametric(with_drive: bool = False) -> dict[str, ca.Function]:
    """All model Functions with the parameter vector as last input (symbolic once).

    With ``with_drive`` they are named ``<name>_drive_p`` and take ``p_drive`` =
    (G, J_rotor) after ``p_robot``.
    """
    P = ca.SX.sym("p_robot", N_PARAMS)
    Pd = ca.SX.sym("p_drive", N_DRIVE) if with_drive else None
    extra = [P, Pd] if with_drive else [P]
    extra_names = ["p_robot", "p_drive"] if with_drive else ["p_robot"]
    suffix = "_drive_p" if with_drive else "_p"
    fns: dict[str, ca.Function] = {}

    def make(name, ins, outs):
        spec = SIGNATURES[name]
        names_in = [n for n, _, _ in spec["in"]] + extra_names
        names_out = [n for n, _, _ in spec["out"]]
        outs = [ca.cse(o) if isinstance(o, ca.SX) else o for o in outs]
        fns[name] = ca.Function(name + suffix, [*ins, *extra], outs, names_in, names_out)

    def sf_terms(pp, vv, PP):
        return _sf_terms(pp, vv, PP, drive=Pd)

    # --- singularity-free variant
    p = ca.SX.sym("p", 3)
    v = ca.SX.sym("v", 6)
    tau = ca.SX.sym("tau", 3)
    dv = ca.SX.sym("dv", 6)
    quat = ca.SX.sym("quat", 4)
    t = sf_terms(p, v, P)
    Qtau = ca.vertcat(0, 0, 0, tau)
    rhs = Qtau - t["Cdq"] - t["G"]
    make("forward_dynamics_sf", [p, v, tau], [spd_solve(t["D"], rhs)])
    make("inverse_dynamics_sf", [p, v, dv], [ca.mtimes(t["D"], dv) + t["Cdq"] + t["G"]])
    make("energy_sf", [p, v], [t["T"], t["V"]])
    make("rates_sf", [p, v, quat], [platform_rates(p, t["w1"]), quat_rate(quat, t["w2"])])

    # --- the paper's coordinates, by the change of speeds v = S(q) dq
    q = ca.SX.sym("q", 5)
    dq = ca.SX.sym("dq", 6)
    ddq = ca.SX.sym("ddq", 6)
    ddq_u = ca.SX.sym("ddq_u", 3)
    q_full = ca.SX.sym("q_full", 11)
    R = t["params"].R
    S, gamma = paper_speed_map(q, dq, R)
    vq = ca.mtimes(S, dq)
    tq = sf_terms(q[0:3], vq, P)
    Dsf = tq["D"]
    Dp = ca.mtimes([S.T, Dsf, S])
    Cp = ca.mtimes(S.T, Dsf[:, 2] * gamma + tq["Cdq"])
    Gp = ca.mtimes(S.T, tq["G"])
    make("dynamics_terms", [q, dq], [Dp, Cp, Gp])
    # Forward dynamics through the variant (same equations, cheaper solve).
    dvq = spd_solve(Dsf, ca.vertcat(0, 0, 0, tau) - tq["Cdq"] - tq["G"])
    q4dd = dvq[2] - gamma - S[2, 0] * dvq[0] - S[2, 1] * dvq[1]
    make("forward_dynamics", [q, dq, tau], [ca.vertcat(dvq[0], dvq[1], q4dd, dvq[3:6])])
    make("inverse_dynamics", [q, dq, ddq], [ca.mtimes(Dp, ddq) + Cp + Gp])
    # The paper's eqs. (26)-(28), with eq. (27) solved correctly.
    Du1, Da1 = Dp[0:3, 0:3], Dp[0:3, 3:6]
    Du2, Da2 = Dp[3:6, 0:3], Dp[3:6, 3:6]
    F = Cp + Gp
    ddq_a = -ca.solve(Da1, ca.mtimes(Du1, ddq_u) + F[0:3])
    tau_u = ca.mtimes(Du2, ddq_u) + ca.mtimes(Da2, ddq_a) + F[3:6]
    make("underactuated_inverse", [q, dq, ddq_u], [ddq_a, tau_u])
    q5d, q6d = shell_rates(q, dq, R)
    prates = platform_rates(q[0:3], tq["w1"])
    make("dependent_rates", [q, dq], [ca.vertcat(prates, q5d, q6d)])
    qf = q_full[Q_IN_Q_FULL]
    Sf, _ = paper_speed_map(qf, dq, R)
    tf = sf_terms(qf[0:3], ca.mtimes(Sf, dq), P)
    pr_full = platform_rates(qf[0:3], tf["w1"])
    q5f, q6f = shell_rates(qf, dq, R)
    make(
        "full_rates",
        [q_full, dq],
        [ca.vertcat(dq[0], dq[1], pr_full, dq[2], q5f, q6f, dq[3:6])],
    )
    make("energy", [q, dq], [tq["T"], tq["V"]])
    return fns


_PARAMETRIC: dict[bool, dict[str, ca.Function]] = {}


def parametric_functions(with_drive: bool = False) -> dict[str, ca.Function]:
    """The ``*_p`` (or ``*_drive_p``) Functions, built once per process, keyed by base name."""
    if with_drive not in _PARAMETRIC:
        _PARAMETRIC[with_drive] = _build_parametric(with_drive)
    return _PARAMETRIC[with_drive]


def _bind(fp: ca.Function, name: str, values: list[np.ndarray]) -> ca.Function:
    """Fix the trailing parameter inputs of ``fp`` to numbers, folding the constants."""
    n = fp.n_in() - len(values)
    ins = [ca.SX.sym(fp.name_in(i), fp.sparsity_in(i)) for i in range(n)]
    outs = fp.call([*ins, *(ca.SX(ca.DM(v)) for v in values)])
    outs = [ca.cse(o) for o in outs]
    return ca.Function(name, ins, outs, fp.name_in()[:n], fp.name_out())


#: Kinds of model Function and the suffix of their attribute names on :class:`SphereRobot`.
_KINDS = {"fixed": "", "p": "_p", "drive_p": "_drive_p"}
_EXTRA_INPUTS: dict[str, tuple[str, ...]] = {
    "fixed": (),
    "p": ("p_robot (18)",),
    "drive_p": ("p_robot (18)", "p_drive (2)"),
}
_KIND_NOTES = {
    "fixed": "This robot's numbers (and its drive's, if any) are built in.",
    "p": "The plain model (no drive) for any robot: ``p_robot`` in the order of ``PARAM_NAMES``.",
    "drive_p": "The model with geared rotors for any robot: ``p_robot`` in the order of "
    "``PARAM_NAMES``, ``p_drive = (G, J_rotor)``.",
}


def _signature_text(base: str, extra: tuple[str, ...] = ()) -> str:
    """``name(in (size) [unit], ...) -> out (size) [unit], ...`` from :data:`SIGNATURES`."""
    spec = SIGNATURES[base]

    def part(items):
        return ", ".join(f"{n} ({k}) [{u}]" for n, k, u in items)

    ins = part(spec["in"]) + "".join(f", {e}" for e in extra)
    return f"{base}({ins}) -> {part(spec['out'])}"


class ModelFunction:
    """A model Function as an attribute of :class:`SphereRobot`, built on first use.

    Declared once per name in the class body, so IDEs, type checkers and
    :func:`inspect.getmembers` see every Function; on an instance it gives a
    ``casadi.Function``, on the class the descriptor itself (its ``__doc__`` names
    the inputs and outputs with their sizes and units, from :data:`SIGNATURES`).

    Parameters
    ----------
    summary : str
        What the Function computes (one line).
    kind : {"fixed", "p", "drive_p"}
        ``fixed``: this robot's numbers (its drive's too) built in; ``p``: the plain
        model with ``p_robot`` (18) as the last input; ``drive_p``: the model with
        geared rotors, inputs ``..., p_robot (18), p_drive (2)``.
    """

    def __init__(self, summary: str, kind: str = "fixed"):
        if kind not in _KINDS:
            raise ValueError(f"kind must be one of {sorted(_KINDS)}, got {kind!r}")
        self.summary = summary
        self.kind = kind
        self.base = ""
        self.name = ""

    def __set_name__(self, owner: type, name: str) -> None:
        suffix = _KINDS[self.kind]
        base = name[: len(name) - len(suffix)] if suffix else name
        if not name.endswith(suffix) or base not in FUNCTION_NAMES:
            raise TypeError(f"{name!r} is not a model Function of kind {self.kind!r}")
        self.base, self.name = base, name
        self.__doc__ = (
            f"{self.summary}\n\n``{_signature_text(base, _EXTRA_INPUTS[self.kind])}``"
            f" (casadi.Function ``{name}``).\n\n{_KIND_NOTES[self.kind]}"
        )

    @overload
    def __get__(self, obj: None, owner: type | None = None) -> ModelFunction: ...

    @overload
    def __get__(self, obj: SphereRobot, owner: type | None = None) -> ca.Function: ...

    def __get__(self, obj: SphereRobot | None, owner: type | None = None):
        if obj is None:
            return self
        if self.kind == "fixed":
            return obj._fixed_function(self.base)
        return parametric_functions(self.kind == "drive_p")[self.base]


class SphereRobot:
    """The robot model for one set of parameters.

    Parameters
    ----------
    params : RobotParams, optional
        Defaults to :meth:`RobotParams.paper`.
    drive : DriveParams, optional
        Motors driving the wheels through gears; their rotors spin on the platform
        at G times the wheel rates. Without it the wheels are driven directly (the
        paper's model).

    Attributes
    ----------
    dynamics_terms, forward_dynamics, inverse_dynamics, underactuated_inverse,
    dependent_rates, full_rates, energy, forward_dynamics_sf, inverse_dynamics_sf,
    energy_sf, rates_sf : casadi.Function
        Numbers built in (the drive's too, if any); named inputs and outputs as in
        :data:`SIGNATURES`. Built on first use and kept.
    <name>_p : casadi.Function
        The paper's model (no drive) with ``p_robot`` (18) as the last input.
    <name>_drive_p : casadi.Function
        With drives: inputs ``..., p_robot (18), p_drive (2) = (G, J_rotor)``.
    """

    # --- this robot's numbers built in
    dynamics_terms = ModelFunction("Terms of D(q) ddq + C(q, dq) dq + G(q) = Q, paper's speeds.")
    forward_dynamics = ModelFunction("Accelerations ddq under the torques, paper's coordinates.")
    inverse_dynamics = ModelFunction("Generalised forces Q = D ddq + C dq + G, paper's speeds.")
    underactuated_inverse = ModelFunction(
        "The paper's eqs. (26)-(28): wheel accelerations and torques from the shell's."
    )
    dependent_rates = ModelFunction("Platform and shell rates (q1', q2', q3', q5', q6').")
    full_rates = ModelFunction("Rates of the 11 full coordinates from the independent speeds.")
    energy = ModelFunction("Kinetic and potential energy, paper's coordinates.")
    forward_dynamics_sf = ModelFunction("Variant: speed derivatives dv under the torques.")
    inverse_dynamics_sf = ModelFunction("Variant: generalised forces Q = D(p) dv + C v + G.")
    energy_sf = ModelFunction("Variant: kinetic and potential energy.")
    rates_sf = ModelFunction("Variant: platform angle rates and the shell quaternion's rate.")

    # --- the plain model, p_robot last
    dynamics_terms_p = ModelFunction(dynamics_terms.summary, "p")
    forward_dynamics_p = ModelFunction(forward_dynamics.summary, "p")
    inverse_dynamics_p = ModelFunction(inverse_dynamics.summary, "p")
    underactuated_inverse_p = ModelFunction(underactuated_inverse.summary, "p")
    dependent_rates_p = ModelFunction(dependent_rates.summary, "p")
    full_rates_p = ModelFunction(full_rates.summary, "p")
    energy_p = ModelFunction(energy.summary, "p")
    forward_dynamics_sf_p = ModelFunction(forward_dynamics_sf.summary, "p")
    inverse_dynamics_sf_p = ModelFunction(inverse_dynamics_sf.summary, "p")
    energy_sf_p = ModelFunction(energy_sf.summary, "p")
    rates_sf_p = ModelFunction(rates_sf.summary, "p")

    # --- the model with geared rotors, p_robot and p_drive last
    dynamics_terms_drive_p = ModelFunction(dynamics_terms.summary, "drive_p")
    forward_dynamics_drive_p = ModelFunction(forward_dynamics.summary, "drive_p")
    inverse_dynamics_drive_p = ModelFunction(inverse_dynamics.summary, "drive_p")
    underactuated_inverse_drive_p = ModelFunction(underactuated_inverse.summary, "drive_p")
    dependent_rates_drive_p = ModelFunction(dependent_rates.summary, "drive_p")
    full_rates_drive_p = ModelFunction(full_rates.summary, "drive_p")
    energy_drive_p = ModelFunction(energy.summary, "drive_p")
    forward_dynamics_sf_drive_p = ModelFunction(forward_dynamics_sf.summary, "drive_p")
    inverse_dynamics_sf_drive_p = ModelFunction(inverse_dynamics_sf.summary, "drive_p")
    energy_sf_drive_p = ModelFunction(energy_sf.summary, "drive_p")
    rates_sf_drive_p = ModelFunction(rates_sf.summary, "drive_p")

    def __init__(self, params: RobotParams | None = None, drive: DriveParams | None = None):
        self.params = RobotParams.paper() if params is None else params
        self.drive = drive
        self.p_robot: np.ndarray = self.params.to_vector()
        self.p_drive: np.ndarray | None = None if drive is None else drive.to_vector()
        self._fixed: dict[str, ca.Function] = {}

    def __repr__(self) -> str:
        return f"SphereRobot({self.params!r}, drive={self.drive!r})"

    def _fixed_function(self, name: str) -> ca.Function:
        """Model Function ``name`` with this robot's numbers built in (built once)."""
        if name not in self._fixed:
            if self.p_drive is None:
                fp, values = parametric_functions(False)[name], [self.p_robot]
            else:
                fp, values = parametric_functions(True)[name], [self.p_robot, self.p_drive]
            self._fixed[name] = _bind(fp, name, values)
        return self._fixed[name]

    def functions(self) -> dict[str, ca.Function]:
        """All model Functions with this robot's numbers built in."""
        return {n: self._fixed_function(n) for n in FUNCTION_NAMES}

    def functions_p(self) -> dict[str, ca.Function]:
        """All ``*_p`` Functions (``p_robot`` last), keyed ``<name>_p``."""
        return {n + "_p": parametric_functions()[n] for n in FUNCTION_NAMES}

    @cached_property
    def R(self) -> float:
        """Shell radius ``l + r`` [m]."""
        return self.params.R


def model_function_names() -> tuple[str, ...]:
    """Every model Function attribute of :class:`SphereRobot`: each of
    :data:`FUNCTION_NAMES` and its ``_p`` and ``_drive_p`` twins."""
    return tuple(n + suffix for suffix in _KINDS.values() for n in FUNCTION_NAMES)


_undeclared = [
    n for n in model_function_names() if not isinstance(vars(SphereRobot).get(n), ModelFunction)
]
if _undeclared:  # a name added to FUNCTION_NAMES needs its attributes on SphereRobot
    raise TypeError(f"SphereRobot does not declare {_undeclared}")
