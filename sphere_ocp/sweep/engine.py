"""Running a sweep: chains on local processes or a Dask cluster, results written as they come.

Each point is computed by a *point function* ``fn(payload, point, warm) -> (row, warm)``:
``payload`` is what every point shares (picklable), ``warm`` is what the previous
point of the chain handed on (None at a chain's start), ``row`` a flat mapping for
the results table. The engine

* submits the first pending point of every chain, and the next point of a chain
  when its predecessor finishes (so chains run in parallel, points within a chain
  in order);
* keeps the hand-on data in ``warm/<index>.pkl`` (written whole, then renamed into
  place) and then appends the finished row to ``results.csv`` as one line, synced
  to disk, so an interrupted sweep loses nothing that finished and a rerun skips
  what is done;
* pins ``OPENBLAS_NUM_THREADS=1`` in every worker, so a point's numbers never
  depend on how many points run at once;
* leaves Ctrl-C to the parent: local workers ignore SIGINT (a terminal sends it to
  all of them), and the parent stops them when it is interrupted, so the sweep ends
  with one message and resumes from the rows that finished.

What a rerun trusts
-------------------
Every row carries its point's key (:data:`~sphere_ocp.sweep.rows.POINT_HASH`): a
digest of the point's axis values and of the sweep's *settings*, everything else
that determines its result (the caller's, e.g. the problem's content and the files
it names, the robot, the discretisation and the solver settings, see
:func:`sphere_ocp.sweep.points.sweep_settings`, plus a hash of the package's source,
:func:`sphere_ocp.sweep.keys.source_hash`). ``sweep.json`` records the settings by name.

* **A row of other settings is refused, not recomputed.** A rerun whose key differs
  from a stored row's raises :class:`~sphere_ocp.errors.ConfigError` (the CLI's exit
  2) before any work, naming the setting that differs (``discretisation.N is 40
  now, 60 in sweep.json``) or the axis. Results are never mixed, and never
  discarded: rerun with the settings the sweep started with, or use a new
  directory. A rerun with the same settings resumes.
* **A torn row is recomputed.** Every row ends with a checksum of its cells
  (:data:`~sphere_ocp.sweep.rows.ROW_SHA`); a row that fails it (cut mid-write, or
  half a row appended) is left out, with one warning, ``results.csv`` is rewritten
  without it (atomically) and the point is computed again.
* **A torn warm start is recomputed.** Each row records the digest of the warm-start
  file it handed on (:data:`~sphere_ocp.sweep.rows.WARM_SHA`). When a chain resumes
  from a point whose file is missing, truncated or not a pickle, that point is
  computed again (from its own predecessor's), with one warning.

A point counts as failed when its row says it did not solve or did not certify
(:func:`sphere_ocp.sweep.rows.point_failed`); its :data:`~sphere_ocp.sweep.rows.VERDICT`
column says why."""

from __future__ import annotations

import concurrent.futures as cf
import csv
import io
import json
import logging
import multiprocessing
import os
import pickle
import signal
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from sphere_ocp.errors import ConfigError
from sphere_ocp.sweep import keys
from sphere_ocp.sweep.keys import (
    SOURCE_SETTING,
    differing,
    digest,
    point_hash,
    row_checksum,
    settings_digest,
)
from sphere_ocp.sweep.rows import (
    POINT_HASH,
    ROW_SHA,
    VERDICT,
    WARM_SHA,
    point_failed,
    point_verdict,
)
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


