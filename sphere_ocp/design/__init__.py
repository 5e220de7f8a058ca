"""Structure design by optimisation: the robot's geometry and gearing chosen together
with its trajectories (:func:`design`), and the sensitivities of each scenario's plan
to the robot's numbers (:mod:`sphere_ocp.design.sensitivity`). ``docs/design-files.md``
describes the design file, the NLP and the outputs."""

from sphere_ocp.design.run import DesignResult, design, write_design
from sphere_ocp.design.spec import DesignSpec, design_from_mapping, load_design

__all__ = ["DesignResult", "DesignSpec", "design", "design_from_mapping", "load_design",
           "write_design"]  # fmt: skip
