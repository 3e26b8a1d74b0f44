"""Sobol sensitivity indices of a study's summaries over its sampled inputs.

From a ``design = "saltelli"`` sample (``study.sample``: for each base point j the cases
A_j, AB_1j, ..., AB_dj, B_j) of ``n`` base points, with f_A, f_B and f_ABi the output at
those cases and V the variance of f over all of A and B:

- first-order index ``S1_i = mean(f_B (f_ABi - f_A)) / V`` (Saltelli et al. 2010, Table 2 b),
- total index ``ST_i = mean((f_A - f_ABi)^2) / (2 V)`` (Jansen 1999; Saltelli 2010, f),

with bootstrap confidence intervals: the base points resampled with replacement, each
replicate's indices computed the same way, the interval the percentiles of the replicates.
An output with dimensions beyond ``case`` (swept axes) gets indices at every point of them;
a base point any of whose cases is NaN (a failed case) is left out there.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import xarray as xr

from hubrod_sweep.output.dataset import coordinate_attrs
from hubrod_sweep.study.sample import CASE_AXIS

RESAMPLES = 1000  # bootstrap replicates
CONFIDENCE = 0.95  # level of the bootstrap intervals
SEED = 0  # of the bootstrap's random choices (results repeat exactly)
# Replicates computed at once (memory: about BLOCK * n * (d + 2) floats).
BLOCK = 64
CONTENT = "Sobol sensitivity indices"  # the ``content`` attribute of an indices Dataset
INDEX_ATTRS = {
    "S1": ("first-order Sobol index", "Saltelli 2010: mean(f_B (f_ABi - f_A)) / V"),
    "ST": ("total Sobol index", "Jansen: mean((f_A - f_ABi)^2) / (2 V)"),
}


class SensitivityError(ValueError):
    """A Dataset or an output the indices cannot be computed from (one line: what and why)."""


def _indices(fa: np.ndarray, fb: np.ndarray, fab: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(S1, ST), each (..., d), of f_A, f_B (..., n) and f_AB (..., n, d)."""
    var = np.concatenate([fa, fb], axis=-1).var(axis=-1)[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        s1 = np.mean(fb[..., None] * (fab - fa[..., None]), axis=-2) / var
        st = 0.5 * np.mean((fa[..., None] - fab) ** 2, axis=-2) / var
    return s1, st


def sobol_indices(
    values: np.ndarray,
    d: int,
    resamples: int = RESAMPLES,
    confidence: float = CONFIDENCE,
    seed: int = SEED,
) -> dict[str, np.ndarray]:
    """First-order and total indices of one output over a saltelli sample.

    ``values``: the output at the ``n (d + 2)`` cases, in the sample's order. Returns
    ``S1``, ``ST`` (d,) and their intervals ``S1_low``, ``S1_high``, ``ST_low``, ``ST_high``;
    base points with a NaN case are left out (all NaN if fewer than two remain).
    """
    f = np.asarray(values, dtype=float).reshape(-1, d + 2)
    f = f[np.isfinite(f).all(axis=1)]
    nan = np.full(d, np.nan)
    if f.shape[0] < 2:
        return {k: nan for k in ("S1", "ST", "S1_low", "S1_high", "ST_low", "ST_high")}
    fa, fab, fb = f[:, 0], f[:, 1 : d + 1], f[:, d + 1]
    s1, st = _indices(fa, fb, fab)
    rng = np.random.default_rng(seed)
    n = f.shape[0]
    boot_s1, boot_st = [], []
    for start in range(0, resamples, BLOCK):
        pick = rng.integers(0, n, size=(min(BLOCK, resamples - start), n))
        b1, bt = _indices(fa[pick], fb[pick], fab[pick])
        boot_s1.append(b1)
        boot_st.append(bt)
    tails = [50 * (1 - confidence), 50 * (1 + confidence)]
    with np.errstate(invalid="ignore"):
        s1_ci = np.percentile(np.concatenate(boot_s1), tails, axis=0)
        st_ci = np.percentile(np.concatenate(boot_st), tails, axis=0)
    return {
        "S1": s1,
        "ST": st,
        "S1_low": s1_ci[0],
        "S1_high": s1_ci[1],
        "ST_low": st_ci[0],
        "ST_high": st_ci[1],
    }


def _check(ds: xr.Dataset, of: Sequence[str]) -> tuple[list[str], int]:
    """The sampled inputs and the number of base points of ``ds``, after checking that the
    indices can be computed for the outputs ``of``."""
    design = ds.attrs.get("sample_design")
    if design != "saltelli":
        what = f"design {design!r}" if design else "no [sample]"
        raise SensitivityError(
            f"Sobol indices need a saltelli sample ([sample] design = 'saltelli'); it has {what}"
        )
    inputs = str(ds.attrs["sampled_inputs"]).split()
    n = int(ds.attrs["sample_n"])
    if ds.sizes.get(CASE_AXIS) != n * (len(inputs) + 2):
        raise SensitivityError("the case dimension is not the saltelli sample's n (d + 2)")
    if not of:
        raise SensitivityError("name at least one output (of=...)")
    for name in of:
        if name not in ds.data_vars:
            summaries = [v for v in ds.data_vars if ds[v].dims[:1] == (CASE_AXIS,)]
            raise SensitivityError(f"no output {name!r}; outputs: {', '.join(summaries)}")
        if CASE_AXIS not in ds[name].dims:
            raise SensitivityError(f"output {name!r} does not vary along {CASE_AXIS}")
    return inputs, n


def sensitivity(
    ds: xr.Dataset,
    of: str | Sequence[str],
    resamples: int = RESAMPLES,
    confidence: float = CONFIDENCE,
    seed: int = SEED,
) -> xr.Dataset:
    """Sobol indices of the outputs ``of`` of a study run on a saltelli sample.

    Returns a Dataset with ``S1``, ``ST`` and their bootstrap intervals (``*_low``,
    ``*_high``, at level ``confidence`` from ``resamples`` replicates) of dims
    (``output``, ``input``, then any other dimension the outputs share, e.g. a swept axis).
    Raises SensitivityError if ``ds`` holds no saltelli sample or lacks an output.
    """
    names = [of] if isinstance(of, str) else list(of)
    inputs, n = _check(ds, names)
    d = len(inputs)
    rest = [dim for dim in ds[names[0]].dims if dim != CASE_AXIS]
    for name in names[1:]:
        if [dim for dim in ds[name].dims if dim != CASE_AXIS] != rest:
            raise SensitivityError(f"outputs {names[0]!r} and {name!r} have other dimensions")
    shape = tuple(ds.sizes[dim] for dim in rest)
    keys = ("S1", "ST", "S1_low", "S1_high", "ST_low", "ST_high")
    out = {k: np.full((len(names), d, *shape), np.nan) for k in keys}
    for o, name in enumerate(names):
        values = ds[name].transpose(CASE_AXIS, *rest).values.reshape(n * (d + 2), -1)
        for p, where in enumerate(np.ndindex(*shape)):
            found = sobol_indices(values[:, p], d, resamples, confidence, seed)
            for k in keys:
                out[k][(o, slice(None), *where)] = found[k]
    dims = ("output", "input", *rest)
    data = {}
    for k in keys:
        base = k.split("_")[0]
        long_name, method = INDEX_ATTRS[base]
        bound = {"low": "lower", "high": "upper"}.get(k.split("_")[-1]) if "_" in k else None
        if bound:
            long_name = f"{bound} end of the {confidence:g} bootstrap interval of the {long_name}"
        data[k] = xr.Variable(dims, out[k], attrs={"long_name": long_name, "units": "1",
                                                   "comment": method})  # fmt: skip
    coords = {
        "output": xr.Variable(("output",), np.array(names, dtype=object)),
        "input": xr.Variable(("input",), np.array(inputs, dtype=object)),
    }
    for dim in rest:
        coords[dim] = xr.Variable((dim,), ds[dim].values, attrs=coordinate_attrs(dim))
    attrs = {
        "content": CONTENT,
        "source_study": ds.attrs.get("study_name", ""),
        "scene": ds.attrs.get("scene", ""),
        "sample_n": n,
        "sample_seed": ds.attrs.get("sample_seed", 0),
        "sampled_inputs": " ".join(inputs),
        "resamples": resamples,
        "confidence": confidence,
        "bootstrap_seed": seed,
    }
    return xr.Dataset(data, coords=coords, attrs=attrs)


def table(result: xr.Dataset) -> list[str]:
    """Lines of a text table: each output and input's S1 and ST with their intervals (at
    every point of the other dimensions)."""
    rest = [d for d in result["S1"].dims if d not in ("output", "input")]
    level = f"{float(result.attrs.get('confidence', CONFIDENCE)):g}"
    wide = max(len("output"), *(len(str(n)) for n in result["output"].values))
    lines = [f"{'output':<{wide}} {'input':<8} {'S1':>8} {level + ' interval':>20} "
             f"{'ST':>8} {level + ' interval':>20}"]  # fmt: skip
    for where in np.ndindex(*(result.sizes[d] for d in rest)):
        point = result.isel(dict(zip(rest, where, strict=True)))
        if rest:
            lines.append(", ".join(f"{d} = {point[d].item()!r}" for d in rest) + ":")
        for name in point["output"].values:
            for inp in point["input"].values:
                r = point.sel(output=name, input=inp)
                s1 = f"[{float(r.S1_low):.3f}, {float(r.S1_high):.3f}]"
                st = f"[{float(r.ST_low):.3f}, {float(r.ST_high):.3f}]"
                lines.append(
                    f"{name:<{wide}} {inp:<8} {float(r.S1):8.3f} {s1:>20} {float(r.ST):8.3f} "
                    f"{st:>20}"
                )
    return lines


def default_output(path: Path) -> Path:
    """Where the indices of ``results/x.nc`` go: ``results/x.sensitivity.nc``."""
    return path.with_name(f"{path.stem}.sensitivity.nc")


def main(argv: Sequence[str]) -> int:
    """``python -m hubrod_sweep sensitivity FILE.nc --of NAME [--of ...] [--output PATH]``.

    Prints the table and writes the indices as NetCDF; returns 0, or 2 (one line on stderr)
    when the file cannot be read or holds no saltelli sample or no such output.
    """
    import argparse
    import sys

    parser = argparse.ArgumentParser(
        prog="python -m hubrod_sweep sensitivity",
        description="First-order and total Sobol indices of summary outputs over the inputs "
        "of a study run on a [sample] design = 'saltelli', with bootstrap intervals. Prints "
        "a table and writes <name>.sensitivity.nc beside the file (or --output).",
    )
    parser.add_argument("file", metavar="FILE.nc", help="study output file")
    parser.add_argument("--of", action="append", required=True, metavar="NAME",
                        help="summary output, e.g. tip_v_max (repeat for more)")  # fmt: skip
    parser.add_argument("--output", metavar="PATH", help="NetCDF file of the indices")
    parser.add_argument("--resamples", type=int, default=RESAMPLES, help="bootstrap replicates")
    parser.add_argument("--confidence", type=float, default=CONFIDENCE, help="interval level")
    args = parser.parse_args(list(argv))
    path = Path(args.file)
    target = Path(args.output) if args.output else default_output(path)
    try:
        if not 0 < args.confidence < 1 or args.resamples < 1:
            raise SensitivityError("--confidence must be in (0, 1) and --resamples >= 1")
        with xr.open_dataset(path, engine="netcdf4") as ds:
            result = sensitivity(ds.load(), args.of, args.resamples, args.confidence)
        result.to_netcdf(target, engine="netcdf4")
    except (OSError, SensitivityError) as exc:
        print(f"error: {path}: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    print("\n".join(table(result)))
    print(f"-> {target}")
    return 0
