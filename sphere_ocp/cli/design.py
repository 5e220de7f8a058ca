"""``sphere-ocp design DESIGN.yaml --out DIR``: choose the robot's geometry and gear ratio
together with every scenario's trajectory (:mod:`sphere_ocp.design`)."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from sphere_ocp.cli.common import EXIT_FAILED, EXIT_OK, add_out_option


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register ``design`` on the CLI's subparsers; its handler is :func:`run`."""
    p = sub.add_parser(
        "design",
        help="structure design: geometry and gear ratio optimised with the trajectories",
        description="Solve one NLP over every scenario of DESIGN (a design file) with the "
        "design variables shared, plan each scenario from the defaults at the optimum, "
        "snap the gear to the catalog and give the sensitivities there.",
    )
    p.add_argument("design", metavar="DESIGN", help="design file (YAML)")
    add_out_option(p)
    p.add_argument("--no-snap", action="store_true", help="skip the snap to the catalog")
    p.add_argument("--no-sensitivities", action="store_true", help="skip the sensitivities")
    p.set_defaults(func=run)
    return p


def run(args: argparse.Namespace) -> int:
    """Handler of ``sphere-ocp design``: 0 when the design NLP converged, 1 when it did
    not (what it has is written, marked failed)."""
    from sphere_ocp.design.run import design, write_design
    from sphere_ocp.design.spec import load_design
    from sphere_ocp.outputs.staging import check_output_dir, staged_output

    if not getattr(args, "quiet", False):  # the study's steps are its progress
        logging.getLogger("sphere_ocp.design").setLevel(min(logging.INFO,
                                                            logging.getLogger().level))  # fmt: skip
    spec = load_design(args.design)
    out = Path(args.out)
    check_output_dir(out, force=args.force)
    res = design(spec, snapping=not args.no_snap, sensitivities=not args.no_sensitivities)
    with staged_output(out, "design", force=args.force) as stage:
        write_design(res, stage.path)
    vals = ", ".join(f"{k} {v:.6g}" for k, v in res.values.items())
    print(f"design {spec.name}: {res.status} after {res.iterations} iterations: {vals}")
    if res.plans is not None:
        print(
            f"  planned at the optimum: objective {res.plans.objective:.6g}, "
            f"certified {res.plans.certified}"
        )
    sn = res.snapped
    if sn is not None:
        if sn.get("motor"):
            print(
                f"  snapped: {sn['motor']} through {sn['gearhead']} at {sn['ratio']:g}:1, "
                f"objective {sn['objective']:.6g}"
            )
        else:
            print("  snapped: no catalog combination near the optimum drives every scenario")
    print(f"wrote {out}")
    return EXIT_OK if res.success else EXIT_FAILED
