"""C code generation for CasADi Functions: generate, compile, cache and load.

This layer knows CasADi Functions, not robots. See :mod:`sphere_ocp.codegen.build`
for the derivative levels, the cache layout and the fallback to CasADi's
virtual machine when no C compiler is available,
:mod:`sphere_ocp.codegen.compiler` for the one compiler policy of the package
(:func:`find_compiler`), and :mod:`sphere_ocp.codegen.cclean` for the cleaner
that makes CasADi's generated C compile under ``-Wall -Wextra -Werror``.
"""

from sphere_ocp.codegen.build import (
    DEFAULT_OPT_LEVEL,
    DERIVATIVE_LEVELS,
    compile_count,
    compile_function,
    compile_library,
    compile_seconds,
    compiler_available,
    default_cache_dir,
    derivative_names,
)
from sphere_ocp.codegen.cclean import clean_generated_c
from sphere_ocp.codegen.compiler import find_compiler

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
