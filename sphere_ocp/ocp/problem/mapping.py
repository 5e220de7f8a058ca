"""A problem's typed sections written back as the problem file's mapping.

:func:`problem_to_mapping` is the inverse of the parser
(:func:`sphere_ocp.ocp.problem.ocp_problem.problem_from_mapping`): parsing its mapping
gives an equal problem. Files a problem read stay named by the paths it read them
from (``reference.file``, ``motor.catalog``, ``guess.file``); the robot is inline.
Each section's keys come from its dataclass, aliased as the parser aliases them.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import os
from collections.abc import Mapping
from typing import Any

from sphere_ocp.errors import ConfigError
from sphere_ocp.model.params import RobotParams
from sphere_ocp.ocp.guess.obstacles import DEFAULT_MARGIN_M
from sphere_ocp.ocp.problem.parser import _PATH_KEYS as PATH_KEYS
from sphere_ocp.ocp.problem.path_sections import PathSection
from sphere_ocp.ocp.problem.reference import Reference
from sphere_ocp.ocp.problem.sections import (
    KEY_ALIASES,
    Discretisation,
    Horizon,
    MotorSpec,
    StateConstraint,
)
from sphere_ocp.sim.paths import Path, Timing, WaypointPath

_TIMING_FIELDS = ("speed", "ramp_s", "start", "stop")
_PLACE_FIELDS = ("heading_deg", "x0", "y0")


def _changed(obj: Any, section: str = "") -> dict[str, Any]:
    """The fields of a section dataclass that differ from its defaults, by file key."""
    alias = KEY_ALIASES.get(section, {})
    default = type(obj)()
    return {
        alias.get(f.name, f.name): getattr(obj, f.name)
        for f in dataclasses.fields(obj)
        if getattr(obj, f.name) != getattr(default, f.name)
    }


def horizon_mapping(h: Horizon) -> dict[str, Any]:
    """The ``horizon`` section: the duration, or ``min``, ``max`` and ``guess``."""
    if not h.free:
        return {"duration": h.duration}
    out = {"min": h.t_min, "max": h.t_max}
    if h.guess is not None:
        out["guess"] = h.guess
    return out


def discretisation_mapping(d: Discretisation) -> dict[str, Any]:
    """The ``discretisation`` section: scheme, N and degree always; the mesh, the
    tolerance and the refinement's bound where they are set."""
    disc: dict[str, Any] = {"scheme": d.scheme, "N": d.N, "degree": d.degree}
    if d.mesh is not None:
        disc["mesh"] = list(d.mesh)
    if d.tolerance is not None:
        disc.update(tolerance=d.tolerance, max_rounds=d.max_rounds)
    elif d.refine and d.max_rounds != Discretisation().max_rounds:
        disc["max_rounds"] = d.max_rounds  # it bounds the refinement by default
    if not d.refine:
        disc["refine"] = False
    return disc


def _path_mapping(path: Path) -> dict[str, Any]:
    timing, default = path.timing, Timing(speed=1.0, duration=path.timing.duration)
    out: dict[str, Any] = {"kind": path.kind, "speed": timing.speed}
    out.update({k: getattr(timing, k) for k in _TIMING_FIELDS[1:]
                if getattr(timing, k) != getattr(default, k)})  # fmt: skip
    fields = {f.name: f.default for f in dataclasses.fields(Path)}
    for key, name in PATH_KEYS[path.kind].items():
        out[key] = getattr(path, name)
    out.update({k: getattr(path, k) for k in _PLACE_FIELDS if getattr(path, k) != fields[k]})
    return out


def _waypoints_mapping(path: WaypointPath) -> dict[str, Any]:
    if path.times:
        points = [{"x": x, "y": y, "t": t} for x, y, t in zip(path.x, path.y, path.times,
                                                              strict=True)]  # fmt: skip
    else:
        points = [{"x": x, "y": y, "speed": v} for x, y, v in zip(path.x, path.y, path.speeds,
                                                                  strict=True)]  # fmt: skip
    return {"kind": path.kind, "points": points}


def reference_mapping(ref: Reference) -> dict[str, Any]:
    """The ``reference`` section of a reference (a table by the file it was read from).

    Raises
    ------
    ConfigError
        For a table built from arrays, which has no file to name.
    """
    if ref.kind == "s_curve":
        assert ref.s_curve is not None  # set when built
        return {"kind": "s_curve", **dataclasses.asdict(ref.s_curve)}
    if ref.kind == "path":
        if isinstance(ref.path, WaypointPath):
            return _waypoints_mapping(ref.path)
        assert isinstance(ref.path, Path)
        return _path_mapping(ref.path)
    if not ref.source:
        raise ConfigError(
            "a table reference built from arrays has no file to name: write it to a CSV "
            "(columns t, x, y) and give reference.file",
            key="reference",
        )
    out = {"kind": "csv", "file": os.path.abspath(ref.source)}
    if ref.extend != "none":
        out["extend"] = ref.extend
    return out


