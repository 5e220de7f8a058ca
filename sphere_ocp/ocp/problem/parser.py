"""The planning problem's file: a YAML mapping becomes the validated sections of an
:class:`~sphere_ocp.ocp.problem.ocp_problem.OcpProblem`.

Every error is a :class:`~sphere_ocp.errors.ConfigError` naming the file, the
(dotted) key and what was expected. The keys are those of ``problems/*.yaml``:
``name``, ``robot`` (a file, or the parameters inline), ``horizon``,
``discretisation``, ``reference``, ``cost``, ``limits``, ``initial``, ``final``,
``guess``, ``solver``, ``motor`` (a catalog entry, or the numbers inline) and
``heading`` (model-spec, "Heading"), ``obstacles`` (a list of ``x``, ``y``,
``radius`` and an optional ``margin``), ``obstacle_margin`` (the default margin) and
``via`` (a list of ``x``, ``y``, ``tolerance`` and an optional ``time``).
Relative paths are relative to the problem file's folder.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from sphere_ocp.errors import ConfigError, shown
from sphere_ocp.io import read_csv
from sphere_ocp.model import SphereRobot
from sphere_ocp.model.catalog import load_catalog
from sphere_ocp.model.params import RobotParams, load_robot, robot_from_mapping
from sphere_ocp.ocp.guess.obstacles import Obstacle, ViaPoint
from sphere_ocp.ocp.problem.reference import (
    TABLE_EXTENDS,
    Heading,
    Reference,
    spec_initial_state,
)
from sphere_ocp.ocp.problem.sections import (
    KEY_ALIASES,
    CostWeights,
    Discretisation,
    Guess,
    Horizon,
    Limits,
    MotorSpec,
    SolverOptions,
    StateConstraint,
)
from sphere_ocp.sim.paths import WAYPOINT_KIND, Timing, WaypointPath
from sphere_ocp.sim.paths import Path as Path_
from sphere_ocp.sim.reference import SCurve
from sphere_ocp.state import SPEEDS, STATE_NAMES
from sphere_ocp.values import boolean, number
from sphere_ocp.yaml_io import check_keys, relative_path, relocate, section

PROBLEM_KEYS: tuple[str, ...] = (
    "name", "robot", "horizon", "discretisation", "reference", "cost", "limits",
    "initial", "final", "guess", "solver", "motor", "heading",
    "obstacles", "obstacle_margin",
    "via",
)  # fmt: skip
"""The top-level keys (sections) of a problem file, in order."""
_PROBLEM_KEYS = PROBLEM_KEYS
#: The dataclass of each section; its fields are the section's keys, in order.
_SECTION_CLASSES: dict[str, type] = {
    "horizon": Horizon, "discretisation": Discretisation, "cost": CostWeights,
    "limits": Limits, "guess": Guess, "heading": Heading, "solver": SolverOptions,
}  # fmt: skip


def _file_keys(section: str, cls: type) -> tuple[str, ...]:
    """The keys of a section in the problem file: its dataclass's fields, aliased."""
    alias = KEY_ALIASES.get(section, {})
    return tuple(alias.get(f.name, f.name) for f in dataclasses.fields(cls))


_SECTION_KEYS = {name: _file_keys(name, cls) for name, cls in _SECTION_CLASSES.items()}
#: The keys of each section that hold a boolean: true or false, nothing else (not yes/on).
_BOOLEAN_KEYS = {
    name: tuple(f.name for f in dataclasses.fields(cls) if f.type in ("bool", bool))
    for name, cls in _SECTION_CLASSES.items()
}
_EMPTY_PROBLEM = (
    "the problem has no sections (the file is empty or only comments); a problem needs "
    "at least a reference or a final state, and a cost: e.g. 'reference: {kind: s_curve}' "
    "and 'cost: {tracking: 1000}' (docs/problem-files.md)"
)
_MOTOR_CATALOG_KEYS = ("catalog", "name", "gearhead", "ratio", "rotor_dynamics")
_MOTOR_INLINE_KEYS = (
    "name", "k_t", "R_m", "V", "I_max", "rotor_inertia", "ratio", "efficiency", "rotor_dynamics",
)  # fmt: skip
_SCURVE_KEYS = ("kind", "A1", "A2", "sigma", "omega", "phi")
_TIMING_KEYS = ("speed", "ramp_s", "start", "stop")
_PLACE_KEYS = ("heading_deg", "x0", "y0")
#: The keys of each built-in path (besides ``kind``, the timing and the placement), and
#: the :class:`~sphere_ocp.sim.paths.Path` field each one sets.
_PATH_KEYS: dict[str, dict[str, str]] = {
    "line": {},
    "circle": {"radius": "radius", "direction": "direction"},
    "figure_eight": {"size": "radius"},
    "lane_change": {"offset": "offset", "transition": "transition", "at": "at"},
}
_WAYPOINT_KEYS = ("kind", "points", "speed")
_POINT_KEYS = ("x", "y", "t", "speed")
#: Heading columns a reference CSV may carry (one at most).
_HEADING_COLUMNS = ("w2z", "q1", "q4")
_BOUNDARY_PRESETS = {
    "initial": ("reference_start", "zero", "rest"),
    "final": ("zero", "rest"),
}

