"""Structure design by optimisation: the robot's geometry and gearing chosen together
with its trajectories (:func:`design`), and the sensitivities of each scenario's plan
to the robot's numbers (:mod:`sphere_ocp.design.sensitivity`)."""
