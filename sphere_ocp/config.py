"""Compatibility facade: the YAML readers under the names scripts have imported from here.

Each domain parses its own section (nothing inside the library imports this module):

* the robot: :func:`sphere_ocp.model.params.load_robot`,
  :func:`~sphere_ocp.model.params.robot_from_mapping`;
* the problem: :func:`sphere_ocp.ocp.problem_yaml.load_problem`,
  :func:`~sphere_ocp.ocp.problem_yaml.problem_from_mapping`;
* the sweep: :func:`sphere_ocp.sweep.spec.load_sweep`;
* the motor catalog: :func:`sphere_ocp.model.catalog.load_catalog`;
* the schema-agnostic helpers: :mod:`sphere_ocp.yaml_io`.
"""

from __future__ import annotations

from sphere_ocp.model.catalog import catalog_from_mapping, load_catalog
from sphere_ocp.model.params import load_robot, robot_from_mapping
from sphere_ocp.ocp.problem_yaml import load_problem, problem_from_mapping
from sphere_ocp.sweep.spec import load_sweep
from sphere_ocp.yaml_io import check_keys, read_yaml_mapping

__all__ = [
    "catalog_from_mapping",
    "check_keys",
    "load_catalog",
    "load_problem",
    "load_robot",
    "load_sweep",
    "problem_from_mapping",
    "read_yaml_mapping",
    "robot_from_mapping",
]
