"""Numba kernels: right-hand sides and fixed-step integrators on plain floats and arrays.

Nothing in this sub-package imports xarray, dask, netCDF4, matplotlib or the API layer of
hubrod_sweep; ``tests/test_boundaries.py`` holds that line.
"""
