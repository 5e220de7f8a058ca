"""Result files: the 100 Hz grid of a plan's CSV, also with a free final time."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from sphere_ocp.ocp.solving.sampling import sample_times


@pytest.mark.parametrize(
    "T, rows", [(10.0, 1001), (1.005, 102), (3.456, 347), (1.00000000485, 101), (2.0, 201)]
)
def test_rows_on_the_100_hz_grid_with_both_ends(T, rows):
    t = sample_times(SimpleNamespace(t=np.array([0.0, T]), final_time=T))
    assert len(t) == rows and t[0] == 0.0 and t[-1] == T
    np.testing.assert_allclose(t[:-1], np.arange(rows - 1) * 0.01, atol=1e-12)
    assert 0 < t[-1] - t[-2] <= 0.01 + 1e-6  # the end snaps onto the grid within 1 us
