"""What a sweep's row says about its point: solved and certified, or failed, and why.

A row is a flat mapping, as a point function returns it or as ``results.csv`` reads
back (every value a string then). A point has *failed* when its solver did not
converge (``success`` false) or when its plan did not certify
(``certificate_passed`` false); either way no motor is recommended for it.
``failed_criteria`` names the certificate's failed criteria (space separated); rows
written before that column existed read as ``""`` there, and still fail on
``certificate_passed``.

The engine adds its own columns to every row: :data:`VERDICT`, :data:`POINT_HASH`,
:data:`WARM_SHA` and, last, :data:`ROW_SHA`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

FAILED_CRITERIA = "failed_criteria"
"""The row's column naming the certificate's failed criteria, space separated."""


def _false(value: Any) -> bool:
    return value is False or str(value).strip().lower() in ("false", "0")


def _true(value: Any) -> bool:
    return value is True or str(value).strip().lower() in ("true", "1")


def solved(row: Mapping[str, Any]) -> bool:
    """The solver converged at this point."""
    return _true(row.get("success"))


def certificate_failed(row: Mapping[str, Any]) -> bool:
    """The point's plan was certified and the certificate did not pass (a row without
    a certificate, e.g. a toy point's, has not failed one)."""
    return _false(row.get("certificate_passed"))


def point_failed(row: Mapping[str, Any]) -> bool:
    """The point did not solve, or its plan did not certify."""
    return not solved(row) or certificate_failed(row)


def point_verdict(row: Mapping[str, Any]) -> str:
    """``"ok"``, ``"solve failed (STATUS)"`` or ``"certificate failed"`` with the failed
    criteria, e.g. ``"certificate failed: quat_norm_error"``."""
    if not solved(row):
        return f"solve failed ({row.get('status', '')})"
    if certificate_failed(row):
        names = str(row.get(FAILED_CRITERIA) or "").split()
        return "certificate failed" + (f": {', '.join(names)}" if names else "")
    return "ok"


# -------------------------------------------------------------- the engine's own columns
VERDICT = "verdict"
"""The row's column with :func:`point_verdict` (``"ok"`` or why the point failed)."""
POINT_HASH = "point_hash"
"""The row's column with the point's key (:func:`sphere_ocp.sweep.keys.point_hash`)."""
WARM_SHA = "warm_sha256"
"""The row's column with the digest of the warm-start file it handed on (empty if none)."""
ROW_SHA = "row_sha256"
"""The row's column with the checksum of its other cells (see ``keys.row_checksum``)."""