def _leave_sigint_to_the_parent() -> None:
    """A local worker's initializer: Ctrl-C is the parent's to handle (it stops the
    workers), not every worker's to print a traceback for."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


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
                max_workers=workers,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_leave_sigint_to_the_parent,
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

    def close(self, abort: bool = False) -> None:
        """Shut the pool down; ``abort`` (an interrupt, an error) first ends the workers
        instead of waiting for the points they are computing."""
        if abort:
            for proc in list((getattr(self._pool, "_processes", None) or {}).values()):
                proc.terminate()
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

    def close(self, abort: bool = False) -> None:
        """Close the client: the scheduler then drops the points nobody waits for."""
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


def _atomic_write(path: Path, data: bytes) -> None:
    """Write ``path`` whole or not at all: a temporary file beside it, synced, renamed."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with tmp.open("wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _csv_text(fields: list[str], rows: Sequence[Mapping[str, Any]], header: bool) -> str:
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=fields, restval="")
    if header:
        w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def _as_text(row: Mapping[str, Any]) -> dict[str, str]:
    """``row`` as it reads back from the file (each value as csv writes it)."""
    line = _csv_text(list(row), [row], header=False)
    return dict(zip(row, next(csv.reader(io.StringIO(line, newline=""))), strict=True))


@dataclass
class _Stored:
    """What ``results.csv`` holds: its columns, its intact rows by index, what was torn."""

    fields: list[str] = field(default_factory=list)
    rows: dict[int, dict[str, str]] = field(default_factory=dict)
    torn: list[str] = field(default_factory=list)
    clean: bool = True  # ends with a whole line, nothing to drop


def _read_results(path: Path) -> _Stored:
    """The intact rows of ``path``; a record whose checksum fails (cut mid-write, or
    half a row appended) is listed in ``torn`` and left out."""
    if not path.is_file():
        return _Stored()
    text = path.read_bytes().decode("utf-8", errors="replace")
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        header = next(reader)
    except (StopIteration, csv.Error):
        header = []
    records: list[list[str]] = []
    torn: list[str] = []
    while True:
        try:
            records.append(next(reader))
        except StopIteration:
            break
        except csv.Error:
            torn.append(f"an unreadable record after line {len(records) + 1}")
            break
    if not records:  # nothing, or a header cut before its first row was whole
        return _Stored(clean=not text)
    if "index" not in header:
        raise ConfigError("not a sweep results table (no index column)", file=str(path))
    if ROW_SHA not in header or POINT_HASH not in header:
        raise ConfigError(
            f"written by an older sphere_ocp, without the {POINT_HASH} and {ROW_SHA} columns "
            "that tell whether a row belongs to this sweep; use a new --out directory",
            file=str(path),
        )
    stored = _Stored(fields=header, torn=torn)
    for line, rec in enumerate(records, start=2):
        if not rec:
            stored.clean = False  # a blank line
            continue
        row = dict(zip(header, rec + [""] * (len(header) - len(rec)), strict=False))
        idx_text = row.get("index", "")
        if len(rec) > len(header) or row_checksum(row, ROW_SHA) != row.get(ROW_SHA):
            stored.torn.append(f"line {line} (index {idx_text or '?'})")
            continue
        try:
            idx = int(idx_text)
        except ValueError:
            raise ConfigError(f"line {line}: expected an integer index, got {idx_text!r}",
                              file=str(path), key="index") from None  # fmt: skip
        if idx in stored.rows:
            stored.clean = False  # a second copy of a row is dropped
            continue
        stored.rows[idx] = row
    stored.clean = stored.clean and not stored.torn and text.endswith("\n")
    return stored


