"""Writing an export: the Functions to SX, the docs checked, every file rendered."""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import casadi as ca

from sphere_ocp.export_c.buildfiles import render_cmakelists, render_makefile
from sphere_ocp.export_c.casadi_source import group_prototypes, render_casadi_source
from sphere_ocp.export_c.docs import FUNCTION_DOCS, P_ROBOT_DOC, FunctionDoc, check_doc
from sphere_ocp.export_c.exported import ExportedFunction
from sphere_ocp.export_c.header import render_header
from sphere_ocp.export_c.names import (
    CASADI_SOURCE,
    EVAL_SOURCE,
    EXAMPLE_SOURCE,
    HEADER_NAME,
    MODEL_FUNCTIONS,
    PUBLIC_PREFIX,
    RK4_NAME,
    SOURCES,
    TRACKER_EXAMPLE,
    TRACKER_HEADER,
    TRACKER_SOURCE,
)
from sphere_ocp.export_c.readme import render_readme
from sphere_ocp.export_c.rk4 import rk4_step_function
from sphere_ocp.export_c.sources import render_eval_source, render_example
from sphere_ocp.export_c.tracker import TrackerTables, render_tracker_source
from sphere_ocp.export_c.tracker_docs import render_tracker_example, render_tracker_header

if TYPE_CHECKING:
    from sphere_ocp.model import SphereRobot

log = logging.getLogger("sphere_ocp.export_c")


@dataclass(frozen=True)
class ExportResult:
    """What :func:`export_c` wrote.

    Attributes
    ----------
    out_dir : Path
        The export directory.
    header : Path
        ``sphere.h``.
    sources : tuple of Path
        The library's C sources (``sphere_casadi.c``, ``sphere_eval.c``, and
        ``sphere_tracker.c`` with a tracker).
    files : tuple of Path
        Every file written (sources, header, example, build files, README).
    functions : dict of str to ExportedFunction
        By C name (``sphere_forward_dynamics`` ...), in header order.
    with_params : bool
        True if every Function takes ``p_robot`` as its last input.
    robot_source : str
        Where the robot's numbers came from (a file name or ``"paper"``).
    p_robot : tuple of float
        The robot's 18 parameters: built in, or the example's default input.
    tracker : TrackerTables or None
        The plan's tracker written beside the model (``sphere_tracker.c``, its header
        and its example), if any.
    """

    out_dir: Path
    header: Path
    sources: tuple[Path, ...]
    files: tuple[Path, ...]
    functions: dict[str, ExportedFunction] = field(repr=False)
    with_params: bool
    robot_source: str
    p_robot: tuple[float, ...]
    tracker: TrackerTables | None = field(default=None, repr=False)


def _as_sx(f: ca.Function, c_name: str) -> ca.Function:
    """``f`` renamed to ``c_name`` as a flat SX Function with dense outputs."""
    if not f.is_a("SXFunction"):
        try:
            f = f.expand()
        except Exception as exc:  # casadi raises RuntimeError subclasses only
            raise ValueError(f"{f.name()}: cannot be expanded to SX for export: {exc}") from exc
    for i in range(f.n_in()):
        if not f.sparsity_in(i).is_dense():
            raise ValueError(f"{f.name()}: input {f.name_in(i)!r} is sparse; dense expected")
    ins = f.sx_in()
    outs = [ca.densify(o) for o in f.call(ins)]
    return ca.Function(c_name, ins, outs, f.name_in(), f.name_out())


