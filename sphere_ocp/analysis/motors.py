"""Motors, gearheads and their catalog, as the sizing sees them.

The catalog's entries and its parser live in :mod:`sphere_ocp.model.catalog`, below
the planner, whose problem files may name a catalog motor; their physics (the
torque-speed envelope through the gear, the rotor) is :mod:`sphere_ocp.model.motor`.
This module keeps the names importable where the sizing has always found them.
"""

from __future__ import annotations

from sphere_ocp.model.catalog import (
    GEARHEAD_KEYS,
    MOTOR_KEYS,
    Catalog,
    Gearhead,
    Motor,
    catalog_from_mapping,
    load_catalog,
)

__all__ = [
    "GEARHEAD_KEYS",
    "MOTOR_KEYS",
    "Catalog",
    "Gearhead",
    "Motor",
    "catalog_from_mapping",
    "load_catalog",
]