def _old_settings(out: Path) -> dict[str, str] | None:
    try:
        settings = json.loads((out / META_JSON).read_text())["settings"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return settings if isinstance(settings, dict) else None


def _check_keys(
    stored: _Stored, points: list[SweepPoint], settings: dict[str, str], out: Path
) -> None:
    """Refuse a results table with a row of another sweep, naming what differs."""
    hashes = {p.index: point_hash(settings, p.values) for p in points}
    for idx, row in stored.rows.items():
        if row.get(POINT_HASH) == hashes.get(idx):
            continue
        key: str | None = "axes"
        if idx not in hashes:
            why = f"row {idx} belongs to another sweep (this one has {len(points)} points)"
        elif row.get("point_key") != points[idx].key:
            why = (f"row {idx} belongs to another sweep: its point is {row.get('point_key')}, "
                   f"this sweep's is {points[idx].key}")  # fmt: skip
        else:
            old = _old_settings(out)
            diff = [] if old is None else differing(old, settings)
            if old is not None and diff:
                key = diff[0]
                was, now = old.get(key, "absent"), settings.get(key, "absent")
                more = f" (and {len(diff) - 1} more: {', '.join(diff[1:4])})" if diff[1:] else ""
                why = (f"row {idx} was computed with other settings: {key} is {now} now, "
                       f"{was} in {META_JSON}{more}")  # fmt: skip
            else:
                key = POINT_HASH
                why = (f"row {idx} was computed with other settings ({META_JSON}, which names "
                       "them, does not match the rows)")  # fmt: skip
        raise ConfigError(
            f"{why}; a sweep resumes only with the settings it started with: rerun with "
            "those, or use a new --out directory",
            file=str(out / RESULTS_CSV),
            key=key,
        )


class _Writer:
    """Appends rows to results.csv, each as one write of one line, synced, ending with its
    checksum. A row with columns the file lacks (the first row may be a failed point's,
    with fewer) rewrites the file, atomically, with the union of columns."""

    def __init__(self, path: Path, stored: _Stored, keep: dict[int, dict]):
        self.path = path
        self.fields: list[str] = list(stored.fields) if keep else []
        if not keep:
            path.unlink(missing_ok=True)
        elif len(keep) < len(stored.rows) or not stored.clean:
            self._rewrite(list(keep.values()))

    def _rewrite(self, rows: list[dict]) -> None:
        _atomic_write(self.path, _csv_text(self.fields, rows, header=True).encode())

    def _widen(self, extra: list[str]) -> None:
        with self.path.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
        self.fields = [*self.fields, *extra]
        self._rewrite(rows)

    def write(self, row: dict) -> None:
        """Append ``row`` (its last column is its checksum)."""
        new = not self.fields
        if new:
            self.fields = list(row)
        extra = [k for k in row if k not in self.fields]
        if extra:
            self._widen(extra)
        data = _csv_text(self.fields, [row], header=new).encode()
        with self.path.open("ab") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())


def _warm_path(out: Path, index: int) -> Path:
    return out / "warm" / f"{index}.pkl"


def _stored_warm(out: Path, row: Mapping[str, str]) -> tuple[bool, Any]:
    """``(intact, warm)`` of a done row's warm-start file: its digest must be the one
    the row recorded, and it must unpickle."""
    sha = row.get(WARM_SHA, "")
    if not sha:
        return True, None  # the point handed nothing on (it raised)
    try:
        data = _warm_path(out, int(row["index"])).read_bytes()
        if digest(data) != sha:
            return False, None
        return True, pickle.loads(data)
    except Exception:  # missing, unreadable or not a pickle: recompute the point
        return False, None


