"""Random cases of either scene, as the tolerance validation draws them (numpy only)."""

from __future__ import annotations

import numpy as np

SAVE_DT = 0.05


def draw(scene: str, rng: np.random.Generator) -> dict:
    """One random case of ``scene`` (log-uniform mass ratio, the rest uniform)."""
    alpha = float(10.0 ** rng.uniform(-1.5, 1.0)) if rng.random() > 0.1 else 0.0
    common = {
        "alpha": alpha,
        "beta": float(rng.uniform(0.1, 1.0)),
        "delta": float(rng.uniform(0.02, 0.3)),
        "save_dt": SAVE_DT,
        "model": "galerkin",
    }
    if scene == "prescribed":
        T = float(rng.uniform(2.0, 15.0))
        return {
            **common,
            "gamma0": float(rng.uniform(0.2, 2.5)),
            "T": T,
            "t_end": float(min(40.0, 3.0 * T + rng.uniform(0.0, 10.0))),
        }
    T = float(rng.uniform(2.0, 10.0))
    return {
        **common,
        "eta_h": float(10.0 ** rng.uniform(0.0, 1.3)),
        "eta_1": 1e-5,
        "E0": float(rng.uniform(0.3, 3.0)),
        "T": T,
        "t_end": float(min(15.0, T + rng.uniform(0.0, 8.0))),
    }


# The run length of every case of a sweep (one time grid): past the spin-down or the pulse.
SWEEP_T_END = {"prescribed": 50.0, "torque": 20.0}


def draw_wide(scene: str, rng: np.random.Generator, t_end: float | None = None) -> dict:
    """A random case of a sweep over a designer's range: the mass anywhere on the rod
    (beta from 0.01), light and heavy hubs (eta_h from 0.2 to 30), mass ratio
    log-uniform; every case runs to ``t_end`` (``SWEEP_T_END`` by default)."""
    case = draw(scene, rng)
    case["beta"] = float(rng.uniform(0.01, 1.0))
    if scene == "torque":
        case["eta_h"] = float(10.0 ** rng.uniform(-0.7, 1.5))
    case["t_end"] = SWEEP_T_END[scene] if t_end is None else t_end
    return case
