"""The baseline: the plan's torques alone, whatever the plant does."""

from __future__ import annotations

import numpy as np

from sphere_ocp.control.base import Plan

__all__ = ["OpenLoop"]


class OpenLoop:
    """A :class:`~sphere_ocp.control.base.Controller` that returns the plan's torque at
    the sample time and ignores the measurement.

    It sets ``plan_feedforward``, so the loop switches the plan's torques at the plan's
    own mesh times inside a control step: on a perfect plant the run is the plan's own
    re-simulation, at any control rate.
    """

    name = "open"
    plan_feedforward = True

    def __init__(self, plan: Plan):
        self.plan = plan

    def reset(self) -> None:
        """Nothing to reset: the open loop keeps no state."""

    def __call__(self, t: float, x_measured: np.ndarray) -> np.ndarray:
        return self.plan.torque(t)[0]
