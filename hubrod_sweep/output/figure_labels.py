"""What the figures call the inputs: their symbols, and a Dataset's swept dimensions."""

from __future__ import annotations

import numpy as np
import xarray as xr

SYMBOLS = {
    "alpha": r"\alpha",
    "beta": r"\beta",
    "delta": r"\delta",
    "gamma0": r"\gamma_0",
    "gamma": r"\gamma",
    "eta_h": r"\eta_H",
    "eta_1": r"\eta_1",
    "E0": r"\bar E_0",
}


def swept(ds: xr.Dataset, tail: tuple[str, ...]) -> list[str]:
    """The Dataset's swept dimensions (those of ``status``) without ``tail``."""
    return [d for d in ds["status"].dims if d not in tail]


def symbol(name: str) -> str:
    """An input's symbol in math text, or its name."""
    return f"${SYMBOLS[name]}$" if name in SYMBOLS else name


def value_label(name: str, value) -> str:
    """``symbol = value`` of one case's input, for legends and titles."""
    sym = SYMBOLS.get(name)
    if isinstance(value, float | np.floating):
        value = f"{value:g}"
    return f"${sym}$ = {value}" if sym else f"{name} = {value}"
