"""Renderers of the export's build files: ``Makefile`` and ``CMakeLists.txt``.

The templates use ``@NAME@`` markers, filled by :func:`fill`; the build files
are full of ``$`` signs, which rules out :class:`string.Template`.
"""

from __future__ import annotations

import re
from collections.abc import Sequence

_MARKER = re.compile(r"@([A-Z_]+)@")


def fill(template: str, **values: str) -> str:
    """Replace every ``@NAME@`` marker of ``template`` by ``values['NAME']``.

    Raises
    ------
    KeyError
        If a marker has no value, or a value has no marker (a typo either way).
    """
    used = set(_MARKER.findall(template))
    missing = used - set(values)
    unused = set(values) - used
    if missing or unused:
        raise KeyError(f"template markers missing: {sorted(missing)}, unused: {sorted(unused)}")
    return _MARKER.sub(lambda m: values[m.group(1)], template)


MAKEFILE = """\
# Builds the sphere_ library: libsphere.a, libsphere.so and the example.
#   make                 # with the strict flags below
#   make CC=clang        # any C99 compiler
#   make CFLAGS="-O3"    # other flags
# Nothing from CasADi is needed: the sources are self-contained C99.

CC ?= cc
AR ?= ar
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -Werror
PIC_FLAGS ?= -fPIC
LDLIBS ?= -lm

SRCS = @SOURCES@
OBJS = $(SRCS:.c=.o)

all: libsphere.a libsphere.so example@PROGRAMS@

%.o: %.c @HEADERS@
\t$(CC) $(CFLAGS) $(PIC_FLAGS) -c $< -o $@

libsphere.a: $(OBJS)
\trm -f $@
\t$(AR) rcs $@ $(OBJS)

libsphere.so: $(OBJS)
\t$(CC) $(CFLAGS) -shared -o $@ $(OBJS) $(LDLIBS)

example: example.c sphere.h libsphere.a
\t$(CC) $(CFLAGS) -o $@ example.c libsphere.a $(LDLIBS)
@RULES@
clean:
\trm -f $(OBJS) libsphere.a libsphere.so example@PROGRAMS@

.PHONY: all clean
"""

CMAKELISTS = """\
# Builds the sphere_ library: libsphere.a, libsphere.so and the example.
#   cmake -S . -B build && cmake --build build
cmake_minimum_required(VERSION 3.10)
project(sphere C)

set(CMAKE_C_STANDARD 99)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()
option(SPHERE_WERROR "Treat compiler warnings as errors" ON)

set(SPHERE_SOURCES @SOURCES@)

add_library(sphere_static STATIC ${SPHERE_SOURCES})
add_library(sphere_shared SHARED ${SPHERE_SOURCES})
set_target_properties(sphere_static PROPERTIES OUTPUT_NAME sphere POSITION_INDEPENDENT_CODE ON)
set_target_properties(sphere_shared PROPERTIES OUTPUT_NAME sphere)

find_library(SPHERE_LIBM m)
foreach(target sphere_static sphere_shared)
  target_include_directories(${target} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(${target} PRIVATE -Wall -Wextra)
    if(SPHERE_WERROR)
      target_compile_options(${target} PRIVATE -Werror)
    endif()
  endif()
  if(SPHERE_LIBM)
    target_link_libraries(${target} PUBLIC ${SPHERE_LIBM})
  endif()
endforeach()

add_executable(example example.c)
target_link_libraries(example PRIVATE sphere_static)
@RULES@"""


def render_makefile(
    sources: Sequence[str], *, headers: Sequence[str] = ("sphere.h",), programs: Sequence[str] = ()
) -> str:
    """The ``Makefile`` building ``libsphere.a``, ``libsphere.so`` and ``example``, and each
    of ``programs`` (``NAME`` from ``NAME.c``, linked with ``libsphere.a``); every object
    depends on ``headers``."""
    deps = " ".join(headers)
    rules = "".join(
        f"\n{name}: {name}.c {deps} libsphere.a\n"
        f"\t$(CC) $(CFLAGS) -o $@ {name}.c libsphere.a $(LDLIBS)\n"
        for name in programs
    )
    extra = "".join(f" {name}" for name in programs)
    return fill(MAKEFILE, SOURCES=" ".join(sources), HEADERS=deps, PROGRAMS=extra, RULES=rules)


def render_cmakelists(sources: Sequence[str], *, programs: Sequence[str] = ()) -> str:
    """The ``CMakeLists.txt`` building the same targets, and each of ``programs``."""
    rules = "".join(
        f"\nadd_executable({name} {name}.c)\ntarget_link_libraries({name} PRIVATE sphere_static)\n"
        for name in programs
    )
    return fill(CMAKELISTS, SOURCES=" ".join(sources), RULES=rules)
