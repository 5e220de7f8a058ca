"""Parameter sweeps: grids over maneuvers and robots, solved in chains, on one machine or a
Dask cluster.

A rerun into a sweep's directory resumes it; a rerun with other settings (the problem,
a file it names, the robot, N, degree, scheme, the solver settings, the package's
source) is refused, naming the setting, and a torn row or warm start is computed
again (see :mod:`sphere_ocp.sweep.engine`)."""

from sphere_ocp.sweep.engine import SweepRun, run_sweep
from sphere_ocp.sweep.spec import Axis, SweepPoint, SweepSpec

__all__ = ["Axis", "SweepPoint", "SweepRun", "SweepSpec", "run_sweep"]
