"""Numba kernels: right-hand sides, modes and fixed-step integrators on plain floats and arrays.

Grouped by method (``rk4``, ``newmark``, ``modal``, ``exponential``); the modules at this
level are what several of them, the scenes or tolerance mode share. Nothing in this
sub-package imports xarray, dask, netCDF4, matplotlib or the API layer of hubrod_sweep;
``tests/test_boundaries.py`` holds that line.
"""
