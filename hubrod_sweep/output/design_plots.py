"""Figures of a design space: maps of a summary over two swept inputs, scatter matrices of a
sample's summaries, and bar charts of a sensitivity file (``plot.draw`` chooses them)."""

from __future__ import annotations

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import xarray as xr
from matplotlib import ticker

from hubrod_sweep.kernels import status as status_codes
from hubrod_sweep.output.figure_labels import SYMBOLS, swept, symbol, value_label

# The ``content`` attribute of a file of Sobol indices (``analysis.sensitivity.CONTENT``).
SENSITIVITY_CONTENT = "Sobol sensitivity indices"


def sensitivity_bars(ds: xr.Dataset) -> plt.Figure:
    """One panel per output: each input's first-order and total Sobol index with its
    bootstrap interval (at the first point of any other dimension)."""
    rest = {d: 0 for d in ds["S1"].dims if d not in ("output", "input")}
    point = ds.isel(rest)
    outputs, inputs = list(point["output"].values), list(point["input"].values)
    fig, axes = plt.subplots(1, len(outputs), figsize=(1.2 + 2.6 * len(outputs), 3.8),
                             squeeze=False, sharey=True, layout="constrained")  # fmt: skip
    x = np.arange(len(inputs))
    for ax, name in zip(axes[0], outputs, strict=True):
        r = point.sel(output=name)
        for k, (index, colour) in enumerate((("S1", "tab:blue"), ("ST", "tab:orange"))):
            value = r[index].values
            err = np.abs(np.stack([value - r[f"{index}_low"].values,
                                   r[f"{index}_high"].values - value]))  # fmt: skip
            ax.bar(x + (k - 0.5) * 0.38, value, 0.38, yerr=err, color=colour, capsize=3,
                   label="first order" if index == "S1" else "total")  # fmt: skip
        ax.set_xticks(x, [f"${SYMBOLS[i]}$" if i in SYMBOLS else i for i in inputs])
        ax.set_title(name, fontsize=9)
        ax.axhline(0.0, color="k", lw=0.6)
    axes[0][0].set_ylabel("Sobol index")
    axes[0][0].legend(fontsize=7)
    where = ", ".join(value_label(d, point[d].item()) for d in rest)
    if where:
        fig.suptitle(where, fontsize=9)
    return fig


def map_names(ds: xr.Dataset) -> list[str]:
    """The real-valued summaries over exactly two numeric swept inputs (none otherwise)."""
    dims = swept(ds, ())
    if len(dims) != 2 or any(ds.sizes[d] < 2 or ds[d].dtype.kind not in "if" for d in dims):
        return []
    return [v for v in ds.data_vars
            if set(ds[v].dims) == set(dims) and ds[v].dtype.kind == "f"]  # fmt: skip


def design_map(ds: xr.Dataset, name: str, ax) -> None:
    """Filled contours of summary ``name`` over the two swept inputs; the cases beyond the
    linear model's range (status LINEAR_LIMIT) hatched, failed cases (numbers unusable)
    marked with a cross."""
    x_dim, y_dim = swept(ds, ())
    values = ds[name].transpose(y_dim, x_dim)
    status = ds["status"].transpose(y_dim, x_dim).values
    x, y = ds[x_dim].values, ds[y_dim].values
    levels = _map_levels(values.values)
    filled = ax.contourf(x, y, values.values, cmap="viridis", **levels)
    bar = ax.figure.colorbar(filled, ax=ax)
    if "norm" in levels:  # ticks at the powers of ten, not at the levels
        bar.locator = matplotlib.ticker.LogLocator()
        bar.formatter = matplotlib.ticker.LogFormatterSciNotation()
        bar.update_ticks()
    units = values.attrs.get("units")
    bar.set_label(values.attrs.get("long_name", name) + (f" [{units}]" if units else ""))
    beyond = (status == status_codes.LINEAR_LIMIT).astype(float)
    if beyond.any():
        ax.contourf(x, y, beyond, levels=[0.5, 1.5], colors="none", hatches=["//"])
        ax.contour(x, y, beyond, levels=[0.5], colors="white", linewidths=0.8)
    failed = (status != status_codes.OK) & ~np.isin(status, list(status_codes.FLAGS))
    if failed.any():
        rows, cols = np.nonzero(failed)
        ax.plot(x[cols], y[rows], "rx", ms=5, label="failed case")
        ax.legend(fontsize=7, loc="upper right")
    ax.set_xlabel(f"${SYMBOLS[x_dim]}$" if x_dim in SYMBOLS else x_dim)
    ax.set_ylabel(f"${SYMBOLS[y_dim]}$" if y_dim in SYMBOLS else y_dim)
    for axis, set_scale, values_on in ((ax.xaxis, ax.set_xscale, x), (ax.yaxis, ax.set_yscale, y)):
        if values_on.min() > 0 and values_on.max() > WIDE_AXIS * values_on.min():
            _plain_log(axis, set_scale)  # (a log-spaced input)
    if beyond.any():
        ax.set_title(f"{name} (hatched: beyond the linear model's range)", fontsize=9)
    else:
        ax.set_title(name, fontsize=9)


