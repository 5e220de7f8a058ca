"""Detection of the coordinate singularities (never let them turn into inf/NaN)."""

from __future__ import annotations

import numpy as np

from sphere_ocp.errors import SingularityError

#: Smallest |cos| of q5 (shell) or q2 (platform) a run may reach [-].
COS_MARGIN = 2e-2


def check_margin(t: np.ndarray, cos_values: np.ndarray, what: str, hint: str) -> None:
    """Raise :class:`SingularityError` at the first sample where ``|cos| < COS_MARGIN``.

    Parameters
    ----------
    t : array (n,)
        Sample times [s].
    cos_values : array (n,)
        The cosine whose zero is singular.
    what : str
        Name of the angle, e.g. ``"cos(q5)"``.
    hint : str
        What the user can do about it.
    """
    bad = ~np.isfinite(cos_values) | (np.abs(cos_values) < COS_MARGIN)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise SingularityError(
            f"{what} = {cos_values[k]:.3g} at t = {t[k]:.3f} s: the coordinates are singular "
            f"there (|{what}| < {COS_MARGIN}); {hint}"
        )
