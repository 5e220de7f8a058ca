"""Parameter sweeps: grids over maneuvers and robots, solved in chains, on one machine or a
Dask cluster."""

from sphere_ocp.sweep.engine import SweepRun, run_sweep
from sphere_ocp.sweep.spec import Axis, SweepPoint, SweepSpec

__all__ = ["Axis", "SweepPoint", "SweepRun", "SweepSpec", "run_sweep"]
