"""Motor sizing: what a maneuver asks of each wheel drive, and which motors can give it.

This layer reads solutions (a RESULT directory, a CSV or NPZ file, or an
in-memory run); it never builds them.
"""

from sphere_ocp.analysis.gearing import ShaftProfile, motor_speed, motor_torque, shaft_profile
from sphere_ocp.analysis.requirements import (
    WHEELS,
    DriveFigures,
    WheelTrajectory,
    drive_figures,
    load_trajectory,
    rms,
    wheel_requirements,
)
from sphere_ocp.analysis.sizing import SizingResult, Verdict, judge, size_motors
from sphere_ocp.model.catalog import Catalog, Gearhead, Motor, catalog_from_mapping, load_catalog

__all__ = [
    "WHEELS",
    "Catalog",
    "DriveFigures",
    "Gearhead",
    "Motor",
    "ShaftProfile",
    "SizingResult",
    "Verdict",
    "WheelTrajectory",
    "catalog_from_mapping",
    "drive_figures",
    "judge",
    "load_catalog",
    "load_trajectory",
    "motor_speed",
    "motor_torque",
    "rms",
    "shaft_profile",
    "size_motors",
    "wheel_requirements",
]