T = TypeVar("T")

_OBSTACLE_KEYS = ("x", "y", "radius", "margin")
_VIA_KEYS = ("x", "y", "tolerance", "time")


def _read_list(
    data: Mapping[str, Any],
    name: str,
    file: str,
    keys: tuple[str, ...],
    required: tuple[str, ...],
    cls: Callable[..., T],
) -> tuple[T, ...]:
    """A list of mappings (``obstacles``, ``via``), each one built by ``cls``."""
    items = data.get(name)
    if items is None:
        return ()
    if not isinstance(items, list):
        raise ConfigError(f"expected a list, got {type(items).__name__}", file=file, key=name)
    out = []
    for i, item in enumerate(items):
        where = f"{name}[{i}]"
        if not isinstance(item, Mapping):
            raise ConfigError(f"expected a mapping of {', '.join(keys)}, got {item!r}",
                              file=file, key=where)  # fmt: skip
        check_keys(item, keys, required, file=file, prefix=where)
        try:
            out.append(cls(**{k: item[k] for k in keys if k in item}))
        except ConfigError as exc:
            raise relocate(exc, file, where) from None
    return tuple(out)


def _number(sec: Mapping[str, Any], key: str, file: str, prefix: str = "reference") -> float:
    try:
        return number(sec[key], f"{prefix}.{key}")
    except ConfigError as exc:
        raise ConfigError(exc.reason, file=file, key=exc.key) from None


def _read_path(sec: Mapping[str, Any], file: str, duration: float | None) -> Reference:
    """A built-in path: its kind's sizes, the timing law and the placement."""
    kind = sec["kind"]
    own = _PATH_KEYS[kind]
    check_keys(sec, ("kind", *_TIMING_KEYS, *_PLACE_KEYS, *own), ("speed",), file=file,
               prefix="reference")  # fmt: skip
    if duration is None:
        raise ConfigError(f"a {kind} reference needs a fixed horizon (horizon.duration)",
                          file=file, key="horizon.duration")  # fmt: skip
    timing_kw: dict[str, Any] = {}
    for k in _TIMING_KEYS:
        if k in sec:
            timing_kw[k] = str(sec[k]) if k in ("start", "stop") else _number(sec, k, file)
    path_kw: dict[str, Any] = {}
    for k in _PLACE_KEYS:
        if k in sec:
            path_kw[k] = _number(sec, k, file)
    for k, field_name in own.items():
        if k in sec:
            path_kw[field_name] = str(sec[k]) if k == "direction" else _number(sec, k, file)
    try:
        path = Path_(kind, Timing(duration=duration, **timing_kw), **path_kw)
    except ConfigError as exc:
        name = {v: k for k, v in own.items()}.get(exc.key or "", exc.key)
        raise ConfigError(exc.reason, file=file, key=f"reference.{name}") from None
    return Reference(kind="path", path=path)


