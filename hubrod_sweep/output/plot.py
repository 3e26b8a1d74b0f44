"""Figures drawn from a study's Dataset alone: tip trajectories, time histories, Campbell
diagrams and frequency-against-parameter curves; design maps of the summaries over two
swept inputs, scatter matrices of a sample's summaries; and bar charts of a sensitivity
file.

``python -m hubrod_sweep plot results/<name>.nc`` writes ``<name>_<kind>.png`` beside the
file (or into ``--output-dir``). The scene and the phase lengths come from the Dataset's
attributes, the curves from its swept dimensions.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no screen: files only
import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

from hubrod_sweep.kernels import status as status_codes
from hubrod_sweep.output.design_plots import (
    SENSITIVITY_CONTENT,
    design_map,
    map_names,
    scatter_matrix,
    scatter_names,
    sensitivity_bars,
)
from hubrod_sweep.output.figure_labels import SYMBOLS, swept, symbol, value_label

LEGEND_MAX = 12  # cases told apart by colour and a legend at most; more: a colour bar
MAX_CURVES = 400  # cases drawn in one panel at most (the title says when some are left out)
COLOURMAP = "viridis"  # of the first swept input, when there are more than LEGEND_MAX cases
# How cases that did not run cleanly are drawn: flagged (numbers kept, status.FLAGS) dashed,
# failed (numbers not usable) dotted and grey; neither sets the axes' limits.
FLAGGED_STYLE = {"ls": "--", "lw": 0.9, "alpha": 0.6, "zorder": 1.5}
FAILED_STYLE = {"ls": ":", "lw": 1.0, "color": "0.45", "zorder": 1.5}
DPI = 130  # resolution of the written figures
# Phase names of the prescribed speed profile, eq. (27), and their colours.
PHASES = (
    ("spin-up", "tab:blue"),
    ("steady", "tab:green"),
    ("spin-down", "tab:orange"),
    ("free", "tab:gray"),
)
TIME_LABEL = r"$\tau$ (dimensionless time)"
LABELS = {
    "tip_v": r"$v/L$ (radial tip deflection)",
    "tip_w": r"$w/L$ (tangential tip deflection)",
    "gamma": r"$\gamma$ (speed ratio)",
    "gamma_dot": r"$\dot\gamma$",
    "theta": r"$\theta$ (rad)",
    "root_mv": r"$M_v L/EI$",
    "root_mw": r"$M_w L/EI$",
}


@dataclass(frozen=True)
class Curve:
    """One case as drawn: its selection, legend label, line style, and whether its data set
    the axes' limits (a case that ran cleanly)."""

    sel: dict
    label: str
    style: dict
    sets_limits: bool


@dataclass(frozen=True)
class Colouring:
    """How a panel's cases are told apart: by a legend, or by a colour bar of ``name``."""

    curves: list[Curve]
    colourbar: tuple[str, matplotlib.colors.Normalize] | None
    left_out: int  # cases beyond MAX_CURVES, not drawn


def _outcome(code: int) -> str:
    if code == status_codes.OK:
        return "ok"
    return "flagged" if code in status_codes.FLAGS else "failed"


def _colour_axis(ds: xr.Dataset, dims: list[str]) -> str | None:
    """The swept input that colours many cases: the first numeric one with several values."""
    numeric = [d for d in dims if ds[d].dtype.kind in "iuf" and ds.sizes[d] > 1]
    return numeric[0] if numeric else None


def curves(ds: xr.Dataset, dims: list[str]) -> Colouring:
    """The cases over ``dims`` as curves: up to LEGEND_MAX, each its own colour (no colour
    twice) in a legend; more, coloured by the first numeric swept input with a colour
    bar. Flagged and failed cases are drawn apart (FLAGGED_STYLE, FAILED_STYLE) and labelled."""
    combos = list(itertools.product(*(ds[d].values for d in dims)))
    shown = combos[:MAX_CURVES]
    by_bar = len(combos) > LEGEND_MAX
    colour_by = _colour_axis(ds, dims) if by_bar else None
    norm = cmap = None
    if by_bar:
        values = ds[colour_by].values if colour_by else np.arange(len(shown))
        lo, hi = float(np.min(values)), float(np.max(values))
        wide = lo > 0 and hi > 100 * lo  # (a log-spaced axis)
        norm = (matplotlib.colors.LogNorm if wide else matplotlib.colors.Normalize)(lo, hi)
        cmap = matplotlib.colormaps[COLOURMAP]
    # up to 10 cases tab10's colours, more the turbo map's, evenly spaced: no colour twice
    palette = matplotlib.colormaps["tab10"].colors
    if len(shown) > len(palette):
        palette = matplotlib.colormaps["turbo"](np.linspace(0.05, 0.95, len(shown)))
    out = []
    for i, combo in enumerate(shown):
        sel = dict(zip(dims, combo, strict=True))
        code = int(ds["status"].sel(sel).values) if sel else int(ds["status"].values)
        outcome = _outcome(code)
        label = ", ".join(value_label(k, v) for k, v in sel.items())
        if outcome != "ok":
            label = f"{label} ({outcome}: status {code})".lstrip()
        if by_bar:
            colour = cmap(norm(sel[colour_by] if colour_by else i))
            style = {"color": colour, "lw": 0.8, "alpha": 0.8}
        else:
            style = {"color": palette[i % len(palette)], "lw": 1.0}
        if outcome == "flagged":
            style = {**style, **FLAGGED_STYLE}
        elif outcome == "failed":
            style = {**style, **FAILED_STYLE}
        out.append(Curve(sel, label, style, outcome == "ok"))
    bar = (colour_by or "case", norm) if by_bar else None
    return Colouring(out, bar, len(combos) - len(shown))


