"""C code generation for CasADi Functions: generate, compile, cache and load.

This layer knows CasADi Functions, not robots. See :mod:`sphere_ocp.codegen.build`
for the derivative levels, the cache layout and the fallback to CasADi's
virtual machine when no C compiler is available.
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

__all__ = [
    "DEFAULT_OPT_LEVEL",
    "DERIVATIVE_LEVELS",
    "compile_count",
    "compile_seconds",
    "compile_function",
    "compile_library",
    "compiler_available",
    "default_cache_dir",
    "derivative_names",
]