def _read_waypoints(sec: Mapping[str, Any], file: str) -> Reference:
    """Waypoints: ``points``, a list of ``{x, y}`` with an optional ``t`` [s] or
    ``speed`` [m/s] each (or ``[x, y]`` pairs), and ``speed``, the speed at the
    interior points that give none; the ends are at rest unless they give a speed.
    Either every point gives ``t`` (the first 0), or none does."""
    check_keys(sec, _WAYPOINT_KEYS, ("points",), file=file, prefix="reference")
    pts = sec["points"]
    if not isinstance(pts, list) or len(pts) < 2:
        raise ConfigError("expected a list of two or more points {x, y[, t | speed]}",
                          file=file, key="reference.points")  # fmt: skip
    xs, ys, ts, vs = [], [], [], []
    for i, p in enumerate(pts):
        where = f"reference.points[{i}]"
        if isinstance(p, list) and len(p) == 2:
            p = {"x": p[0], "y": p[1]}
        if not isinstance(p, Mapping):
            raise ConfigError(f"expected {{x, y}} or [x, y], got {p!r}", file=file, key=where)
        check_keys(p, _POINT_KEYS, ("x", "y"), file=file, prefix=where)
        if "t" in p and "speed" in p:
            raise ConfigError("give a time or a speed, not both", file=file, key=where)
        num = {k: _number(p, k, file, prefix=where) for k in _POINT_KEYS if k in p}
        xs.append(num["x"])
        ys.append(num["y"])
        ts.append(num.get("t"))
        vs.append(num.get("speed"))
    timed = [t is not None for t in ts]
    if any(timed):
        if not all(timed):
            i = timed.index(False)
            raise ConfigError("a time at every point, or at none", file=file,
                              key=f"reference.points[{i}].t")  # fmt: skip
        if "speed" in sec or any(v is not None for v in vs):
            raise ConfigError("the points' times set the speeds: give times or speeds",
                              file=file, key="reference.speed")  # fmt: skip
    cruise = _number(sec, "speed", file) if "speed" in sec else None
    n = len(xs)
    speeds: list[float] = []
    if not any(timed):
        for i, v in enumerate(vs):
            if v is None:
                if 0 < i < n - 1 and cruise is None:
                    raise ConfigError("give reference.speed, or a speed or time at each point",
                                      file=file, key=f"reference.points[{i}]")  # fmt: skip
                v = cruise if 0 < i < n - 1 else 0.0
            speeds.append(float(v))  # type: ignore[arg-type]
    try:
        path = WaypointPath(x=tuple(xs), y=tuple(ys), speeds=tuple(speeds),
                            times=tuple(float(t) for t in ts) if any(timed) else ())  # type: ignore[arg-type]  # fmt: skip
    except ConfigError as exc:
        raise ConfigError(exc.reason, file=file, key=f"reference.{exc.key}") from None
    return Reference(kind="path", path=path)


def _waypoint_horizon(h: Mapping[str, Any], horizon: Horizon, path: WaypointPath,
                      file: str) -> Horizon:  # fmt: skip
    """The horizon of a waypoint reference: the waypoints' duration. A
    ``horizon.duration`` must agree with it (to 1e-9 s)."""
    T = path.duration
    if "duration" in h:
        if abs(float(horizon.initial) - T) > 1e-9:
            raise ConfigError(
                f"{horizon.initial:g} s contradicts the {T:.6g} s the waypoints "
                "(reference.points) take; drop horizon.duration or make the points agree",
                file=file, key="horizon.duration",
            )  # fmt: skip
        return horizon
    if h.get("min") is not None or h.get("max") is not None:
        raise ConfigError("a waypoint reference sets the horizon; drop horizon.min and max",
                          file=file, key="horizon")  # fmt: skip
    return Horizon(duration=T)