def _limit_to_clean_cases(ax, xs: list, ys: list) -> None:
    """Axis limits from the cases that ran cleanly (``xs``, ``ys``: their data, None for a
    time axis), so that a flagged or failed case does not set the scale."""
    for data, setter in ((xs, ax.set_xlim), (ys, ax.set_ylim)):
        finite = [np.asarray(d)[np.isfinite(d)] for d in data if d is not None]
        finite = [f for f in finite if f.size]
        if not finite:
            continue
        lo, hi = min(f.min() for f in finite), max(f.max() for f in finite)
        pad = 0.05 * (hi - lo) if hi > lo else max(abs(hi), 1e-12) * 0.05
        setter(lo - pad, hi + pad)


def _legend_or_colourbar(fig, axes, colouring: Colouring) -> None:
    """A legend beside the (top) axes for a few cases; a colour bar for many, with the
    flagged and failed cases' line styles in a small legend."""
    top = axes[0]
    if colouring.colourbar is None:
        if any(c.label for c in colouring.curves):
            top.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
        return
    name, norm = colouring.colourbar
    mappable = matplotlib.cm.ScalarMappable(norm=norm, cmap=COLOURMAP)
    label = symbol(name)
    others = [d for d in colouring.curves[0].sel if d != name]
    if others:  # the cases one colour holds
        label += " (each colour: every " + ", ".join(symbol(d) for d in others) + ")"
    fig.colorbar(mappable, ax=list(axes), label=label, shrink=0.9, pad=0.02)
    proxies = []
    for outcome, style in (("flagged", FLAGGED_STYLE), ("failed", FAILED_STYLE)):
        k = sum(1 for c in colouring.curves if outcome in c.label)
        if k:
            proxies.append(matplotlib.lines.Line2D([], [], **{"color": "k", **style}))
            proxies[-1].set_label(f"{k} {outcome}")
    if proxies:
        top.legend(handles=proxies, fontsize=7, loc="lower left", bbox_to_anchor=(0.0, 1.0),
                   frameon=False, ncols=2)  # fmt: skip


def _left_out_note(colouring: Colouring) -> str:
    drawn = len(colouring.curves)
    return f" (first {drawn} of {drawn + colouring.left_out} cases)" if colouring.left_out else ""


def _phase_edges(ds: xr.Dataset) -> list[float]:
    T = ds.attrs.get("T")
    if not isinstance(T, int | float | np.number):
        return []
    return [T, 2 * T, 3 * T] if ds.attrs.get("scene") == "prescribed" else [T]


def trajectory(ds: xr.Dataset, ax) -> None:
    """Tip trajectory w/L against v/L; for one case its phases coloured."""
    dims = swept(ds, ())
    ax.axhline(0.0, color="k", lw=0.4)
    ax.set_xlabel(LABELS["tip_v"])
    ax.set_ylabel(LABELS["tip_w"])
    if not dims:
        _one_trajectory(ds, ax)
        ax.set_title("tip trajectory (rotating frame)")
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
        return
    colouring = curves(ds, dims)
    xs, ys = [], []
    for curve in colouring.curves:
        case = ds.sel(curve.sel)
        v, w = case["tip_v"].values, case["tip_w"].values
        ax.plot(v, w, label=curve.label, **curve.style)
        if curve.sets_limits:
            xs.append(v)
            ys.append(w)
    _limit_to_clean_cases(ax, xs, ys)
    ax.set_title("tip trajectory (rotating frame)" + _left_out_note(colouring), fontsize=10)
    _legend_or_colourbar(ax.figure, [ax], colouring)


