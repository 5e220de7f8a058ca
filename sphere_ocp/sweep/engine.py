"""Running a sweep: chains on local processes or a Dask cluster, results written as they come.

Each point is computed by a *point function* ``fn(payload, point, warm) -> (row, warm)``:
``payload`` is what every point shares (picklable), ``warm`` is what the previous
point of the chain handed on (None at a chain's start), ``row`` a flat mapping for
the results table. The engine

* submits the first pending point of every chain, and the next point of a chain
  when its predecessor finishes (so chains run in parallel, points within a chain
  in order);
* appends each finished row to ``results.csv`` at once (flushed to disk) and keeps
  the hand-on data in ``warm/<index>.pkl``, so an interrupted sweep loses nothing
  that finished and a rerun skips what is done;
* pins ``OPENBLAS_NUM_THREADS=1`` in every worker, so a point's numbers never
  depend on how many points run at once.

A point counts as failed when its row says it did not solve or did not certify
(:func:`sphere_ocp.sweep.rows.point_failed`).
"""

from __future__ import annotations

import concurrent.futures as cf
import csv
import json
import logging
import multiprocessing
import os
import pickle
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sphere_ocp.errors import ConfigError
from sphere_ocp.sweep.rows import point_failed
from sphere_ocp.sweep.spec import SweepPoint, SweepSpec

log = logging.getLogger(__name__)

RESULTS_CSV = "results.csv"
META_JSON = "sweep.json"
PointFn = Callable[[Any, SweepPoint, Any], tuple[dict, Any]]
Progress = Callable[[int, int, float, float | None], None]

_PIN = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def casadi_blas():
    """CasADi's bundled OpenBLAS (the one IPOPT's MUMPS uses), or None if absent."""
    import ctypes

    import casadi

    lib = Path(casadi.__file__).parent / "libcasadi-tp-openblas.so"
    try:
        return ctypes.CDLL(str(lib)) if lib.exists() else None
    except OSError:
        return None


def pin_blas() -> None:
    """One BLAS thread: through the environment (for libraries not loaded yet) and
    through OpenBLAS's own call (for CasADi's, which a Dask worker may have loaded)."""
    os.environ.update(_PIN)
    blas = casadi_blas()
    if blas is not None:
        blas.openblas_set_num_threads(1)


def _pinned_call(fn: PointFn, payload, point: SweepPoint, warm) -> tuple[dict, Any, float]:
    """Run one point in a worker with single-threaded BLAS; returns (row, warm, seconds)."""
    pin_blas()
    t0 = time.perf_counter()
    row, warm_out = fn(payload, point, warm)
    return row, warm_out, time.perf_counter() - t0


def _worker_pid(_: int) -> int:
    return os.getpid()


class LocalBackend:
    """``workers`` local processes (spawned, BLAS pinned to one thread)."""

    def __init__(self, workers: int):
        if workers < 1:
            raise ConfigError(f"expected at least 1 worker, got {workers}", key="--workers")
        self.workers = workers
        saved = {k: os.environ.get(k) for k in _PIN}
        os.environ.update(_PIN)  # inherited by the spawned workers before they load BLAS
        try:
            self._pool = cf.ProcessPoolExecutor(
                max_workers=workers, mp_context=multiprocessing.get_context("spawn")
            )
            # start the workers now, while the environment is pinned
            list(self._pool.map(_worker_pid, range(workers)))
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
        self._pending: set[cf.Future] = set()

    def submit(self, *args) -> cf.Future:
        fut = self._pool.submit(_pinned_call, *args)
        self._pending.add(fut)
        return fut

    def next_done(self) -> cf.Future:
        done, _ = cf.wait(self._pending, return_when=cf.FIRST_COMPLETED)
        fut = min(done, key=id)
        self._pending.discard(fut)
        return fut

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class DaskBackend:
    """A Dask ``distributed`` scheduler at ``address`` (optional extra ``cluster``)."""

    def __init__(self, address: str):
        try:
            from distributed import Client, as_completed
        except ImportError:
            raise ConfigError(
                "--scheduler needs dask.distributed: pip install 'sphere_ocp[cluster]'",
                key="--scheduler",
            ) from None
        self._client = Client(address, timeout="20s")
        self._ac = as_completed()
        self.workers = len(self._client.scheduler_info().get("workers", {})) or 1

    def submit(self, *args):
        fut = self._client.submit(_pinned_call, *args, pure=False)
        self._ac.add(fut)
        return fut

    def next_done(self):
        return next(self._ac)

    def close(self) -> None:
        self._client.close()


@dataclass
class SweepRun:
    """What a sweep produced: every row (done earlier or now), timings, skipped points."""

    rows: list[dict]
    out_dir: Path
    wall_s: float
    computed: int
    skipped: int
    failed: int
    workers: int
    meta: dict = field(default_factory=dict)


