"""Standalone C99 export of the robot model: ``sphere.h``, sources and build files.

:func:`export_c` writes a directory that builds, with any C99 compiler and
without CasADi, into ``libsphere.a``, ``libsphere.so`` and an example program.
It holds the eleven model Functions and one fixed-step RK4 step of the
shell-singularity-free variant (:func:`rk4_step_function`), each under the
public prefix ``sphere_`` and with CasADi's calling convention, plus a
one-call wrapper ``sphere_<name>_eval`` per Function that needs no CasADi
knowledge. :func:`build_export` compiles it.

The package is split along the export's seams:

* :mod:`~sphere_ocp.export_c.names`: the prefix, the file names, the strict flags;
* :mod:`~sphere_ocp.export_c.docs`: the documentation tables (:data:`FUNCTION_DOCS`),
  checked against the Functions' own names and sizes at export time, so a
  renamed or resized input stops the export instead of mislabelling the header;
* :mod:`~sphere_ocp.export_c.rk4`: the RK4 step Function;
* renderers: :mod:`~sphere_ocp.export_c.casadi_source` (CasADi's C, cleaned by
  :func:`sphere_ocp.codegen.cclean.clean_generated_c` so that it compiles with
  ``-std=c99 -O2 -Wall -Wextra -Werror``, no warning silenced by a pragma or a flag),
  :mod:`~sphere_ocp.export_c.header`, :mod:`~sphere_ocp.export_c.sources`
  (wrappers, example), :mod:`~sphere_ocp.export_c.buildfiles` (Makefile, CMake),
  :mod:`~sphere_ocp.export_c.readme`;
* :mod:`~sphere_ocp.export_c.writer`: :func:`export_c`, :func:`export_functions` and
  :func:`write_tracker`;
* :mod:`~sphere_ocp.export_c.build`: :func:`build_export`, with the compiler policy of
  :func:`sphere_ocp.codegen.compiler.find_compiler`;
* :mod:`~sphere_ocp.export_c.tracker`: a plan's TVLQR tracker in C
  (:class:`TrackerTables`, ``sphere_tracker_step``), written beside the model by
  ``export_c(..., tracker=...)``; :mod:`~sphere_ocp.export_c.tracker_docs` writes its
  header, its example and its part of the README.

The package does not build the model: :func:`export_c` takes any object with
``functions()``, ``functions_p()`` and ``params`` (a
:class:`~sphere_ocp.model.SphereRobot`).
"""

from sphere_ocp.codegen.cclean import clean_generated_c, exported_definitions, function_bodies
from sphere_ocp.export_c.build import BuildResult, build_export, find_c_compiler
from sphere_ocp.export_c.docs import (
    FUNCTION_DOCS,
    P_ROBOT_DOC,
    RK4_STATE_DOC,
    FunctionDoc,
    IODoc,
)
from sphere_ocp.export_c.exported import ExportedFunction
from sphere_ocp.export_c.names import (
    CASADI_SOURCE,
    EVAL_SOURCE,
    EXAMPLE_SOURCE,
    HEADER_NAME,
    MODEL_FUNCTIONS,
    PUBLIC_PREFIX,
    RK4_NAME,
    SOURCES,
    STRICT_CFLAGS,
    TRACKER_EXAMPLE,
    TRACKER_HEADER,
    TRACKER_SOURCE,
)
from sphere_ocp.export_c.rk4 import rk4_step_function
from sphere_ocp.export_c.sources import EXAMPLE_STATE
from sphere_ocp.export_c.tracker import TRACKER_T_EPS, TrackerTables, render_tracker_source
from sphere_ocp.export_c.writer import ExportResult, export_c, export_functions, write_tracker

__all__ = [
    "BuildResult",
    "CASADI_SOURCE",
    "EVAL_SOURCE",
    "EXAMPLE_SOURCE",
    "EXAMPLE_STATE",
    "ExportResult",
    "ExportedFunction",
    "FUNCTION_DOCS",
    "FunctionDoc",
    "HEADER_NAME",
    "IODoc",
    "MODEL_FUNCTIONS",
    "PUBLIC_PREFIX",
    "P_ROBOT_DOC",
    "RK4_NAME",
    "RK4_STATE_DOC",
    "SOURCES",
    "STRICT_CFLAGS",
    "TRACKER_EXAMPLE",
    "TRACKER_HEADER",
    "TRACKER_SOURCE",
    "TRACKER_T_EPS",
    "TrackerTables",
    "build_export",
    "clean_generated_c",
    "export_c",
    "export_functions",
    "exported_definitions",
    "find_c_compiler",
    "function_bodies",
    "render_tracker_source",
    "rk4_step_function",
    "write_tracker",
]