def _one_trajectory(ds: xr.Dataset, ax) -> None:
    """One case's trajectory, its phases coloured (the speed profile's, or the torque's)."""
    edges = [0.0, *_phase_edges(ds), np.inf]
    v, w, tau = ds["tip_v"].values, ds["tip_w"].values, ds["tau"].values
    names = (
        PHASES
        if ds.attrs.get("scene") == "prescribed"
        else (("torque on", "tab:blue"), ("torque off", "tab:gray"))
    )
    for (lo, hi), (name, colour) in zip(itertools.pairwise(edges), names, strict=False):
        part = (tau >= lo) & (tau <= hi)
        if part.any():
            ax.plot(v[part], w[part], color=colour, lw=1.0, label=name)


def phases(ds: xr.Dataset, axes) -> None:
    """The tip trajectory of one prescribed case, one panel per phase, each to its own scale."""
    edges = [0.0, *_phase_edges(ds), np.inf]
    v, w, tau = ds["tip_v"].values, ds["tip_w"].values, ds["tau"].values
    for ax, (lo, hi), (name, colour) in zip(
        axes.flat, itertools.pairwise(edges), PHASES, strict=False
    ):
        part = (tau >= lo) & (tau <= hi)
        ax.plot(v[part], w[part], color=colour, lw=1.0)
        ax.set_title(f"{name}: {lo:g} <= tau <= {hi:g}", fontsize=9)
        ax.set_xlabel(LABELS["tip_v"], fontsize=8)
        ax.set_ylabel(LABELS["tip_w"], fontsize=8)
        ax.ticklabel_format(style="sci", scilimits=(-2, 2))


def history_names(ds: xr.Dataset) -> list[str]:
    """The time histories one figure shows: the tip, then what the hub does."""
    return ["tip_v", "tip_w"] + [n for n in ("gamma", "gamma_dot", "theta") if n in ds]


def histories(ds: xr.Dataset, axes) -> None:
    """tip_v, tip_w and the hub's gamma (and theta) against tau."""
    dims = swept(ds, ())
    names = history_names(ds)
    colouring = curves(ds, dims)
    for ax, name in zip(axes, names, strict=False):
        ys = []
        for curve in colouring.curves:
            case = ds.sel(curve.sel) if curve.sel else ds
            ax.plot(case["tau"], case[name], label=curve.label or None, **curve.style)
            if curve.sets_limits:
                ys.append(case[name].values)
        _limit_to_clean_cases(ax, [], ys)
        for edge in _phase_edges(ds):
            if edge < float(ds["tau"].max()):
                ax.axvline(edge, color="k", lw=0.4, ls=":")
        ax.set_ylabel(LABELS.get(name, name), fontsize=8)
    axes[-1].set_xlabel(TIME_LABEL)
    scale = ds.attrs.get("time_scale")
    if isinstance(scale, int | float | np.number):  # SI inputs: seconds along the top too
        top = axes[0].secondary_xaxis("top", functions=(lambda t: t / scale, lambda s: s * scale))
        top.set_xlabel("t (s)")
    if _left_out_note(colouring):
        axes[0].set_title(_left_out_note(colouring).strip(" ()"), fontsize=9)
    if dims:
        _legend_or_colourbar(axes[0].figure, list(axes), colouring)


def campbell(ds: xr.Dataset, ax) -> None:
    """Rotating-frame frequencies against gamma, one curve per branch (or per sorted mode)."""
    others = [d for d in swept(ds, ("mode",)) if d != "gamma"]
    styles = itertools.cycle(["-", "--", ":", "-."])
    cases = [(c.label, c.sel) for c in curves(ds.isel(gamma=0), others).curves]
    for name, sel in cases if others else [("", {})]:
        case = ds.sel(sel) if sel else ds
        ls = next(styles)
        if "branch_frequency" in case:
            for k in case["branch_mode"].values:
                for whirl, colour in ((1, "tab:blue"), (-1, "tab:red")):
                    f = case["branch_frequency"].sel(branch_mode=k, whirl=whirl)
                    ax.plot(case["gamma"], f, color=colour, ls=ls, lw=1.0)
        else:
            for m in case["mode"].values:
                ax.plot(case["gamma"], case["frequency"].sel(mode=m), ls=ls, lw=1.0)
        if name:
            ax.plot([], [], "k", ls=ls, label=name)
    top = float(np.nanmax(ds["frequency"].values))
    ax.set_ylim(0.0, 1.1 * top)  # the frequencies the study asked for (count), not every branch
    ax.set_xlabel(LABELS["gamma"])
    ax.set_ylabel(r"$\mu$ (rotating-frame frequency)")
    ax.set_title("Campbell diagram (blue: forward whirl, red: backward)", fontsize=10)
    if others:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)


