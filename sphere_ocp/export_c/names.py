"""Names of the C export: the public prefix, the files, the Functions, the strict flags."""

from __future__ import annotations

from sphere_ocp.model.robot import FUNCTION_NAMES

#: Every exported C symbol starts with this.
PUBLIC_PREFIX = "sphere_"
#: Flags the export is guaranteed to build with (gcc and clang).
STRICT_CFLAGS: tuple[str, ...] = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror")

HEADER_NAME = "sphere.h"
CASADI_SOURCE = "sphere_casadi.c"
EVAL_SOURCE = "sphere_eval.c"
EXAMPLE_SOURCE = "example.c"
SOURCES: tuple[str, ...] = (CASADI_SOURCE, EVAL_SOURCE)

#: The files of a plan's tracker (``export-c --tracker``), beside the model's.
TRACKER_HEADER = "sphere_tracker.h"
TRACKER_SOURCE = "sphere_tracker.c"
TRACKER_EXAMPLE = "example_tracker.c"

#: Model Functions exported, in this order, then :data:`RK4_NAME`.
MODEL_FUNCTIONS: tuple[str, ...] = FUNCTION_NAMES
RK4_NAME = "rk4_step"

# Suffixes of the symbols CasADi generates per Function (C API, with_header docs).
API_SUFFIXES: tuple[str, ...] = (
    "",
    "_alloc_mem",
    "_init_mem",
    "_free_mem",
    "_checkout",
    "_release",
    "_incref",
    "_decref",
    "_n_in",
    "_n_out",
    "_default_in",
    "_name_in",
    "_name_out",
    "_sparsity_in",
    "_sparsity_out",
    "_work",
    "_work_bytes",
)
