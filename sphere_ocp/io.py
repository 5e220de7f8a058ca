"""Writing results: CSV with ``name [unit]`` headers, JSON summaries.

No NaN reaches an output silently: a CSV with a non-finite value is written
only if the caller says why (``allow_nonfinite``), and JSON turns NaN/inf
into ``null``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

Column = tuple[str, str, np.ndarray]


def write_csv(path: str | Path, columns: Sequence[Column], *, allow_nonfinite: bool = False):
    """Write columns ``(name, unit, values)`` as CSV with a ``name [unit]`` header.

    Raises
    ------
    ValueError
        On columns of unequal length, or non-finite values unless ``allow_nonfinite``.
    """
    path = Path(path)
    data = [np.asarray(c[2], dtype=float).ravel() for c in columns]
    n = {len(d) for d in data}
    if len(n) != 1:
        raise ValueError(f"columns of unequal length: {sorted(n)}")
    mat = np.column_stack(data)
    if not allow_nonfinite and not np.all(np.isfinite(mat)):
        bad = [columns[j][0] for j in range(mat.shape[1]) if not np.all(np.isfinite(mat[:, j]))]
        raise ValueError(f"non-finite values in columns {bad} of {path}")
    header = ",".join(f"{name} [{unit}]" for name, unit, _ in columns)
    np.savetxt(path, mat, delimiter=",", header=header, comments="", fmt="%.12g")
    return path


def read_csv(path: str | Path, *, allow_nonfinite: bool = False) -> dict[str, np.ndarray]:
    """Read a CSV written by :func:`write_csv`; keys are the bare names (no unit).

    The file must be UTF-8; a byte-order mark before the header (as spreadsheets
    write) is dropped.

    Parameters
    ----------
    path : path-like
    allow_nonfinite : bool
        Accept NaN and inf (the last iterate of a result marked failed may hold them).

    Raises
    ------
    ValueError
        If the file is not UTF-8, has no data rows, a row of another length, a cell
        that is not a number, or (unless ``allow_nonfinite``) a NaN or inf; the
        message names the file, and for a bad value its row (1 = the first data row,
        line 2) and column.
    """
    path = Path(path)
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise ValueError(
            f"{path}: not UTF-8 text: byte 0x{raw[exc.start]:02x} on line {line} is not UTF-8"
        ) from None
    lines = text.splitlines()
    header = lines[0].strip().split(",") if lines else [""]
    rows = lines[1:]
    if not any(line.strip() for line in rows):
        raise ValueError(f"{path}: no data rows after the header")
    mat = np.loadtxt(rows, delimiter=",", ndmin=2)
    names = [h.split(" [")[0].strip() for h in header]
    if mat.shape[1] != len(names):
        raise ValueError(f"{path}: header has {len(names)} columns, data has {mat.shape[1]}")
    if not allow_nonfinite:
        bad = np.argwhere(~np.isfinite(mat))
        if bad.size:
            i, j = (int(v) for v in bad[0])
            raise ValueError(
                f"{path}: row {i + 1} (line {i + 2}), column '{header[j].strip()}': expected a "
                f"finite number, got {float(mat[i, j])!r}"
            )
    return {n: mat[:, i] for i, n in enumerate(names)}


def _clean(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        f = float(obj)
        return f if math.isfinite(f) else None
    return obj


def write_json(path: str | Path, data: dict) -> Path:
    """Write ``data`` as indented JSON; numpy types converted, NaN/inf become null."""
    path = Path(path)
    path.write_text(json.dumps(_clean(data), indent=2) + "\n", encoding="utf-8")
    return path


def wheel_peaks(tau: np.ndarray, speed: np.ndarray) -> dict[str, list[float]]:
    """The summary keys common to every run: per-wheel peaks for wheels 7, 8, 9."""
    power = tau * speed
    return {
        "max_abs_tau_Nm": np.max(np.abs(tau), axis=0).tolist(),
        "max_abs_speed_rad_s": np.max(np.abs(speed), axis=0).tolist(),
        "max_abs_power_W": np.max(np.abs(power), axis=0).tolist(),
    }
