"""Figures. Everything here reads results; nothing builds them.

The non-interactive Agg backend is used; every figure is closed after saving.
"""