def motor_mapping(motor: MotorSpec) -> dict[str, Any]:
    """The ``motor`` section: the catalog entry it came from, or its numbers inline."""
    g = motor.geared
    if motor.catalog:
        out: dict[str, Any] = {"catalog": os.path.abspath(motor.catalog), "name": motor.name,
                               "gearhead": motor.gearhead, "ratio": g.ratio}  # fmt: skip
    else:
        m = g.motor
        out = {"name": motor.name, "k_t": m.k_t, "R_m": m.R_m, "V": m.V, "I_max": m.I_max,
               "rotor_inertia": m.rotor_inertia, "ratio": g.ratio,
               "efficiency": g.efficiency}  # fmt: skip
    if not motor.rotor_dynamics:
        out["rotor_dynamics"] = False
    return out


def _bound(lo: float, hi: float) -> float | list[float | None]:
    if lo == hi:
        return lo
    return [None if math.isinf(lo) else lo, None if math.isinf(hi) else hi]


def boundary_mapping(cons: tuple[StateConstraint, ...]) -> dict[str, Any]:
    """The ``initial`` or ``final`` section: each constrained state by name."""
    return {c.name: _bound(c.lower, c.upper) for c in cons}


def section_to_mapping(name: str, value: Any) -> Any:
    """One section of a problem (its typed value) as the problem file holds it."""
    if name == "robot":
        return value.to_dict()
    if name == "horizon":
        return horizon_mapping(value)
    if name == "discretisation":
        return discretisation_mapping(value)
    if name == "reference":
        return reference_mapping(value)
    if name in ("initial", "final"):
        return boundary_mapping(tuple(value))
    if name == "motor":
        return motor_mapping(value)
    if name == "guess":
        sec = _changed(value, name)
        if value.file:
            sec["file"] = os.path.abspath(value.file)
        return sec
    if name in ("cost", "limits", "solver"):
        return _changed(value, name)
    if name == "heading":
        return {k: v for k, v in dataclasses.asdict(value).items() if v is not None}
    if name in ("obstacles", "via"):
        return [{k: v for k, v in dataclasses.asdict(it).items() if v is not None}
                for it in value]  # fmt: skip
    return value  # name, obstacle_margin


def problem_to_mapping(problem: Any) -> dict[str, Any]:
    """The problem file's mapping of ``problem`` (an
    :class:`~sphere_ocp.ocp.problem.ocp_problem.OcpProblem`); a section at its default
    is left out.

    Raises
    ------
    ConfigError
        For a table reference built from arrays (it has no file to name).
    """
    p = problem
    data: dict[str, Any] = {"name": p.name}
    if p.robot != RobotParams.paper():
        data["robot"] = section_to_mapping("robot", p.robot)
    for name in ("horizon", "discretisation"):
        data[name] = section_to_mapping(name, getattr(p, name))
    if p.reference is not None:
        data["reference"] = section_to_mapping("reference", p.reference)
    for name in ("cost", "limits"):
        data[name] = section_to_mapping(name, getattr(p, name))
    for name in ("initial", "final", "guess", "solver", "motor", "heading", "obstacles"):
        sec = section_to_mapping(name, getattr(p, name)) if getattr(p, name) else None
        if sec:
            data[name] = sec
    if p.obstacle_margin != DEFAULT_MARGIN_M:
        data["obstacle_margin"] = p.obstacle_margin
    if p.via:
        data["via"] = section_to_mapping("via", p.via)
    return data


#: The sections that may be given as the problem file's mapping (or, for the robot, a
#: file name), besides the lists of zones and via-points.
_MAPPED = {"horizon", "discretisation", "limits", "cost", "reference", "guess", "solver",
           "motor", "heading", "initial", "final"}  # fmt: skip
_LISTS = ("initial", "final", "obstacles", "via")


def set_section(data: dict[str, Any], key: str, value: Any) -> None:
    """Put a section (typed, a path section or the file's mapping) into a problem file's
    mapping ``data``; None or an empty list removes it."""
    if value is None or (key in _LISTS and not value):
        data.pop(key, None)
    elif key in ("obstacles", "via"):
        data[key] = [dict(v) if isinstance(v, Mapping) else section_to_mapping(key, [v])[0]
                     for v in value]  # fmt: skip
    elif isinstance(value, PathSection):
        data[key] = value.to_mapping()
    elif in_file_form(key, value):
        data[key] = copy.deepcopy(dict(value)) if isinstance(value, Mapping) else value
    else:
        data[key] = section_to_mapping(key, value)


def in_file_form(key: str, value: Any) -> bool:
    """Whether a section's value is given as the problem file gives it (to be parsed)."""
    if key == "robot":
        return isinstance(value, (Mapping, str, os.PathLike))
    if key in ("obstacles", "via"):
        return any(isinstance(v, Mapping) for v in value)
    if key == "reference" and isinstance(value, PathSection):
        return True
    return key in _MAPPED and isinstance(value, Mapping)
