"""Outputs: figures, text and HTML reports, CSV and NetCDF export.

Internal: not part of the public API (see :mod:`hte_sweep`).
"""
