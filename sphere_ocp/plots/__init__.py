"""Figures. Everything here reads results; nothing builds them.

No module selects a matplotlib backend or uses pyplot: figures are
:class:`matplotlib.figure.Figure` objects drawn by Agg
(:mod:`sphere_ocp.plots.figures`).
"""
