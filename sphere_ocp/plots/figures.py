"""Figures without pyplot: nothing here selects a matplotlib backend.

Every figure of the package is a :class:`matplotlib.figure.Figure` with an Agg
canvas of its own, so saving a PNG works whatever backend pyplot uses (or none),
and no figure enters pyplot's registry: there is nothing to close.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure


def new_figure(**kwargs: Any) -> Figure:
    """A :class:`~matplotlib.figure.Figure` (keyword arguments as its constructor's) drawn
    by Agg."""
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def save(fig: Figure, path: str | Path, *, dpi: float = 110, tight: bool = True) -> Path:
    """Lay ``fig`` out (``tight``), save it to ``path`` and return the path."""
    if tight:
        fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    return path
