"""A method that lives only in the tests: explicit Euler through the generic interface.

It shows that a method is one module plus one registry record: ``tests/test_methods.py``
registers it and runs a prescribed case through the command line. It integrates the
prescribed scene's rotating-frame equations on the coupled (q, q') form with the kernels'
right-hand side (first order; stable only for tiny steps, which is all a test needs).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from hubrod_sweep.kernels import layout
from hubrod_sweep.kernels.rhs import accel
from hubrod_sweep.methods import stepped
from hubrod_sweep.scenes import common
from hubrod_sweep.scenes.outputs import PEAK_NAMES


def integrate(scene: str, inputs: Mapping, model, prm, grid, probe):
    """Explicit Euler from rest on every node interval: (status, samples, peaks, end
    state)."""
    A, b = model.derived()
    nq = probe.shape[1] // 2
    q, qd, acc = np.zeros(nq), np.zeros(nq), np.zeros(nq)
    samples = np.full((grid.tau.size, probe.shape[0]), np.nan)
    peaks = np.zeros(len(PEAK_NAMES))  # (the rows', then the root moment's modulus)
    n_mon = len(common.MONITORED)
    dt = float(inputs["dt"])
    t = 0.0
    for k, t_next in enumerate(grid.nodes):
        while t_next - t > 1e-12:
            h = min(dt, t_next - t)
            accel(layout.PRESCRIBED, t, q, qd, prm, model.M, A, model.a, b, acc)
            q, qd = q + h * qd, qd + h * acc
            t += h
        t = t_next
        row = probe @ np.concatenate([q, qd])
        peaks[:n_mon] = np.maximum(peaks[:n_mon], np.abs(row[:n_mon]))
        peaks[n_mon] = max(peaks[n_mon], float(np.hypot(row[2], row[3])))
        if grid.save_rows[k] >= 0:
            samples[grid.save_rows[k]] = row
    return 0, samples, peaks, np.concatenate([q, qd])


def simulate(scene: str, inputs: Mapping, **options) -> dict:
    """One case of ``scene`` (``stepped.simulate_prescribed``)."""
    return stepped.simulate(integrate, scene, inputs, **options)


def check_step(scene: str, inputs: Mapping, model=None) -> None:
    """No check: the tests choose a tiny step."""
