"""Small study dicts shared by the sweep-engine tests (grid, sweep, dataset, netcdf, api, cli).

Runs are kept short (t_end of a few time units) so that the whole set stays fast.
"""

from __future__ import annotations

import copy

import numpy as np

# A short prescribed run: spin-up and part of the steady phase.
PRESCRIBED = {
    "study": {"name": "small", "scene": "prescribed"},
    "system": {"alpha": 0.1, "beta": 1.0, "delta": 0.1, "N": 4},
    "motion": {"gamma0": 0.2, "T": 2.0},
    "time": {"t_end": 3.0, "dt": 0.01, "save_dt": 0.05, "integrator": "rk4"},
}

# A short torque run.
TORQUE = {
    "study": {"name": "small_torque", "scene": "torque"},
    "system": {"alpha": 0.5, "beta": 1.0, "delta": 0.05, "eta_h": 20.0, "N": 3},
    "torque": {"E0": 1.0, "T": 2.0},
    "time": {"t_end": 3.0, "dt": 0.01, "save_dt": 0.05},
}

# A modes study.
MODES = {
    "study": {"name": "small_modes", "scene": "modes"},
    "system": {"alpha": 0.1, "beta": 1.0, "N": 6},
    "modes": {"gamma": 0.5, "count": 4},
}


def study(base: dict, sweep: dict | None = None, **sections: dict) -> dict:
    """A copy of ``base`` with ``sections`` merged in (by table) and a ``[sweep]`` table."""
    out = copy.deepcopy(base)
    for name, table in sections.items():
        out.setdefault(name, {}).update(table)
    if sweep:
        out["sweep"] = dict(sweep)
    return out


def assert_same_arrays(a, b) -> None:
    """Every variable and coordinate of two Datasets equal bit for bit (NaN equal to NaN)."""
    assert set(a.variables) == set(b.variables)
    for name in a.variables:
        x, y = a[name].values, b[name].values
        assert x.dtype == y.dtype, name
        if x.dtype.kind == "f":
            assert np.array_equal(x, y, equal_nan=True), name
            # bit for bit, including signed zeros and NaN payloads
            bits = [np.ascontiguousarray(v).view(np.uint64) for v in (x, y)]
            assert np.array_equal(*bits), name
        else:
            assert np.array_equal(x, y), name
