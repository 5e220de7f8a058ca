"""C code generation for CasADi Functions: generate, compile, cache and load.

This layer knows CasADi Functions, not robots. See :mod:`sphere_ocp.codegen.build`
for the derivative levels, the cache layout (a checksum beside every library,
verified before it is loaded), the progress records of a compile and the
fallbacks (``fallback=True``: CasADi's virtual machine when the compiler fails,
a private temporary cache when the cache cannot be written),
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