def frequency_curves(ds: xr.Dataset, ax) -> None:
    """The fundamental frequency against the longest swept axis, one curve per other case."""
    dims = swept(ds, ("mode",))
    x = max(dims, key=lambda d: ds.sizes[d])
    rest = [d for d in dims if d != x]
    colouring = curves(ds.isel({x: 0}), rest)
    for curve in colouring.curves:
        case = ds.sel(curve.sel) if curve.sel else ds
        style = {**curve.style, "marker": "."}
        ax.plot(case[x], case["frequency"].isel(mode=0), label=curve.label or None, **style)
    ax.set_xlabel(f"${SYMBOLS[x]}$" if x in SYMBOLS else x)
    ax.set_ylabel(r"$\mu_1$ (fundamental rotating-frame frequency)")
    if rest:
        _legend_or_colourbar(ax.figure, [ax], colouring)


def draw(ds: xr.Dataset) -> dict[str, plt.Figure]:
    """The figures that fit the Dataset's scene and dimensions, by kind."""
    figures = {}
    if ds.attrs.get("content") == SENSITIVITY_CONTENT:
        figures["sensitivity"] = sensitivity_bars(ds)
    elif ds.attrs.get("scene") in ("prescribed", "torque") and "tip_v" in ds:
        fig, ax = plt.subplots(figsize=(7.5, 4.8), layout="constrained")
        trajectory(ds, ax)
        figures["trajectory"] = fig
        n = len(history_names(ds))
        fig, axes = plt.subplots(
            n, 1, figsize=(8.5, 1.9 * n + 0.6), sharex=True, layout="constrained"
        )
        histories(ds, axes)
        figures["history"] = fig
        if ds.attrs.get("scene") == "prescribed" and not swept(ds, ()) and _phase_edges(ds):
            fig, axes = plt.subplots(2, 2, figsize=(8, 6.5), layout="constrained")
            phases(ds, axes)
            figures["phases"] = fig
    elif ds.attrs.get("scene") == "modes":
        fig, ax = plt.subplots(figsize=(7.5, 4.5), layout="constrained")
        if "gamma" in ds.dims:
            campbell(ds, ax)
            figures["campbell"] = fig
        elif swept(ds, ("mode",)):
            frequency_curves(ds, ax)
            figures["frequency"] = fig
        else:
            plt.close(fig)
    for name in map_names(ds) if not figures else ():
        fig, ax = plt.subplots(figsize=(6, 4.5), layout="constrained")
        design_map(ds, name, ax)
        figures[f"map_{name}"] = fig
    for name in scatter_names(ds) if not figures else ():
        figures[f"scatter_{name}"] = scatter_matrix(ds, name)
    return figures


def plot_file(path: str | Path, output_dir: str | Path | None = None) -> list[Path]:
    """Draw the figures of a NetCDF file written by hubrod_sweep into ``output_dir`` (default:
    beside the file); returns the PNG paths written.
    """
    path = Path(path)
    out_dir = Path(output_dir) if output_dir else path.parent
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    with xr.open_dataset(path, engine="netcdf4") as ds:
        for kind, fig in draw(ds.load()).items():
            target = out_dir / f"{path.stem}_{kind}.png"
            fig.savefig(target, dpi=DPI)
            plt.close(fig)
            written.append(target)
    return written


def main(argv: list[str]) -> int:
    """``python -m hubrod_sweep plot FILE.nc [FILE.nc ...] [--output-dir DIR]``.

    Returns the exit status: 0, or 2 when a file cannot be read or holds nothing to plot
    (one line on stderr).
    """
    import argparse
    import sys

    parser = argparse.ArgumentParser(
        prog="python -m hubrod_sweep plot",
        description="Draw the figures of study output files (NetCDF written by hubrod_sweep): "
        "tip trajectories, time histories, Campbell diagrams, frequency curves, design maps "
        "of summaries over two swept inputs, bars of a sensitivity file. "
        "Writes <name>_<kind>.png beside each file or into --output-dir.",
    )
    parser.add_argument("files", nargs="+", metavar="FILE.nc", help="study output files")
    parser.add_argument("--output-dir", metavar="DIR", help="where to write the PNG files")
    args = parser.parse_args(argv)
    for name in args.files:
        try:
            paths = plot_file(name, args.output_dir)
        except (OSError, ValueError, KeyError) as exc:
            print(f"error: {name}: cannot plot: {exc}".replace("\n", " "), file=sys.stderr)
            return 2
        for path in paths:
            print(path)
        if not paths:
            print(
                f"error: {name}: nothing to plot: it holds no time histories or frequencies "
                "(a store = 'summary' study) and no summary over two swept inputs; rerun it "
                "with store = 'full'",
                file=sys.stderr,
            )
            return 2
    return 0