def _read_table(sec: Mapping[str, Any], file: str, base: Path) -> Reference:
    """A CSV reference: columns t, x, y and at most one heading column (w2z, q1, q4)."""
    check_keys(sec, ("kind", "file", "extend"), ("file",), file=file, prefix="reference")
    extend = sec.get("extend", "none")
    if extend not in TABLE_EXTENDS:
        raise ConfigError(f"expected one of {', '.join(TABLE_EXTENDS)}, got {shown(extend)}",
                          file=file, key="reference.extend")  # fmt: skip
    path = relative_path(sec["file"], base)
    if not path.is_file():
        raise ConfigError(f"reference file {path} not found", file=file, key="reference.file")
    try:
        cols = read_csv(path, allow_nonfinite=True)  # the columns used are checked below
    except (ValueError, OSError) as exc:
        raise ConfigError(
            f"reference file {path} is not a CSV of numbers with a 'name [unit]' header ({exc})",
            file=file,
            key="reference.file",
        ) from None
    missing = [c for c in ("t", "x", "y") if c not in cols]
    if missing:
        raise ConfigError(
            f"reference file {path} lacks the columns {missing} (needs t, x, y; one of "
            f"{', '.join(_HEADING_COLUMNS)} optional)",
            file=file,
            key="reference.file",
        )
    heading = [c for c in _HEADING_COLUMNS if c in cols]
    if len(heading) > 1:
        raise ConfigError(
            f"reference file {path} has the heading columns {heading}; give one at most",
            file=file,
            key="reference.file",
        )
    hcol = heading[0] if heading else ""
    for name in ("t", "x", "y", *heading):
        bad = ~np.isfinite(cols[name])
        if np.any(bad):
            row = int(np.argmax(bad))
            raise ConfigError(
                f"reference file {path}: row {row + 1} (line {row + 2}), column '{name}': "
                f"expected a finite number, got {float(cols[name][row])!r}",
                file=file,
                key="reference.file",
            )
    try:
        return Reference(
            kind="table", t=tuple(cols["t"]), x=tuple(cols["x"]), y=tuple(cols["y"]),
            heading=tuple(cols[hcol]) if hcol else (), heading_column=hcol, source=str(path),
            extend=extend,
        )  # fmt: skip
    except ConfigError as exc:
        raise ConfigError(
            f"reference file {path}: {exc.reason}", file=file, key="reference.file"
        ) from None


def _read_reference(
    sec: Mapping[str, Any], file: str, base: Path, duration: float | None = None
) -> Reference:
    """The ``reference`` section: the S-curve's parameters, a CSV table (t, x, y and
    a heading column), a built-in path (line, circle, figure_eight, lane_change)
    over the fixed horizon ``duration``, or waypoints (which set the horizon)."""
    kind = sec.get("kind", "s_curve")
    if kind == "s_curve":
        check_keys(sec, _SCURVE_KEYS, file=file, prefix="reference")
        kw = {k: _number(sec, k, file) for k in _SCURVE_KEYS[1:] if k in sec}
        return Reference(kind="s_curve", s_curve=SCurve(**kw))
    if kind == "csv":
        return _read_table(sec, file, base)
    if kind in _PATH_KEYS:
        return _read_path(sec, file, duration)
    if kind == WAYPOINT_KIND:
        return _read_waypoints(sec, file)
    kinds = ", ".join(("s_curve", "csv", *_PATH_KEYS, WAYPOINT_KIND))
    raise ConfigError(f"expected a kind of {kinds}, got {kind!r}", file=file,
                      key="reference.kind")  # fmt: skip


def _catalog_motor(sec: Mapping[str, Any], file: str, base: Path) -> dict[str, Any]:
    """The MotorSpec fields of a catalog entry (catalog, name, gearhead, ratio)."""
    check_keys(sec, _MOTOR_CATALOG_KEYS, ("catalog", "name", "gearhead", "ratio"),
               file=file, prefix="motor")  # fmt: skip
    cpath = relative_path(sec["catalog"], base)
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
    return {"name": m.name, "k_t": m.k_t, "R_m": m.R_m, "V": m.V, "I_max": m.I_max,
            "rotor_inertia": m.rotor_inertia, "ratio": ok[0], "efficiency": g.efficiency,
            "gearhead": g.name, "catalog": str(cpath)}  # fmt: skip


def _read_motor(sec: Any, file: str, base: Path) -> MotorSpec | None:
    """The ``motor`` section: a catalog entry (catalog, name, gearhead, ratio) or the
    numbers inline (k_t, R_m, V, I_max, rotor_inertia, ratio, efficiency)."""
    if sec is None:
        return None
    if not isinstance(sec, Mapping):
        raise ConfigError(f"expected a mapping, got {type(sec).__name__}", file=file, key="motor")
    rd = sec.get("rotor_dynamics", True)
    if not isinstance(rd, bool):
        raise ConfigError(f"expected true or false, got {rd!r}", file=file,
                          key="motor.rotor_dynamics")  # fmt: skip
    if "catalog" in sec:
        kw = _catalog_motor(sec, file, base)
    else:
        required = ("k_t", "R_m", "V", "I_max", "rotor_inertia", "ratio", "efficiency")
        check_keys(sec, _MOTOR_INLINE_KEYS, required, file=file, prefix="motor")
        kw = {k: sec[k] for k in required}
        kw["name"] = str(sec.get("name", "inline"))
    try:
        return MotorSpec.from_numbers(rotor_dynamics=rd, **kw)
    except ConfigError as exc:
        raise relocate(exc, file, "motor") from None


