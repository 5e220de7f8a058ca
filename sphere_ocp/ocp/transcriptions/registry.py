"""The transcriptions by name: how each is built and how IPOPT runs on it.

``solver.transcription`` names one of :data:`TRANSCRIPTIONS`. A new transcription is
one more entry: a class built from ``(problem, robot)`` (a
:class:`~sphere_ocp.ocp.transcriptions.lifted.Transcription`, whose vectors a result
stores) and a function that runs IPOPT on it from a lifted start, returning the
lifted ``{"w", "lam_g", "lam_x", "f", "stats", "t_make"}``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from sphere_ocp.model import SphereRobot
from sphere_ocp.ocp.problem.ocp_problem import OcpProblem
from sphere_ocp.ocp.transcriptions.condensed import CondensedTranscription
from sphere_ocp.ocp.transcriptions.condensed_eval import solve_condensed
from sphere_ocp.ocp.transcriptions.lifted import Transcription


def solve_lifted(
    tr: Transcription,
    w0: np.ndarray,
    opts: dict[str, Any],
    duals: dict[str, np.ndarray] | None = None,
) -> dict[str, Any]:
    """Run IPOPT on the lifted NLP from ``w0`` (and the duals ``lam_x0``, ``lam_g0``).

    Returns ``{"w", "lam_g", "lam_x", "f", "stats", "t_make"}``.
    """
    t0 = time.perf_counter()
    solver = ca.nlpsol("planner", "ipopt", tr.nlp_p, opts)
    t_make = time.perf_counter() - t0
    sol = solver(x0=w0, p=tr.nlp_parameter_values, lbx=tr.lbx, ubx=tr.ubx, lbg=tr.lbg, ubg=tr.ubg,
                 **(duals or {}))  # fmt: skip
    return {
        "w": np.array(sol["x"]).ravel(), "lam_g": np.array(sol["lam_g"]).ravel(),
        "lam_x": np.array(sol["lam_x"]).ravel(), "f": float(sol["f"]),
        "stats": dict(solver.stats()), "t_make": t_make,
    }  # fmt: skip


Runner = Callable[[Any, np.ndarray, dict[str, Any], dict[str, np.ndarray] | None], dict[str, Any]]


@dataclass(frozen=True)
class TranscriptionKind:
    """One transcription: its class and how IPOPT runs on it."""

    name: str
    build: type[Transcription]
    run: Runner


TRANSCRIPTIONS: dict[str, TranscriptionKind] = {
    "lifted": TranscriptionKind("lifted", Transcription, solve_lifted),
    "condensed": TranscriptionKind("condensed", CondensedTranscription, solve_condensed),
}
"""Every transcription, by the name ``solver.transcription`` gives it."""


def make_transcription(problem: OcpProblem, robot: SphereRobot | None = None) -> Transcription:
    """The transcription ``problem.solver.transcription`` names."""
    return TRANSCRIPTIONS[problem.solver.transcription].build(problem, robot)


def kind_of(tr: Transcription) -> TranscriptionKind:
    """The entry of a built transcription: its exact class's, or the one its class names
    in its own ``runs_as``."""
    for kind in TRANSCRIPTIONS.values():
        if type(tr) is kind.build:
            return kind
    # A subclass that says so runs as the transcription it names (its NLP is the same
    # shape); any other subclass is refused.
    runs_as = type(tr).__dict__.get("runs_as")
    if runs_as in TRANSCRIPTIONS and isinstance(tr, TRANSCRIPTIONS[runs_as].build):
        return TRANSCRIPTIONS[runs_as]
    raise TypeError(f"{type(tr).__name__} is not a registered transcription")


def run_ipopt(
    tr: Transcription,
    w0: np.ndarray,
    options: dict[str, Any],
    duals: dict[str, np.ndarray] | None = None,
) -> dict[str, Any]:
    """Run IPOPT on ``tr`` from the lifted start ``w0`` (and lifted ``duals``)."""
    return kind_of(tr).run(tr, w0, options, duals)