# An input axis spanning more than this ratio (all positive) is drawn on a log scale.
WIDE_AXIS = 30.0


def _map_levels(values: np.ndarray) -> dict:
    """Contour levels of a map: log-spaced when the values are positive and span more
    than a hundredfold (a residual vibration's valleys go to zero), else 20 linear."""
    finite = values[np.isfinite(values)]
    if finite.size and finite.min() > 0 and finite.max() > 100 * finite.min():
        lo, hi = np.log10(finite.min()), np.log10(finite.max())
        return {"levels": np.logspace(lo, hi, 21), "norm": matplotlib.colors.LogNorm()}
    return {"levels": 20}


def _plain_log(axis, set_scale) -> None:
    """A log axis with plain tick labels at 1, 2, 5 times the powers of ten."""
    set_scale("log")
    axis.set_major_locator(ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
    axis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(ticker.NullFormatter())


def scatter_names(ds: xr.Dataset) -> list[str]:
    """The real-valued summaries along a sample's ``case`` dimension alone (none without a
    sample, or with grid axes crossed with it)."""
    inputs = str(ds.attrs.get("sampled_inputs", "")).split()
    if not inputs or "case" not in ds.dims or swept(ds, ()) != ["case"]:
        return []
    return [v for v in ds.data_vars if ds[v].dims == ("case",) and ds[v].dtype.kind == "f"]


def scatter_matrix(ds: xr.Dataset, name: str) -> plt.Figure:
    """The sampled inputs against each other (below the diagonal, coloured by summary
    ``name``) and ``name`` against each input (on the diagonal); failed cases grey."""
    inputs = str(ds.attrs["sampled_inputs"]).split()
    scales = str(ds.attrs.get("sample_scale", "")).split()
    log = {k for k, scale in zip(inputs, scales, strict=False) if scale == "log"}
    d = len(inputs)
    fig, axes = plt.subplots(d, d, figsize=(1.9 * d + 1.4, 1.9 * d), squeeze=False,
                             layout="constrained")  # fmt: skip
    status = ds["status"].values
    ok = (status == status_codes.OK) | np.isin(status, list(status_codes.FLAGS))
    value = ds[name].values
    lo, hi = np.nanmin(value[ok]), np.nanmax(value[ok])
    points = None
    for i, row in enumerate(inputs):
        for j, col in enumerate(inputs):
            ax = axes[i][j]
            x = ds[col].values
            if j > i:
                ax.set_axis_off()
                continue
            if i == j:
                ax.plot(x[ok], value[ok], ".", ms=2, color="tab:blue")
                ax.set_ylabel(name if j == 0 else "", fontsize=8)
            else:
                ax.plot(x[~ok], ds[row].values[~ok], "x", ms=3, color="0.5")
                points = ax.scatter(x[ok], ds[row].values[ok], c=value[ok], s=3,
                                    cmap="viridis", vmin=lo, vmax=hi)  # fmt: skip
                if j == 0:
                    ax.set_ylabel(symbol(row))
            if i == d - 1:
                ax.set_xlabel(symbol(col))
            if col in log:
                _plain_log(ax.xaxis, ax.set_xscale)
            if row in log and i != j:
                _plain_log(ax.yaxis, ax.set_yscale)
            ax.tick_params(labelsize=7)
    if points is not None:
        units = ds[name].attrs.get("units")
        bar = fig.colorbar(points, ax=axes, shrink=0.8)
        bar.set_label(ds[name].attrs.get("long_name", name) + (f" [{units}]" if units else ""))
    fig.suptitle(f"{name} over the {ds.attrs.get('sample_design', '')} sample "
                 f"({ds.sizes['case']} cases)", fontsize=9)  # fmt: skip
    return fig