def export_functions(
    out_dir: str | Path,
    functions: Mapping[str, ca.Function],
    *,
    with_params: bool,
    robot_source: str,
    p_robot: Iterable[float],
    docs: Mapping[str, FunctionDoc] | None = None,
    tracker: TrackerTables | None = None,
) -> ExportResult:
    """Write the C export of ``functions`` (already including the RK4 step).

    Parameters
    ----------
    out_dir : str or Path
        Created if missing; files of the same names are overwritten.
    functions : mapping of str to casadi.Function
        By base name (``forward_dynamics``, ...); exported as ``sphere_<name>``.
    with_params : bool
        True if each Function takes ``p_robot`` as its last input.
    robot_source : str
        Where the numbers came from, for the header.
    p_robot : iterable of float
        The robot's 18 parameters (a sequence or a 1-D array).
    docs : mapping, optional
        Documentation by base name; defaults to :data:`FUNCTION_DOCS`.
    tracker : TrackerTables, optional
        A plan's tracker to write beside the model (its example steps
        ``sphere_rk4_step``); the build files, the header and the README then name it.

    Returns
    -------
    ExportResult
    """
    docs = FUNCTION_DOCS if docs is None else docs
    p_robot = tuple(float(x) for x in p_robot)
    if len(p_robot) != len(P_ROBOT_DOC.entries):
        raise ValueError(f"p_robot must have {len(P_ROBOT_DOC.entries)} entries")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    exported: dict[str, ExportedFunction] = {}
    for base, f in functions.items():
        if base not in docs:
            raise ValueError(f"no documentation for function {base!r}")
        c_name = PUBLIC_PREFIX + base
        g = _as_sx(f, c_name)
        check_doc(base, g, docs[base], with_params)
        exported[c_name] = ExportedFunction(c_name, g, docs[base])

    code = render_casadi_source(exported)
    protos, library = group_prototypes(code, exported)

    order = list(exported.values())
    sources = SOURCES if tracker is None else (*SOURCES, TRACKER_SOURCE)
    headers = (HEADER_NAME,) if tracker is None else (HEADER_NAME, TRACKER_HEADER)
    programs = () if tracker is None else (Path(TRACKER_EXAMPLE).stem,)
    files = {
        HEADER_NAME: render_header(
            order,
            protos,
            library,
            with_params=with_params,
            robot_source=robot_source,
            p_robot=p_robot,
            tracker=tracker,
        ),
        CASADI_SOURCE: code,
        EVAL_SOURCE: render_eval_source(order, p_robot),
        EXAMPLE_SOURCE: render_example(exported, with_params),
        "Makefile": render_makefile(sources, headers=headers, programs=programs),
        "CMakeLists.txt": render_cmakelists(sources, programs=programs),
        "README.md": render_readme(
            order, with_params=with_params, robot_source=robot_source, tracker=tracker
        ),
    }
    written: list[Path] = []
    for name, text in files.items():
        path = out / name
        path.write_text(text)
        written.append(path)
    if tracker is not None:
        written += write_tracker(out, tracker, with_params=with_params)
    log.info("wrote the C export (%d functions) to %s", len(exported), out)
    return ExportResult(
        out_dir=out,
        header=out / HEADER_NAME,
        sources=tuple(out / s for s in sources),
        files=tuple(written),
        functions=exported,
        with_params=with_params,
        robot_source=robot_source,
        p_robot=p_robot,
        tracker=tracker,
    )


def write_tracker(
    out_dir: str | Path, tables: TrackerTables, *, with_params: bool
) -> tuple[Path, ...]:
    """Write a plan's tracker, ``sphere_tracker.h``, ``sphere_tracker.c`` and
    ``example_tracker.c``, into ``out_dir`` (created if missing); returns their paths.

    The tracker's source needs only its header and libm; the example also needs the
    model's export (it steps ``sphere_rk4_step``, which takes ``p_robot`` last if
    ``with_params``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = {
        TRACKER_HEADER: render_tracker_header(tables),
        TRACKER_SOURCE: render_tracker_source(tables),
        TRACKER_EXAMPLE: render_tracker_example(with_params),
    }
    written = []
    for name, text in files.items():
        path = out / name
        path.write_text(text)
        written.append(path)
    return tuple(written)


def export_c(
    out_dir: str | Path,
    robot: SphereRobot,
    *,
    with_params: bool = False,
    robot_source: str = "paper",
    tracker: TrackerTables | None = None,
) -> ExportResult:
    """Write the standalone C99 library of ``robot`` to ``out_dir``.

    Parameters
    ----------
    out_dir : str or Path
        Export directory (created if missing).
    robot : SphereRobot
        Gives the Functions (``functions()`` or ``functions_p()``) and the
        parameters (``params.to_vector()``).
    with_params : bool
        False: the robot's numbers are built in. True: every function takes
        ``p_robot[18]`` as its last input (same C names).
    robot_source : str
        The robot file the numbers came from (``"paper"`` for the default),
        written into the header.
    tracker : TrackerTables, optional
        The TVLQR tracker of a plan made for ``robot``
        (:meth:`TrackerTables.from_tvlqr <sphere_ocp.export_c.tracker.TrackerTables.from_tvlqr>`),
        written beside the model as ``sphere_tracker.c`` and ``sphere_tracker.h``.

    Returns
    -------
    ExportResult
        The files written; compile them with :func:`build_export` or the
        ``Makefile``/``CMakeLists.txt`` of the export.
    """
    if with_params:
        fp = robot.functions_p()
        funcs = {n: fp[n + "_p"] for n in MODEL_FUNCTIONS}
    else:
        fx = robot.functions()
        funcs = {n: fx[n] for n in MODEL_FUNCTIONS}
    funcs[RK4_NAME] = rk4_step_function(funcs["forward_dynamics_sf"], funcs["rates_sf"])
    return export_functions(
        out_dir,
        funcs,
        with_params=with_params,
        robot_source=robot_source,
        p_robot=robot.params.to_vector(),
        tracker=tracker,
    )
