"""Closed loop: a plan tracked on a plant that is not the model, with feedback.

* :mod:`~sphere_ocp.control.base`: the plan a controller tracks (:class:`Plan`) and
  what a controller is (:class:`Controller`).
"""

from sphere_ocp.control.base import Controller, Plan

__all__ = ["Controller", "Plan"]
