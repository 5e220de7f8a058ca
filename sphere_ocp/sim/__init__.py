"""Simulations of the model: the paper's inverse-dynamics run and forward simulation."""

from sphere_ocp.sim.paper import PaperRun, run_paper
from sphere_ocp.sim.reference import SCurve

__all__ = ["PaperRun", "SCurve", "run_paper"]