def _read_done(path: Path, points: list[SweepPoint]) -> dict[int, dict]:
    if not path.is_file():
        return {}
    keys = {p.index: p.key for p in points}
    done = {}
    with path.open(newline="") as fh:
        for row in csv.DictReader(fh):
            try:
                idx = int(row["index"])
            except (KeyError, ValueError):
                raise ConfigError("not a sweep results table", file=str(path)) from None
            if keys.get(idx) != row.get("point_key"):
                raise ConfigError(
                    f"row {idx} belongs to another sweep (its point differs); "
                    "use a new --out directory",
                    file=str(path),
                )
            done[idx] = row
    return done


class _Writer:
    """Appends rows to results.csv. A row with columns the file lacks (the first row
    may be a failed point's, with fewer) rewrites the file with the union of columns."""

    def __init__(self, path: Path, existing: dict[int, dict]):
        self.path = path
        self.fields: list[str] = []  # empty until the header is known
        if existing:
            with path.open(newline="") as fh:
                self.fields = next(csv.reader(fh))

    def _widen(self, extra: list[str]) -> None:
        with self.path.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
        self.fields = [*self.fields, *extra]
        tmp = self.path.with_name(self.path.name + ".tmp")
        with tmp.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=self.fields, restval="")
            w.writeheader()
            w.writerows(rows)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.path)

    def write(self, row: dict) -> None:
        new = not self.fields
        if new:
            self.fields = list(row)
        extra = [k for k in row if k not in self.fields]
        if extra:
            self._widen(extra)
        with self.path.open("a", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=self.fields, restval="")
            if new:
                w.writeheader()
            w.writerow(row)
            fh.flush()
            os.fsync(fh.fileno())


def run_sweep(
    spec: SweepSpec,
    out_dir: str | Path,
    fn: PointFn,
    payload: Any,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    progress: Progress | None = None,
) -> SweepRun:
    """Run (or resume) ``spec`` into ``out_dir``; see the module docstring."""
    out = Path(out_dir)
    (out / "warm").mkdir(parents=True, exist_ok=True)
    points = spec.points()
    done = _read_done(out / RESULTS_CSV, points)
    writer = _Writer(out / RESULTS_CSV, done)
    meta = {
        "name": spec.name,
        "source": spec.source,
        "problem_file": str(spec.problem_file),
        "motors_file": None if spec.motors_file is None else str(spec.motors_file),
        "axes": [{"name": a.name, "unit": a.unit, "values": list(a.values)} for a in spec.axes],
        "overrides": dict(spec.overrides),
        "points": len(points),
        "chains": len({p.chain for p in points}),
    }
    (out / META_JSON).write_text(json.dumps(meta, indent=2) + "\n")

    by_chain: dict[int, list[SweepPoint]] = {}
    for p in points:
        by_chain.setdefault(p.chain, []).append(p)

    def warm_of(p: SweepPoint):
        f = out / "warm" / f"{p.index}.pkl"
        return pickle.loads(f.read_bytes()) if f.is_file() else None

    def first_pending(chain: list[SweepPoint], start: int = 0) -> int | None:
        for i in range(start, len(chain)):
            if chain[i].index not in done:
                return i
        return None

    backend = DaskBackend(scheduler) if scheduler else LocalBackend(workers)
    t0 = time.perf_counter()
    total, n_done = len(points), len(done)
    computed = failed = 0
    busy: dict[Any, tuple[int, int]] = {}
    try:
        for c, chain in by_chain.items():
            i = first_pending(chain)
            if i is not None:
                prev = warm_of(chain[i - 1]) if i > 0 else None
                busy[backend.submit(fn, payload, chain[i], prev)] = (c, i)
        if progress:
            progress(n_done, total, 0.0, None)
        while busy:
            fut = backend.next_done()
            c, i = busy.pop(fut)
            point = by_chain[c][i]
            try:
                row, warm, secs = fut.result()
            except Exception as exc:  # a worker crash must not lose the other points
                log.error("point %d failed: %s", point.index, exc)
                row, warm, secs = {"success": False, "status": f"error: {exc}"}, None, 0.0
            full = {"index": point.index, "point_key": point.key, **point.as_dict(), **row,
                    "point_wall_s": secs}  # fmt: skip
            writer.write(full)
            if warm is not None:
                (out / "warm" / f"{point.index}.pkl").write_bytes(pickle.dumps(warm))
            done[point.index] = full
            n_done += 1
            computed += 1
            failed += point_failed(row)
            nxt = first_pending(by_chain[c], i + 1)
            if nxt is not None:
                busy[backend.submit(fn, payload, by_chain[c][nxt], warm)] = (c, nxt)
            if progress:
                elapsed = time.perf_counter() - t0
                eta = elapsed / computed * (total - n_done) if computed else None
                progress(n_done, total, elapsed, eta)
    finally:
        backend.close()
    rows = [done[p.index] for p in points]
    return SweepRun(
        rows=rows,
        out_dir=out,
        wall_s=time.perf_counter() - t0,
        computed=computed,
        skipped=total - computed,
        failed=failed,
        workers=backend.workers,
        meta=meta,
    )