def run_sweep(
    spec: SweepSpec,
    out_dir: str | Path,
    fn: PointFn,
    payload: Any,
    *,
    workers: int = 1,
    scheduler: str | None = None,
    progress: Progress | None = None,
    settings: Mapping[str, str] | None = None,
    meta: Mapping[str, Any] | None = None,
) -> SweepRun:
    """Run (or resume) ``spec`` into ``out_dir``; see the module docstring.

    Parameters
    ----------
    spec : SweepSpec
        The grid.
    out_dir : path
        Where ``results.csv``, ``sweep.json`` and ``warm/`` go; a rerun resumes it.
    fn : callable
        The point function ``fn(payload, point, warm) -> (row, warm)``.
    payload : object
        What every point shares (picklable).
    workers : int
        Local worker processes (ignored with ``scheduler``).
    scheduler : str, optional
        A Dask scheduler's address.
    progress : callable, optional
        ``progress(done, total, elapsed_s, eta_s)`` after each point.
    settings : mapping of str to str, optional
        Everything besides the axis values that determines a point's result, by name
        (see :mod:`sphere_ocp.sweep.keys`); the package's source hash is added.
    meta : mapping, optional
        More entries of ``sweep.json`` (e.g. the robot).

    Raises
    ------
    ConfigError
        ``out_dir`` holds a row of another sweep, or computed with other settings; the
        message names the setting that differs.
    """
    out = Path(out_dir)
    (out / "warm").mkdir(parents=True, exist_ok=True)
    for tmp in (*out.glob(".*.tmp"), *(out / "warm").glob(".*.tmp")):
        tmp.unlink(missing_ok=True)  # left by a run killed while writing
    points = spec.points()
    full_settings = {**(settings or {}), SOURCE_SETTING: keys.source_hash()}
    hashes = {p.index: point_hash(full_settings, p.values) for p in points}
    stored = _read_results(out / RESULTS_CSV)
    _check_keys(stored, points, full_settings, out)
    done: dict[int, dict] = dict(stored.rows)

    by_chain: dict[int, list[SweepPoint]] = {}
    for p in points:
        by_chain.setdefault(p.chain, []).append(p)

    def first_pending(chain: list[SweepPoint], start: int = 0) -> int | None:
        for i in range(start, len(chain)):
            if chain[i].index not in done:
                return i
        return None

    # where each chain resumes, and the warm start it resumes from; a done point whose
    # warm-start file is torn is computed again (so is its predecessor's, if need be)
    starts: dict[int, tuple[int, Any]] = {}
    bad_warm: list[int] = []
    for c, chain in by_chain.items():
        while (i := first_pending(chain)) is not None:
            if i == 0:
                starts[c] = (0, None)
                break
            intact, warm = _stored_warm(out, done[chain[i - 1].index])
            if intact:
                starts[c] = (i, warm)
                break
            bad_warm.append(chain[i - 1].index)
            del done[chain[i - 1].index]
    if stored.torn:
        log.warning("%s: %d torn row(s) left out, to be computed again: %s",
                    out / RESULTS_CSV, len(stored.torn), ", ".join(stored.torn))  # fmt: skip
    if bad_warm:
        log.warning("%s: the warm-start file(s) of point(s) %s are missing, torn or not "
                    "readable; those points are computed again", out / "warm",
                    ", ".join(map(str, sorted(bad_warm))))  # fmt: skip
    writer = _Writer(out / RESULTS_CSV, stored, done)
    meta_out = {
        "name": spec.name,
        "source": spec.source,
        "problem_file": str(spec.problem_file),
        "motors_file": None if spec.motors_file is None else str(spec.motors_file),
        "axes": [{"name": a.name, "unit": a.unit, "values": list(a.values)} for a in spec.axes],
        "overrides": dict(spec.overrides),
        "points": len(points),
        "chains": len(by_chain),
        **(meta or {}),
        "settings_key": settings_digest(full_settings),
        "settings": full_settings,
    }
    _atomic_write(out / META_JSON, (json.dumps(meta_out, indent=2) + "\n").encode())

    backend = DaskBackend(scheduler) if scheduler else LocalBackend(workers)
    t0 = time.perf_counter()
    total, n_done = len(points), len(done)
    computed = failed = 0
    busy: dict[Any, tuple[int, int]] = {}
    finished = False
    try:
        for c, (i, prev) in starts.items():
            busy[backend.submit(fn, payload, by_chain[c][i], prev)] = (c, i)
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
            # the warm start first: a row on disk means its warm start is there too
            wpath = _warm_path(out, point.index)
            if warm is not None:
                data = pickle.dumps(warm)
                _atomic_write(wpath, data)
                warm_sha = digest(data)
            else:
                wpath.unlink(missing_ok=True)
                warm_sha = ""
            full = {"index": point.index, "point_key": point.key, POINT_HASH: hashes[point.index],
                    **point.as_dict(), **row, "point_wall_s": secs,
                    VERDICT: point_verdict(row), WARM_SHA: warm_sha}  # fmt: skip
            full[ROW_SHA] = row_checksum(_as_text(full), ROW_SHA)
            writer.write(full)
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
        finished = True
    finally:
        backend.close(abort=not finished)
    rows = [done[p.index] for p in points]
    return SweepRun(
        rows=rows,
        out_dir=out,
        wall_s=time.perf_counter() - t0,
        computed=computed,
        skipped=total - computed,
        failed=failed,
        workers=backend.workers,
        meta=meta_out,
    )