def _finite(v: Any) -> float:
    """A finite number (NaN and inf are refused: null is how a bound is left open)."""
    if isinstance(v, bool):
        raise ValueError
    out = float(v)
    if not math.isfinite(out):
        raise ValueError
    return out


def _bound(v: Any) -> tuple[float, float] | None:
    """A boundary value: a number, [lower, upper] (null for no bound), or None (free)."""
    if isinstance(v, (list, tuple)):
        if len(v) != 2:
            raise ValueError
        lo = -float("inf") if v[0] is None else _finite(v[0])
        hi = float("inf") if v[1] is None else _finite(v[1])
        return lo, hi
    if v is None:
        return None
    return _finite(v), _finite(v)


def _read_boundary(
    sec: Any, where: str, file: str, robot: RobotParams, reference: Reference | None
) -> tuple[StateConstraint, ...]:
    """The ``initial`` or ``final`` section: a preset, then states by name."""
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
            X0 = spec_initial_state(SphereRobot(robot), reference)
            values = {n: (float(v), float(v)) for n, v in zip(STATE_NAMES, X0, strict=True)}
        elif preset == "zero":
            values = {n: (0.0, 0.0) for n in STATE_NAMES}
            values["quat_w"] = (1.0, 1.0)
        else:  # rest: every speed zero and the platform upright
            values = {n: (0.0, 0.0) for n in ("q2", "q3", *STATE_NAMES[SPEEDS])}
    for name in STATE_NAMES:
        if name not in sec:
            continue
        v = sec[name]
        try:
            bound = _bound(v)
        except (TypeError, ValueError):
            raise ConfigError(
                f"expected a finite number or [lower, upper] (null for no bound), got {v!r}",
                file=file,
                key=f"{where}.{name}",
            ) from None
        if bound is None:
            values.pop(name, None)
        else:
            values[name] = bound
    out = []
    for name, (lo, hi) in values.items():
        try:
            out.append(StateConstraint(name, lo, hi))
        except ConfigError as exc:
            raise ConfigError(exc.reason, file=file, key=f"{where}.{name}") from None
    return tuple(out)


def _read_robot(data: Mapping[str, Any], file: str, base: Path) -> RobotParams:
    """The ``robot`` entry: absent (the paper's), a file name, or the parameters."""
    rob = data.get("robot")
    if rob is None:
        return RobotParams.paper()
    if isinstance(rob, str):
        rpath = relative_path(rob, base)
        if not rpath.is_file():
            raise ConfigError(f"robot file {rpath} not found", file=file, key="robot")
        return load_robot(rpath)
    return robot_from_mapping(rob, file=file, prefix="robot")


