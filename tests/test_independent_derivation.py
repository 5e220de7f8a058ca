"""The model against an independent constrained-Lagrangian derivation.

``lagrange_oracle`` builds the robot's equations from the full 11-coordinate
Lagrangian with multipliers (its own angular velocities, contact kinematics and
generalized forces).  The first group of tests checks the oracle itself
(conservation of energy, power balance, SPD mass matrix, agreement with the
spec's printed formulas); the second compares the library's public Functions
with it at random states of two robots: the paper's, and a deliberately
asymmetric one.

Tolerances: both sides are exact up to floating-point rounding (no iterative
solver is involved), so agreement is required to ``REL_TOL = 1e-9`` relative to
the max-norm of the compared vector, plus an absolute floor of ``1e-12``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import support.lagrange_oracle as lo

from sphere_ocp.model.robot import Q_IN_Q_FULL

REL_TOL = 1e-9
ABS_FLOOR = 1e-12
N_STATES = 25


def _rel_err(value, reference) -> float:
    value = np.asarray(value, float).ravel()
    reference = np.asarray(reference, float).ravel()
    return float(np.max(np.abs(value - reference)) / (np.max(np.abs(reference)) + ABS_FLOOR))


def _random_states(seed: int, n: int = N_STATES):
    """(q_full, independent speeds, tau) with |q2|, |q5| < 1.2 rad."""
    rng = np.random.default_rng(seed)
    states = []
    for _ in range(n):
        q = rng.uniform(-math.pi, math.pi, 11)
        q[0:2] = rng.normal(size=2)
        q[3] = rng.uniform(-1.2, 1.2)
        q[6] = rng.uniform(-1.2, 1.2)
        dq = rng.normal(size=6)
        tau = rng.normal(size=3)
        states.append((q, dq, tau))
    return states


def _asym_inertia(seed: int = 7) -> np.ndarray:
    """SPD, clearly non-diagonal, physically realizable (triangle inequality) inertia."""
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    angle = rng.uniform(0.6, 1.2)
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    rot = np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)
    j = rot @ np.diag([0.45, 0.70, 0.95]) @ rot.T
    return 0.5 * (j + j.T)


ASYM_CHANGES = dict(alpha_deg=30.0, psi0_deg=17.0, L1=0.15, m3=0.8)


# --------------------------------------------------------------------------
# The oracle on its own
# --------------------------------------------------------------------------
ORACLE_ROBOTS = {
    "paper": lo.OracleParams(),
    "asym": dataclasses.replace(
        lo.OracleParams(), J_B1=tuple(map(tuple, _asym_inertia())), **ASYM_CHANGES
    ),
}


@pytest.fixture(scope="module", params=sorted(ORACLE_ROBOTS))
def oracle_case(request):
    params = ORACLE_ROBOTS[request.param]
    return params, lo.get_oracle(params)


def test_oracle_matches_spec_kinematic_formulas(oracle_case):
    """Eqs. (1), (2) against skew(R^T R'); eqs. (7)-(11) against the contact derivation."""
    params, orc = oracle_case
    R = params.l + params.r
    _, a, _ = lo.wheel_geometry(params)
    worst = 0.0
    for q, dqi, _ in _random_states(11):
        qd = orc.full_rates(q, dqi)
        k = orc.kinematics(q, qd)
        c2, s2 = math.cos(q[3]), math.sin(q[3])
        c3, s3 = math.cos(q[4]), math.sin(q[4])
        c4, s4 = math.cos(q[5]), math.sin(q[5])
        c5, s5 = math.cos(q[6]), math.sin(q[6])
        d1, d2, d3, d4, d5, d6 = qd[2:8]
        w1_eq1 = [c3 * d2 - c2 * s3 * d1, s2 * d1 + d3, c2 * c3 * d1 + s3 * d2]
        rz4 = np.array([[c4, -s4, 0.0], [s4, c4, 0.0], [0.0, 0.0, 1.0]])
        w2_eq2 = rz4 @ [d5, c5 * d6, d4 + s5 * d6]
        scale = np.max(np.abs(qd)) + 1.0
        errs = [
            np.max(np.abs(k["w1_body"] - w1_eq1)),
            np.max(np.abs(k["w2_world"] - w2_eq2)),
            abs(d5 - (s4 * qd[0] - c4 * qd[1]) / R),  # eq. (7)
            abs(d6 - (c4 * qd[0] + s4 * qd[1]) / (R * c5)),  # eq. (8)
            *(
                abs(R * a[j] @ (k["w2_in1"] - k["w1_body"]) - params.r * qd[8 + j])
                for j in range(3)
            ),  # eqs. (9)-(11)
            np.max(np.abs(k["normal_slip"])),  # no interpenetration at the wheels
            abs(k["ground_vz"][0]),  # nor at the ground
            np.max(np.abs(k["constraint"])),
        ]
        # Wheel angular velocity = platform's + q_{6+j}' a_j (in {1}).
        for j in range(3):
            errs.append(np.max(np.abs(k["w_wheels_in1"][:, j] - (k["w1_body"] + qd[8 + j] * a[j]))))
        worst = max(worst, max(errs) / scale)
    assert worst < 1e-13, worst


def test_oracle_generalized_force_is_wheel_torque(oracle_case):
    """Virtual power of +tau a_j on the wheel and -tau a_j on the platform."""
    _, orc = oracle_case
    for q, dqi, tau in _random_states(12, 5):
        Q = orc.terms(q, orc.full_rates(q, dqi), tau)["Q"]
        expected = np.zeros(11)
        expected[8:11] = tau
        assert np.max(np.abs(Q - expected)) < 1e-13


def test_oracle_mass_matrix_spd_and_two_solves_agree(oracle_case):
    """M symmetric positive definite; multiplier solve == projected (D, C dq, G) solve."""
    _, orc = oracle_case
    worst_sym, min_eig, worst_acc = 0.0, np.inf, 0.0
    for q, dqi, tau in _random_states(13):
        qd = orc.full_rates(q, dqi)
        t = orc.terms(q, qd, tau)
        M = t["M"]
        worst_sym = max(worst_sym, np.max(np.abs(M - M.T)))
        min_eig = min(min_eig, np.linalg.eigvalsh(M)[0])
        qdd, _ = orc.accelerations(q, qd, tau)
        D, cdq, G = orc.projected_terms(q, dqi)
        assert np.linalg.eigvalsh(D)[0] > 0.0
        ddq = np.linalg.solve(D, np.concatenate([np.zeros(3), tau]) - cdq - G)
        worst_acc = max(worst_acc, _rel_err(qdd[list(lo.INDEP)], ddq))
        # The constrained accelerations satisfy A qdd + Adot qd = 0.
        assert np.max(np.abs(t["A"] @ qdd + t["Adot_qd"])) < 1e-9 * (1 + np.max(np.abs(qdd)))
    assert worst_sym < 1e-14
    assert min_eig > 1e-4  # smallest: the wheels' transverse/axial inertia, ~2e-3
    assert worst_acc < 1e-11, worst_acc


def test_oracle_independent_of_ignorable_coordinates(oracle_case):
    """x, y, q6..q9 do not enter the accelerations (the model takes q1..q5 only)."""
    _, orc = oracle_case
    rng = np.random.default_rng(14)
    for q, dqi, tau in _random_states(15, 5):
        q2 = q.copy()
        q2[[0, 1, 7, 8, 9, 10]] = rng.uniform(-3.0, 3.0, 6)
        a1 = orc.accelerations(q, orc.full_rates(q, dqi), tau)[0]
        a2 = orc.accelerations(q2, orc.full_rates(q2, dqi), tau)[0]
        assert _rel_err(a2, a1) < 1e-12


def test_oracle_power_balance(oracle_case):
    """d(T + V)/dt = sum tau_j q_{6+j}' exactly (constraint forces do no work)."""
    _, orc = oracle_case
    worst = 0.0
    for q, dqi, tau in _random_states(16):
        qd = orc.full_rates(q, dqi)
        qdd, _ = orc.accelerations(q, qd, tau)
        power = float(tau @ qd[8:11])
        de = orc.energy_rate(q, qd, qdd)
        worst = max(worst, abs(de - power) / (abs(power) + 1.0))
    assert worst < 1e-11, worst


def test_oracle_potential_at_rest():
    params = lo.OracleParams()
    orc = lo.get_oracle(params)
    _, V = orc.energy(np.zeros(11), np.zeros(11))
    expected = -(params.m1 * params.L1 - 3 * params.m3 * params.l * math.sin(math.radians(45)))
    assert V == pytest.approx(expected * params.g, rel=1e-14)
    qdd, _ = orc.accelerations(np.zeros(11), np.zeros(11))
    assert np.max(np.abs(qdd)) < 1e-12  # the upright rest state is an equilibrium


@pytest.mark.slow
def test_oracle_conserves_energy_rk4():
    """RK4 with constant torques: T + V - W is conserved with 4th-order convergence."""
    params = ORACLE_ROBOTS["asym"]
    orc = lo.get_oracle(params)
    rng = np.random.default_rng(17)
    q0 = np.zeros(11)
    q0[2:7] = [0.3, 0.4, -0.2, 0.5, -0.3]
    qd0 = orc.full_rates(q0, rng.normal(size=6))
    tau = (0.3, -0.2, 0.1)
    drift, cres = [], []
    for dt in (2e-3, 1e-3):
        qs, qds, work = lo.rk4_passive(orc, q0, qd0, dt, round(0.5 / dt), tau)
        energies = np.array([orc.energy(a, b) for a, b in zip(qs, qds, strict=True)])
        budget = energies.sum(axis=1) - work
        drift.append(np.max(np.abs(budget - budget[0])) / np.max(energies[:, 0]))
        cres.append(
            max(np.max(np.abs(orc.constraint_matrix(a) @ b)) for a, b in zip(qs, qds, strict=True))
        )
    assert drift[1] < 1e-9, drift
    assert drift[0] / drift[1] > 10.0, drift  # ~16 for a 4th-order method
    assert cres[1] < 1e-9 and cres[0] / cres[1] > 10.0, cres


# --------------------------------------------------------------------------
# The model against the oracle
# --------------------------------------------------------------------------
@dataclasses.dataclass
class Case:
    name: str
    params: object
    robot: object
    oracle: lo.LagrangeOracle
    states: list


def _like(template, matrix: np.ndarray):
    """``matrix`` in the container type the library uses for J_B1."""
    if isinstance(template, np.ndarray):
        return np.array(matrix)
    return tuple(tuple(float(v) for v in row) for row in matrix)


def _model_params(name: str):
    from sphere_ocp import RobotParams

    p = RobotParams.paper()
    if name == "paper":
        return p
    return dataclasses.replace(p, J_B1=_like(p.J_B1, _asym_inertia()), **ASYM_CHANGES)


@pytest.fixture(scope="module", params=["paper", "asym"])
def case(request) -> Case:
    from sphere_ocp import SphereRobot

    params = _model_params(request.param)
    seed = {"paper": 101, "asym": 202}[request.param]
    return Case(
        request.param, params, SphereRobot(params), lo.get_oracle(params), _random_states(seed)
    )


def _num(x) -> np.ndarray:
    return np.array(x, dtype=float).ravel()


def _report(name, worst, where, extra=""):
    return f"{name}: max rel err {worst:.3e} at state {where} {extra}"


def test_model_params_are_the_intended_robots(case):
    """RobotParams.paper() is Table 1 (+ alpha 45, psi0 0, g 9.81), and the variant
    carries the intended changes (guards the comparison itself)."""
    got = np.array(lo.params_key(case.params))
    want = np.array(lo.params_key(ORACLE_ROBOTS[case.name]))
    assert np.allclose(got, want, rtol=1e-15, atol=1e-15), (got, want)


def test_forward_dynamics_matches_oracle(case):
    worst, where, detail = 0.0, None, None
    for i, (q, dqi, tau) in enumerate(case.states):
        qdd = lo.oracle_accelerations(case.params, q, dqi, tau)
        ref = qdd[list(lo.INDEP)]
        got = _num(case.robot.forward_dynamics(q[Q_IN_Q_FULL], dqi, tau))
        err = _rel_err(got, ref)
        if err > worst:
            worst, where, detail = err, i, (got - ref)
    assert worst <= REL_TOL, _report(case.name, worst, where, f"diff={detail}")


def test_dependent_and_full_rates_match_oracle(case):
    worst_dep, worst_full = 0.0, 0.0
    for q, dqi, _ in case.states:
        ref = lo.oracle_full_rates(case.params, q, dqi)
        dep = _num(case.robot.dependent_rates(q[Q_IN_Q_FULL], dqi))
        full = _num(case.robot.full_rates(q, dqi))
        worst_dep = max(worst_dep, _rel_err(dep, ref[list(lo.DEP)]))
        worst_full = max(worst_full, _rel_err(full, ref))
    assert worst_dep <= REL_TOL, worst_dep
    assert worst_full <= REL_TOL, worst_full


def test_energy_matches_oracle(case):
    worst_t, worst_v = 0.0, 0.0
    for q, dqi, _ in case.states:
        T_ref, V_ref = lo.oracle_energy(case.params, q, lo.oracle_full_rates(case.params, q, dqi))
        T, V = (float(v) for v in case.robot.energy(q[Q_IN_Q_FULL], dqi))
        worst_t = max(worst_t, abs(T - T_ref) / (abs(T_ref) + ABS_FLOOR))
        worst_v = max(worst_v, abs(V - V_ref) / (abs(V_ref) + ABS_FLOOR))
    assert worst_t <= REL_TOL, worst_t
    assert worst_v <= REL_TOL, worst_v


def test_dynamics_terms_match_projected_lagrangian(case):
    """D = S^T M S, C dq = S^T (M S' dq + h), G = S^T grad V (S: rates from dq)."""
    worst = {"D": 0.0, "Cdq": 0.0, "G": 0.0}
    for q, dqi, _ in case.states:
        D_ref, cdq_ref, G_ref = case.oracle.projected_terms(q, dqi)
        D, cdq, G = case.robot.dynamics_terms(q[Q_IN_Q_FULL], dqi)
        worst["D"] = max(worst["D"], _rel_err(np.array(D, float), D_ref))
        worst["Cdq"] = max(worst["Cdq"], _rel_err(_num(cdq), cdq_ref))
        worst["G"] = max(worst["G"], _rel_err(_num(G), G_ref))
    assert max(worst.values()) <= REL_TOL, worst


def test_singularity_free_variant_matches_oracle(case):
    """With w2z = q4' + s5 q6', the sf dynamics and energy equal the oracle's."""
    worst_dv, worst_e, where = 0.0, 0.0, None
    for i, (q, dqi, tau) in enumerate(case.states):
        qd = lo.oracle_full_rates(case.params, q, dqi)
        qdd = lo.oracle_accelerations(case.params, q, dqi, tau)
        s5, c5 = math.sin(q[6]), math.cos(q[6])
        w2z = qd[5] + s5 * qd[7]
        dw2z = qdd[5] + c5 * qd[6] * qd[7] + s5 * qdd[7]
        v = np.array([qd[0], qd[1], w2z, *qd[8:11]])
        ref = np.array([qdd[0], qdd[1], dw2z, *qdd[8:11]])
        got = _num(case.robot.forward_dynamics_sf(q[Q_IN_Q_FULL][:3], v, tau))
        err = _rel_err(got, ref)
        if err > worst_dv:
            worst_dv, where = err, i
        T_ref, V_ref = lo.oracle_energy(case.params, q, qd)
        T, V = (float(x) for x in case.robot.energy_sf(q[Q_IN_Q_FULL][:3], v))
        worst_e = max(worst_e, abs(T - T_ref) / abs(T_ref), abs(V - V_ref) / abs(V_ref))
    assert worst_dv <= REL_TOL, _report(case.name, worst_dv, where)
    assert worst_e <= REL_TOL, worst_e


def test_comparison_detects_a_small_model_error(case):
    """A 0.1 % change of one length in the oracle is far outside the tolerance."""
    wrong = lo.OracleParams(
        **{f.name: getattr(case.params, f.name) for f in dataclasses.fields(lo.OracleParams)}
    )
    wrong = dataclasses.replace(wrong, L1=float(case.params.L1) * 1.001)
    worst = 0.0
    for q, dqi, tau in case.states[:5]:
        ref = lo.oracle_accelerations(wrong, q, dqi, tau)[list(lo.INDEP)]
        got = _num(case.robot.forward_dynamics(q[Q_IN_Q_FULL], dqi, tau))
        worst = max(worst, _rel_err(got, ref))
    assert worst > 1e3 * REL_TOL, worst
