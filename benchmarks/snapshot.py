"""Capture the package's outputs as content hashes, or compare them with a capture.

A refactoring that should not change what the package computes is checked by this
script: run ``--write`` before it and ``--check`` after it. It runs the CLI on a fixed
set of jobs, each into its own directory under ``--workdir``:

- ``solve`` on the three S-curve problems (loose, tight, motor), the point-to-point
  minimum-time problem and the one-zone minimum-energy obstacle problem;
- ``paper`` (the paper's section 4 run);
- ``size`` of the paper run against ``problems/motors.yaml``;
- ``export-c`` (sources only).

It hashes (SHA-256) every ``solution.csv``, every ``summary.json`` with its timings
(keys ``t_*_s`` and ``wall_*``) and the output directory's own path removed, the CSVs
of ``paper`` and ``size`` and the ``export-c`` sources and build files. Figures are
left out (their bytes carry the plotting library's version). ``--write FILE`` stores
the hashes as JSON; ``--check FILE`` prints each file as ``same`` or ``DIFFERENT`` and
exits 1 if any differs or is missing.

The subprocesses run with ``OPENBLAS_NUM_THREADS=1``, so that the floating-point order
of operations does not depend on the machine's load.

Usage::

    python benchmarks/snapshot.py --write benchmarks/snapshot.json
    python benchmarks/snapshot.py --check benchmarks/snapshot.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"

#: name -> CLI arguments (before ``--out DIR``); ``{paper}`` is the paper run's output.
JOBS: dict[str, list[str]] = {
    "s_curve_tracking": ["solve", str(PROBLEMS / "s_curve_tracking.yaml"), "--quiet"],
    "s_curve_tracking_tight": ["solve", str(PROBLEMS / "s_curve_tracking_tight.yaml"), "--quiet"],
    "s_curve_tracking_motor": ["solve", str(PROBLEMS / "s_curve_tracking_motor.yaml"), "--quiet"],
    "point_to_point_min_time": [
        "solve", str(PROBLEMS / "point_to_point_min_time.yaml"), "--quiet",
    ],
    "one_zone_energy": ["solve", str(PROBLEMS / "obstacles" / "one_zone_energy.yaml"), "--quiet"],
    "paper": ["paper", "--quiet"],
    "size": ["size", "{paper}", "--motors", str(PROBLEMS / "motors.yaml"), "--no-figures"],
    "export_c": ["export-c", "--no-compile"],
}  # fmt: skip

#: The files hashed in each job's directory (glob patterns).
PATTERNS = ("*.csv", "summary.json", "*.c", "*.h", "Makefile", "CMakeLists.txt")


def _timing(key: str) -> bool:
    """A summary key that holds a duration of the run, not a result."""
    return (key.startswith("t_") and key.endswith("_s")) or key.startswith("wall_")


def _scrub(value: Any, out_dir: str) -> Any:
    """A summary without its timings (``t_*_s``, ``wall_*``) and without the output
    directory's path."""
    if isinstance(value, dict):
        return {k: _scrub(v, out_dir) for k, v in value.items() if not _timing(k)}
    if isinstance(value, list):
        return [_scrub(v, out_dir) for v in value]
    if isinstance(value, str):
        return value.replace(out_dir, "<out>")
    return value


def digest(path: Path, out_dir: Path) -> str:
    """The SHA-256 of a file; of its scrubbed canonical form for ``summary.json``."""
    if path.name == "summary.json":
        data = _scrub(json.loads(path.read_text()), str(out_dir))
        body = json.dumps(data, sort_keys=True, separators=(",", ":")).encode()
    else:
        body = path.read_bytes()
    return hashlib.sha256(body).hexdigest()


def capture(workdir: Path) -> dict[str, dict[str, str]]:
    """Run every job into ``workdir`` and hash its outputs: {job: {file: sha256}}."""
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    exe = [sys.executable, "-m", "sphere_ocp.cli"]
    hashes: dict[str, dict[str, str]] = {}
    for name, args in JOBS.items():
        out = workdir / name
        argv = [a.replace("{paper}", str(workdir / "paper")) for a in args]
        t0 = time.perf_counter()
        proc = subprocess.run([*exe, *argv, "--out", str(out)], env=env, cwd=ROOT,
                              capture_output=True, text=True)  # fmt: skip
        print(f"{name:26s} exit {proc.returncode}  {time.perf_counter() - t0:6.1f} s", flush=True)
        if proc.returncode != 0:
            print(proc.stderr[-2000:], file=sys.stderr)
        files = sorted({p for pat in PATTERNS for p in out.rglob(pat) if p.is_file()})
        hashes[name] = {str(p.relative_to(out)): digest(p, out) for p in files}
        hashes[name]["exit"] = str(proc.returncode)
    return hashes


def compare(before: dict[str, dict[str, str]], after: dict[str, dict[str, str]]) -> int:
    """Print each file as same or DIFFERENT; the number that differ or are missing."""
    bad = 0
    for job in sorted(set(before) | set(after)):
        b, a = before.get(job, {}), after.get(job, {})
        for f in sorted(set(b) | set(a)):
            if f not in a or f not in b:
                state = "MISSING after" if f not in a else "NEW"
            else:
                state = "same" if a[f] == b[f] else "DIFFERENT"
            bad += state != "same"
            print(f"{state:14s} {job}/{f}")
    print(f"{bad} of {sum(len(v) for v in after.values())} differ" if bad else "all same")
    return bad


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    how = ap.add_mutually_exclusive_group(required=True)
    how.add_argument("--write", metavar="FILE", help="store the hashes in FILE (JSON)")
    how.add_argument("--check", metavar="FILE", help="compare with the hashes in FILE")
    ap.add_argument("--workdir", metavar="DIR",
                    help="where the jobs write (default: a temporary one)")  # fmt: skip
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="snapshot-") as tmp:
        workdir = Path(args.workdir or tmp)
        workdir.mkdir(parents=True, exist_ok=True)
        hashes = capture(workdir)
    if args.write:
        Path(args.write).write_text(json.dumps(hashes, indent=1, sort_keys=True) + "\n")
        print(f"wrote {args.write}")
        return 0
    return 1 if compare(json.loads(Path(args.check).read_text()), hashes) else 0


if __name__ == "__main__":
    sys.exit(main())