def parse_sections(
    data: Mapping[str, Any],
    *,
    file: str | None = None,
    robot: RobotParams | None = None,
) -> dict[str, Any]:
    """The sections of a problem file's mapping, each parsed and validated: the keyword
    arguments of :class:`~sphere_ocp.ocp.problem.ocp_problem.OcpProblem`, which checks
    them together (:func:`~sphere_ocp.ocp.problem.ocp_problem.problem_from_mapping`).

    Parameters
    ----------
    data : mapping
        The problem file's content (keys: see ``problems/*.yaml``).
    file : str, optional
        Its path: errors name it, and relative paths (``robot``, ``reference.file``,
        ``guess.file``, ``motor.catalog``) are relative to its folder.
    robot : RobotParams, optional
        Overrides the problem's ``robot`` entry (the CLI's ``--robot``).

    Raises
    ------
    ConfigError
        Naming the file, the dotted key and what was expected.
    """
    fname = file or "<problem>"
    base = Path(file).parent if file else Path.cwd()
    if not data:
        raise ConfigError(_EMPTY_PROBLEM, file=fname)
    check_keys(data, _PROBLEM_KEYS, file=fname)
    if robot is None:
        robot = _read_robot(data, fname, base)
    secs = {k: section(data, k, fname, allowed) for k, allowed in _SECTION_KEYS.items()}
    for name, keys in _BOOLEAN_KEYS.items():
        for key in keys:
            if key in secs[name]:
                try:
                    boolean(secs[name][key], f"{name}.{key}")
                except ConfigError as exc:
                    raise ConfigError(exc.reason, file=fname, key=exc.key) from None

    def build(name: str, fn: Callable[..., T], **kw: Any) -> T:
        try:
            return fn(**kw)
        except ConfigError as exc:
            raise relocate(exc, fname, name) from None
        except (TypeError, ValueError, OverflowError) as exc:
            # e.g. int(nan) of a solver.max_iter of .nan
            raise ConfigError(str(exc), file=fname, key=name) from None

    h = secs["horizon"]
    if h:
        horizon = build(
            "horizon", Horizon, duration=h.get("duration"), t_min=h.get("min"),
            t_max=h.get("max"), guess=h.get("guess"),
        )  # fmt: skip
    else:
        horizon = Horizon()
    try:
        ref_sec = data.get("reference")
        if ref_sec is not None and not isinstance(ref_sec, Mapping):
            raise ConfigError("expected a mapping", key="reference")
        reference = (
            None if ref_sec is None
            else _read_reference(ref_sec, fname, base, horizon.duration)
        )  # fmt: skip
    except ConfigError as exc:
        if exc.key and exc.key.startswith("horizon"):
            raise
        raise relocate(exc, fname, "reference") from None
    if reference is not None and isinstance(reference.path, WaypointPath):
        horizon = _waypoint_horizon(h, horizon, reference.path, fname)
    end = horizon.duration if horizon.duration is not None else horizon.t_max
    if reference is not None and end is not None:
        try:
            reference.check_covers(end)
        except ConfigError as exc:
            raise ConfigError(f"reference file {reference.source}: {exc.reason}", file=fname,
                              key="reference.file") from None  # fmt: skip
    d = secs["discretisation"]
    mesh = d.get("mesh")
    if "max_rounds" in d and d.get("tolerance") is None and d.get("refine") is False:
        raise ConfigError("max_rounds bounds the mesh refinement: give a tolerance with it, "
                          "or leave refine on", file=file,
                          key="discretisation.max_rounds")  # fmt: skip
    disc = build(
        "discretisation",
        Discretisation,
        scheme=d.get("scheme", "radau"),
        N=d.get("N", 100),
        degree=d.get("degree", 3),
        mesh=None if mesh is None else tuple(mesh),
        tolerance=d.get("tolerance"),
        max_rounds=d.get("max_rounds", 5),
        refine=d.get("refine", True),
    )
    limits = build("limits", Limits, **secs["limits"])
    cost = build("cost", CostWeights, **secs["cost"])
    g = dict(secs["guess"])
    if g.get("file"):
        g["file"] = str(relative_path(g["file"], base))
    guess = build("guess", Guess, **g)
    solver = build("solver", SolverOptions, **secs["solver"])
    heading = build("heading", Heading, **secs["heading"]) if data.get("heading") else None
    motor = _read_motor(data.get("motor"), fname, base)
    initial = _read_boundary(data.get("initial"), "initial", fname, robot, reference)
    final = _read_boundary(data.get("final"), "final", fname, robot, reference)
    obstacles = _read_list(data, "obstacles", fname, _OBSTACLE_KEYS, ("x", "y", "radius"),
                           Obstacle)  # fmt: skip
    via = _read_list(data, "via", fname, _VIA_KEYS, ("x", "y"), ViaPoint)
    extra: dict[str, Any] = {}
    if "obstacle_margin" in data:
        extra["obstacle_margin"] = data["obstacle_margin"]
    return dict(
        name=str(data.get("name", Path(fname).stem)), robot=robot, horizon=horizon,
        discretisation=disc, limits=limits, cost=cost, reference=reference,
        initial=initial, final=final, guess=guess, solver=solver, motor=motor,
        heading=heading, obstacles=obstacles, via=via, **extra,
    )  # fmt: skip
