"""The one place where YAML files become validated, frozen dataclasses.

Every error raised here is a :class:`~sphere_ocp.errors.ConfigError` naming
the file, the (dotted) key and what was expected.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from sphere_ocp.errors import ConfigError
from sphere_ocp.model.params import ROBOT_KEYS, RobotParams
from sphere_ocp.yaml_io import check_keys, read_yaml_mapping

_REQUIRED_ROBOT_KEYS = ("r", "l", "L1", "m1", "m2", "m3", "J_B1", "J_B2", "J_B3")


def robot_from_mapping(
    data: Mapping[str, Any], *, file: str | None = None, prefix: str | None = None
) -> RobotParams:
    """Build :class:`RobotParams` from a mapping with the YAML keys.

    ``L2`` is accepted only when it equals ``l`` (the paper's L2 is the
    distance from the shell centre to a wheel's centre of gravity).
    """
    if not isinstance(data, Mapping):
        raise ConfigError(
            f"expected a mapping of robot parameters, got {type(data).__name__}",
            file=file,
            key=prefix,
        )
    check_keys(data, (*ROBOT_KEYS, "L2"), _REQUIRED_ROBOT_KEYS, file=file, prefix=prefix)
    kwargs = {k: v for k, v in data.items() if k != "L2"}
    try:
        params = RobotParams(**kwargs)
    except ConfigError as exc:
        raise exc.located(file=file, key_prefix=prefix) from None
    if "L2" in data:
        key = f"{prefix}.L2" if prefix else "L2"
        l2 = data["L2"]
        if isinstance(l2, bool) or not isinstance(l2, (int, float)):
            raise ConfigError(f"expected a number, got {l2!r}", file=file, key=key)
        if abs(float(l2) - params.l) > 1e-12 * max(1.0, params.l):
            raise ConfigError(
                f"L2 is the distance to the wheel's centre of gravity and must equal l "
                f"({params.l!r}); got {l2!r}",
                file=file,
                key=key,
            )
    return params


def load_robot(path: str | Path) -> RobotParams:
    """Read a robot file (keys as :class:`RobotParams` fields)."""
    data = read_yaml_mapping(path)
    return robot_from_mapping(data, file=str(path))


# ---------------------------------------------------------------------- planning problems
_PROBLEM_KEYS = (
    "name", "robot", "horizon", "discretisation", "reference", "cost", "limits",
    "initial", "final", "guess", "solver", "motor",
)  # fmt: skip
_SECTION_KEYS = {
    "horizon": ("duration", "min", "max", "guess"),
    "discretisation": ("scheme", "N", "degree", "mesh"),
    "cost": ("tracking", "effort", "work", "time", "copper_loss"),
    "limits": ("tau_max", "speed_max", "power_max", "tilt_max_deg"),
    "guess": ("kind", "file"),
    "solver": (
        "nlp_solver",
        "linear_solver",
        "max_iter",
        "tol",
        "compile",
        "warm_start_fixed_time",
    ),  # fmt: skip
}
_MOTOR_CATALOG_KEYS = ("catalog", "name", "gearhead", "ratio", "rotor_dynamics")
_MOTOR_INLINE_KEYS = (
    "name", "k_t", "R_m", "V", "I_max", "rotor_inertia", "ratio", "efficiency", "rotor_dynamics",
)  # fmt: skip
_SCURVE_KEYS = ("kind", "A1", "A2", "sigma", "omega", "phi")
_BOUNDARY_PRESETS = {
    "initial": ("reference_start", "zero", "rest"),
    "final": ("zero", "rest"),
}


def _relocate(exc: ConfigError, file: str, section: str) -> ConfigError:
    key = exc.key
    if not key:
        key = section
    elif not (key == section or key.startswith(section + ".")):
        key = f"{section}.{key}"
    return ConfigError(exc.reason, file=exc.file or file, key=key)


def _section(data: Mapping[str, Any], name: str, file: str) -> dict[str, Any]:
    sec = data.get(name) or {}
    if not isinstance(sec, Mapping):
        raise ConfigError(f"expected a mapping, got {type(sec).__name__}", file=file, key=name)
    if name in _SECTION_KEYS:
        check_keys(sec, _SECTION_KEYS[name], file=file, prefix=name)
    return dict(sec)


def _read_reference(sec: Mapping[str, Any], file: str, base: Path):
    from sphere_ocp.io import read_csv
    from sphere_ocp.ocp.problem import Reference
    from sphere_ocp.sim.reference import SCurve

    kind = sec.get("kind", "s_curve")
    if kind == "s_curve":
        check_keys(sec, _SCURVE_KEYS, file=file, prefix="reference")
        kw = {}
        for k in _SCURVE_KEYS[1:]:
            if k in sec:
                v = sec[k]
                try:
                    kw[k] = float(v)
                except (TypeError, ValueError):
                    raise ConfigError(
                        f"expected a number, got {v!r}", file=file, key=f"reference.{k}"
                    ) from None
        return Reference(kind="s_curve", s_curve=SCurve(**kw))
    if kind == "csv":
        check_keys(sec, ("kind", "file"), ("file",), file=file, prefix="reference")
        path = Path(str(sec["file"]))
        path = path if path.is_absolute() else base / path
        if not path.is_file():
            raise ConfigError(f"reference file {path} not found", file=file, key="reference.file")
        try:
            cols = read_csv(path)
        except (ValueError, OSError) as exc:
            raise ConfigError(
                f"reference file {path} is not a CSV of numbers with a 'name [unit]' header "
                f"({exc})",
                file=file,
                key="reference.file",
            ) from None
        missing = [c for c in ("t", "x", "y") if c not in cols]
        if missing:
            raise ConfigError(
                f"reference file {path} lacks the columns {missing} (needs t, x, y; q4 optional)",
                file=file,
                key="reference.file",
            )
        q4 = cols.get("q4", 0.0 * cols["t"])
        try:
            return Reference(
                kind="table", t=tuple(cols["t"]), x=tuple(cols["x"]), y=tuple(cols["y"]),
                q4=tuple(q4), source=str(path),
            )  # fmt: skip
        except ConfigError as exc:
            raise ConfigError(
                f"reference file {path}: {exc.reason}", file=file, key="reference.file"
            ) from None
    raise ConfigError(f"expected kind 's_curve' or 'csv', got {kind!r}", file=file,
                      key="reference.kind")  # fmt: skip


def _read_motor(sec: Any, file: str, base: Path):
    """The ``motor`` section: a catalog entry (catalog, name, gearhead, ratio) or the
    numbers inline (k_t, R_m, V, I_max, rotor_inertia, ratio, efficiency)."""
    from sphere_ocp.ocp.problem import MotorSpec

    if sec is None:
        return None
    if not isinstance(sec, Mapping):
        raise ConfigError(f"expected a mapping, got {type(sec).__name__}", file=file, key="motor")
    rd = sec.get("rotor_dynamics", True)
    if not isinstance(rd, bool):
        raise ConfigError(f"expected true or false, got {rd!r}", file=file,
                          key="motor.rotor_dynamics")  # fmt: skip
    if "catalog" in sec:
        from sphere_ocp.analysis.motors import load_catalog

        check_keys(sec, _MOTOR_CATALOG_KEYS, ("catalog", "name", "gearhead", "ratio"),
                   file=file, prefix="motor")  # fmt: skip
        cpath = Path(str(sec["catalog"]))
        cpath = cpath if cpath.is_absolute() else base / cpath
        if not cpath.is_file():
            raise ConfigError(f"catalog file {cpath} not found", file=file, key="motor.catalog")
        try:
            cat = load_catalog(cpath)
        except ConfigError as exc:
            raise ConfigError(f"bad catalog: {exc}", file=file, key="motor.catalog") from None
        motors = {m.name: m for m in cat.motors}
        gears = {g.name: g for g in cat.gearheads}
        name, gname = sec["name"], sec["gearhead"]
        if name not in motors:
            raise ConfigError(f"unknown motor {name!r}; allowed: {', '.join(motors)}",
                              file=file, key="motor.name")  # fmt: skip
        if gname not in gears:
            raise ConfigError(f"unknown gearhead {gname!r}; allowed: {', '.join(gears)}",
                              file=file, key="motor.gearhead")  # fmt: skip
        m, g = motors[name], gears[gname]
        ratio = sec["ratio"]
        ok = [G for G in g.ratios if not isinstance(ratio, bool) and isinstance(ratio, (int, float))
              and abs(G - float(ratio)) <= 1e-9 * G]  # fmt: skip
        if not ok:
            allowed = ", ".join(f"{G:g}" for G in g.ratios)
            raise ConfigError(f"{ratio!r} is not a ratio of {gname}; allowed: {allowed}",
                              file=file, key="motor.ratio")  # fmt: skip
        kw = {"name": m.name, "k_t": m.k_t, "R_m": m.R_m, "V": m.V, "I_max": m.I_max,
              "rotor_inertia": m.rotor_inertia, "ratio": ok[0], "efficiency": g.efficiency,
              "gearhead": g.name, "catalog": str(cpath)}  # fmt: skip
    else:
        required = ("k_t", "R_m", "V", "I_max", "rotor_inertia", "ratio", "efficiency")
        check_keys(sec, _MOTOR_INLINE_KEYS, required, file=file, prefix="motor")
        kw = {k: sec[k] for k in required}
        kw["name"] = str(sec.get("name", "inline"))
    try:
        return MotorSpec(rotor_dynamics=rd, **kw)
    except ConfigError as exc:
        raise _relocate(exc, file, "motor") from None


def _read_boundary(sec: Any, where: str, file: str, robot, reference):
    from sphere_ocp.ocp.problem import StateConstraint, spec_initial_state
    from sphere_ocp.sim.forward import STATE_NAMES

    if sec is None:
        return ()
    if not isinstance(sec, Mapping):
        raise ConfigError(f"expected a mapping, got {type(sec).__name__}", file=file, key=where)
    check_keys(sec, ("preset", *STATE_NAMES), file=file, prefix=where)
    values: dict[str, tuple[float, float]] = {}
    preset = sec.get("preset")
    if preset is not None:
        if preset not in _BOUNDARY_PRESETS[where]:
            raise ConfigError(
                f"expected one of {', '.join(_BOUNDARY_PRESETS[where])}, got {preset!r}",
                file=file,
                key=f"{where}.preset",
            )
        if preset == "reference_start":
            if reference is None:
                raise ConfigError("needs a reference", file=file, key=f"{where}.preset")
            from sphere_ocp.model import SphereRobot

            X0 = spec_initial_state(SphereRobot(robot), reference)
            values = {n: (float(v), float(v)) for n, v in zip(STATE_NAMES, X0, strict=True)}
        elif preset == "zero":
            values = {n: (0.0, 0.0) for n in STATE_NAMES}
            values["quat_w"] = (1.0, 1.0)
        else:  # rest: every speed zero and the platform upright
            values = {n: (0.0, 0.0) for n in ("q2", "q3", *STATE_NAMES[12:])}
    for name in STATE_NAMES:
        if name not in sec:
            continue
        v = sec[name]
        key = f"{where}.{name}"
        try:
            if isinstance(v, (list, tuple)):
                if len(v) != 2:
                    raise ValueError
                lo = -float("inf") if v[0] is None else float(v[0])
                hi = float("inf") if v[1] is None else float(v[1])
            elif v is None:
                values.pop(name, None)
                continue
            else:
                if isinstance(v, bool):
                    raise ValueError
                lo = hi = float(v)
        except (TypeError, ValueError):
            raise ConfigError(
                f"expected a number or [lower, upper] (null for no bound), got {v!r}",
                file=file,
                key=key,
            ) from None
        values[name] = (lo, hi)
    out = []
    for name, (lo, hi) in values.items():
        try:
            out.append(StateConstraint(name, lo, hi))
        except ConfigError as exc:
            raise ConfigError(exc.reason, file=file, key=f"{where}.{name}") from None
    return tuple(out)


def problem_from_mapping(
    data: Mapping[str, Any],
    *,
    file: str | None = None,
    robot: RobotParams | None = None,
):
    """Build an :class:`~sphere_ocp.ocp.problem.OcpProblem` from a mapping.

    Parameters
    ----------
    data : mapping
        The problem file's content (keys: see ``problems/*.yaml``).
    file : str, optional
        Its path: errors name it, and relative paths (``robot``, ``reference.file``,
        ``guess.file``, ``motor.catalog``) are relative to its folder.
    robot : RobotParams, optional
        Overrides the problem's ``robot`` entry (the CLI's ``--robot``).
    """
    from sphere_ocp.ocp import problem as P

    fname = file or "<problem>"
    base = Path(file).parent if file else Path.cwd()
    check_keys(data, _PROBLEM_KEYS, file=fname)
    if robot is None:
        rob = data.get("robot")
        if rob is None:
            robot = RobotParams.paper()
        elif isinstance(rob, str):
            rpath = Path(rob) if Path(rob).is_absolute() else base / rob
            if not rpath.is_file():
                raise ConfigError(f"robot file {rpath} not found", file=fname, key="robot")
            robot = load_robot(rpath)
        else:
            robot = robot_from_mapping(rob, file=fname, prefix="robot")
    secs = {k: _section(data, k, fname) for k in _SECTION_KEYS}
    try:
        ref_sec = data.get("reference")
        if ref_sec is not None and not isinstance(ref_sec, Mapping):
            raise ConfigError("expected a mapping", key="reference")
        reference = None if ref_sec is None else _read_reference(ref_sec, fname, base)
    except ConfigError as exc:
        raise _relocate(exc, fname, "reference") from None

    def build(section, fn, **kw):
        try:
            return fn(**kw)
        except ConfigError as exc:
            raise _relocate(exc, fname, section) from None
        except TypeError as exc:
            raise ConfigError(str(exc), file=fname, key=section) from None

    h = secs["horizon"]
    if h:
        horizon = build(
            "horizon", P.Horizon, duration=h.get("duration"), t_min=h.get("min"),
            t_max=h.get("max"), guess=h.get("guess"),
        )  # fmt: skip
    else:
        horizon = P.Horizon()
    d = secs["discretisation"]
    mesh = d.get("mesh")
    disc = build(
        "discretisation",
        P.Discretisation,
        scheme=d.get("scheme", "radau"),
        N=d.get("N", 100),
        degree=d.get("degree", 3),
        mesh=None if mesh is None else tuple(mesh),
    )
    limits = build("limits", P.Limits, **secs["limits"])
    cost = build("cost", P.CostWeights, **secs["cost"])
    g = dict(secs["guess"])
    if g.get("file"):
        gp = Path(str(g["file"]))
        g["file"] = str(gp if gp.is_absolute() else base / gp)
    guess = build("guess", P.Guess, **g)
    solver = build("solver", P.SolverOptions, **secs["solver"])
    motor = _read_motor(data.get("motor"), fname, base)
    initial = _read_boundary(data.get("initial"), "initial", fname, robot, reference)
    final = _read_boundary(data.get("final"), "final", fname, robot, reference)
    try:
        return P.OcpProblem(
            name=str(data.get("name", Path(fname).stem)), robot=robot, horizon=horizon,
            discretisation=disc, limits=limits, cost=cost, reference=reference,
            initial=initial, final=final, guess=guess, solver=solver, motor=motor,
        )  # fmt: skip
    except ConfigError as exc:
        raise ConfigError(exc.reason, file=fname, key=exc.key) from None


def load_problem(path: str | Path, *, robot: RobotParams | None = None):
    """Read a planning problem file (see :func:`problem_from_mapping`)."""
    data = read_yaml_mapping(path)
    return problem_from_mapping(data, file=str(path), robot=robot)


_SWEEP_KEYS = ("name", "problem", "motors", "axes", "discretisation")
_SWEEP_DISC_KEYS = ("N", "degree", "scheme")


def _axis_values(spec: Any, file: str, key: str) -> tuple[float, ...]:
    """A list of numbers, or ``{from, to, num}`` (inclusive, evenly spaced)."""
    import numpy as np

    if isinstance(spec, Mapping):
        check_keys(spec, ("from", "to", "num"), ("from", "to", "num"), file=file, prefix=key)
        num = spec["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise ConfigError(f"expected a positive integer, got {num!r}", file=file,
                              key=f"{key}.num")  # fmt: skip
        for k in ("from", "to"):
            if isinstance(spec[k], bool) or not isinstance(spec[k], (int, float)):
                raise ConfigError(f"expected a number, got {spec[k]!r}", file=file,
                                  key=f"{key}.{k}")  # fmt: skip
        return tuple(float(f"{v:.12g}") for v in np.linspace(spec["from"], spec["to"], num))
    if not isinstance(spec, list) or not spec:
        raise ConfigError("expected a list of numbers or {from, to, num}", file=file, key=key)
    for i, v in enumerate(spec):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"expected a number, got {v!r}", file=file, key=f"{key}[{i}]")
    return tuple(float(v) for v in spec)


def load_sweep(path: str | Path):
    """Read a sweep file into a :class:`~sphere_ocp.sweep.spec.SweepSpec`.

    Keys: ``name``, ``problem`` (the base problem file, relative to this file),
    ``motors`` (optional catalog), ``axes`` (a list of ``{name, values}``; the first
    is the warm-start chain direction) and ``discretisation`` (``N``, ``degree``,
    ``scheme`` overrides for every point).
    """
    from sphere_ocp.sweep.spec import Axis, SweepSpec

    path = Path(path)
    fname = str(path)
    data = read_yaml_mapping(path)
    check_keys(data, _SWEEP_KEYS, ("problem", "axes"), file=fname)
    base = path.parent

    def rel(key: str) -> Path:
        val = data[key]
        if not isinstance(val, str):
            raise ConfigError(f"expected a file name, got {val!r}", file=fname, key=key)
        p = Path(val) if Path(val).is_absolute() else base / val
        if not p.is_file():
            raise ConfigError(f"file {p} not found", file=fname, key=key)
        return p

    problem_file = rel("problem")
    motors_file = rel("motors") if data.get("motors") is not None else None
    axes_data = data["axes"]
    if not isinstance(axes_data, list) or not axes_data:
        raise ConfigError("expected a non-empty list of axes", file=fname, key="axes")
    axes = []
    for i, ax in enumerate(axes_data):
        key = f"axes[{i}]"
        if not isinstance(ax, Mapping):
            raise ConfigError("expected a mapping {name, values}", file=fname, key=key)
        check_keys(ax, ("name", "values"), ("name", "values"), file=fname, prefix=key)
        values = _axis_values(ax["values"], fname, f"{key}.values")
        try:
            axes.append(Axis(str(ax["name"]), values))
        except ConfigError as exc:
            raise exc.located(file=fname, key_prefix=key) from None
    disc = data.get("discretisation") or {}
    if not isinstance(disc, Mapping):
        raise ConfigError("expected a mapping", file=fname, key="discretisation")
    check_keys(disc, _SWEEP_DISC_KEYS, file=fname, prefix="discretisation")
    try:
        return SweepSpec(
            name=str(data.get("name", path.stem)),
            problem_file=problem_file,
            axes=tuple(axes),
            motors_file=motors_file,
            overrides=tuple(disc.items()),
            source=fname,
        )
    except ConfigError as exc:
        raise exc.located(file=fname) from None
