"""Where a modal forcing table's time goes, per profile (a benchmark).

    python benchmarks/forcing_table_split.py [--profiles 4096] [--rounds 7]

The profiles are those of ``sample_vs_grid.py``'s sample (prescribed scene, t_end 60,
dt = save_dt = 0.125, a Sobol design over gamma0 in [0.05, 0.5] and T in [2, 30] on a log
scale). Each part runs over all profiles inside one compiled loop (no Python call per
profile, as the case-lane kernel calls ``forcing_table``); after compiling, the parts run
interleaved for ``--rounds`` rounds and the median time per profile of each is printed:

- ``profile_tables``: all the modal method makes, ``PROFILE_BLOCK`` profiles per call
  (grids, step counts, padded arrays, tables, speed samples), called from Python;
- ``grid + count_steps``: the nodes of each profile and its number of steps;
- ``forcing_table``: the table alone (``forcing_walk``'s rotations), into arrays made once;
- ``plain per-node table``: the same with libm at every node (the test's reference);
- ``forcing_data per node``: only the per-node libm evaluation of the plain table;
- ``speed_samples``: gamma and gamma' at every sample time.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from scipy.stats import qmc

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.modal.fixed_axes import N_DATA, forcing_data, phase_of
from hubrod_sweep.kernels.modal.forcing_tables import (
    count_steps,
    forcing_table,
    profile_grid,
    profile_tables,
)
from hubrod_sweep.kernels.output import substeps
from hubrod_sweep.kernels.profiles import speed_samples
from hubrod_sweep.methods.modal import PROFILE_BLOCK
from hubrod_sweep.scenes.common import NODE_MERGE
from tests.kernels.test_forcing_tables_fast import reference_table

T_END, DT = 60.0, 0.125
MIN_GAP = NODE_MERGE * DT


def sample_profiles(n: int) -> tuple[np.ndarray, np.ndarray]:
    """gamma0 and T of ``sample_vs_grid.py``'s Sobol sample of ``n`` cases."""
    x = qmc.Sobol(5, seed=1).random(n)
    return 0.05 + 0.45 * x[:, 3], 2.0 * 15.0 ** x[:, 4]


@kernel
def node_formulas(t_nodes, dt, gamma0, T):
    """The per-node work of the plain table alone: phase and ``forcing_data`` per node."""
    acc = 0.0
    for kn in range(t_nodes.shape[0] - 1):
        t0 = t_nodes[kn]
        span = t_nodes[kn + 1] - t0
        nsub = substeps(span, dt)
        h = span / nsub
        for j in range(nsub):
            tb = t0 + (j + 1) * h
            acc += forcing_data(tb, gamma0, T, phase_of(tb - 0.5 * h, T))[0]
    return acc


def _grids(T):
    """Nodes (padded with their count) and sample rows of every profile."""
    grids = [profile_grid(t, T_END, DT, MIN_GAP)[1] for t in T]
    width = max(nodes.size for nodes, _ in grids)
    nodes = np.zeros((len(grids), width))
    rows = np.full((len(grids), width), -1, np.int64)
    count = np.zeros(len(grids), np.int64)
    for p, (nd, rw) in enumerate(grids):
        nodes[p, : nd.size], rows[p, : nd.size], count[p] = nd, rw, nd.size
    return nodes, rows, count


@kernel
def all_grids(T):
    """``profile_grid`` and ``count_steps`` of every profile."""
    total = 0
    for p in range(T.shape[0]):
        total += count_steps(profile_grid(T[p], T_END, DT, MIN_GAP)[1][0], DT)
    return total


@kernel
def all_tables(table, nodes, rows, count, gamma0, T):
    """``table`` (``forcing_table`` or ``reference_table``) of every profile, into one set
    of arrays made once."""
    steps = 0
    for p in range(T.shape[0]):
        steps = max(steps, count_steps(nodes[p, : count[p]], DT))
    h_u, hid = np.zeros(nodes.shape[1]), np.zeros(steps, np.int64)
    save, data = np.zeros(steps + 1, np.int64), np.zeros((steps, 2, N_DATA))
    rot, gam = np.zeros((steps + 1, 2)), np.zeros(steps + 1)
    total = 0
    for p in range(T.shape[0]):
        n = count[p]
        total += table(nodes[p, :n], rows[p, :n], DT, gamma0[p], T[p], h_u, hid, save, data,
                       rot, gam)  # fmt: skip
    return total


@kernel
def all_formulas(nodes, count, gamma0, T):
    """``node_formulas`` of every profile."""
    acc = 0.0
    for p in range(T.shape[0]):
        acc += node_formulas(nodes[p, : count[p]], DT, gamma0[p], T[p])
    return acc


@kernel
def all_samples(gamma0, T):
    """``speed_samples`` at the sample times of every profile."""
    n = int(T_END / DT) + 1
    tau = np.arange(n) * DT
    g, gd = np.empty(n), np.empty(n)
    acc = 0.0
    for p in range(T.shape[0]):
        speed_samples(tau, gamma0[p], T[p], g, gd)
        acc += g[n - 1]
    return acc


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profiles", type=int, default=4096)
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    gamma0, T = sample_profiles(args.profiles)
    k = gamma0.size
    nodes, rows, count = _grids(T)
    full = np.full(k, T_END), np.full(k, DT)

    def blocks():
        for b in range(0, k, PROFILE_BLOCK):
            s = slice(b, b + PROFILE_BLOCK)
            profile_tables(gamma0[s], T[s], full[0][s], full[1][s], full[1][s], NODE_MERGE, False)

    parts = {
        "profile_tables (all of it)": blocks,
        "grid + count_steps": lambda: all_grids(T),
        "forcing_table": lambda: all_tables(forcing_table, nodes, rows, count, gamma0, T),
        "plain per-node table": lambda: all_tables(reference_table, nodes, rows, count, gamma0, T),
        "forcing_data per node": lambda: all_formulas(nodes, count, gamma0, T),
        "speed_samples": lambda: all_samples(gamma0, T),
    }
    times: dict[str, list[float]] = {name: [] for name in parts}
    for fn in parts.values():
        fn()
    for _ in range(args.rounds):
        for name, fn in parts.items():
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    print(f"{k} profiles, {args.rounds} interleaved rounds, median per profile:")
    for name, ts in times.items():
        print(f"  {name:28s} {1e6 * statistics.median(ts) / k:7.2f} us")
    return 0


if __name__ == "__main__":
    sys.exit(main())
