"""C code generation for CasADi Functions: generate, compile, cache and load.

This layer knows CasADi Functions, not robots. See :mod:`sphere_ocp.codegen.build`
for the entry points and the fallbacks (``fallback=True``: CasADi's virtual
machine when the compiler fails, a private temporary cache when the cache cannot
be written), :mod:`sphere_ocp.codegen.derivatives` for the derivative levels,
:mod:`sphere_ocp.codegen.cache` for the cache layout (a checksum beside every
library, verified before it is loaded), :mod:`sphere_ocp.codegen.compile_run` for
the progress records of a compile, :mod:`sphere_ocp.codegen.compiler` for the one
compiler policy of the package (:func:`find_compiler`), and
:mod:`sphere_ocp.codegen.cclean` for the cleaner that makes CasADi's generated C
compile under ``-Wall -Wextra -Werror``.
"""

from sphere_ocp.codegen.build import (
    DEFAULT_OPT_LEVEL,
    compile_function,
    compile_library,
)
from sphere_ocp.codegen.cache import default_cache_dir
from sphere_ocp.codegen.cclean import clean_generated_c
from sphere_ocp.codegen.compile_run import compile_count, compile_seconds
from sphere_ocp.codegen.compiler import compiler_available, find_compiler
from sphere_ocp.codegen.derivatives import DERIVATIVE_LEVELS, derivative_names

__all__ = [
    "DEFAULT_OPT_LEVEL",
    "DERIVATIVE_LEVELS",
    "clean_generated_c",
    "compile_count",
    "compile_seconds",
    "compile_function",
    "compile_library",
    "compiler_available",
    "default_cache_dir",
    "derivative_names",
    "find_compiler",
]
