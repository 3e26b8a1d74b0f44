"""The modal forcing tables against a plain evaluation of the profile at every node.

``forcing_tables.forcing_table`` walks the profile along the nodes by complex rotations
(``forcing_walk``); ``reference_table`` here evaluates ``fixed_axes.forcing_data`` (libm
cos and sin) at both ends of every step. Over random profiles (T in [0.5, 40], gamma0 in
[0.01, 2], t_end before and after 3T, odd save_dt / dt ratios, breakpoints on, next to and
merged with sample nodes) the two agree in every integer entry exactly and in every float
entry to round-off.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hubrod_sweep.kernels.jit import kernel
from hubrod_sweep.kernels.modal.fixed_axes import N_DATA, STEP_REUSE_RTOL, forcing_data, phase_of
from hubrod_sweep.kernels.modal.forcing_tables import (
    AT_REST,
    count_steps,
    forcing_table,
    profile_grid,
    profile_tables,
)
from hubrod_sweep.kernels.modal.forcing_walk import POLY_BELOW, small_rotation
from hubrod_sweep.kernels.output import substeps
from hubrod_sweep.scenes.common import NODE_MERGE

# Largest difference allowed, relative to the size of what an entry is made of.
ROUND_OFF = 1e-13
PROFILES = 600


@kernel
def reference_table(t_nodes, save_rows, dt, gamma0, T, h_unique, hid, save, data, rot, gam):
    """``forcing_table``'s outputs with ``forcing_data`` (libm) at both ends of every step."""
    n_h = 0
    s = 0
    phase = phase_of(t_nodes[0], T)
    h0r, h0i, f0r, f0i, g0r, g0i, ct, st, g = forcing_data(t_nodes[0], gamma0, T, phase)
    rot[0, 0], rot[0, 1], gam[0], save[0] = ct, st, g, save_rows[0]
    for kn in range(t_nodes.shape[0] - 1):
        t0 = t_nodes[kn]
        nsub = substeps(t_nodes[kn + 1] - t0, dt)
        h = (t_nodes[kn + 1] - t0) / nsub
        idx = n_h
        for j in range(n_h):
            if abs(h - h_unique[j]) <= STEP_REUSE_RTOL * h:
                idx = j
                break
        if idx == n_h:
            h_unique[n_h] = h
            n_h += 1
        for j in range(nsub):
            ta = t0 + j * h
            tb = t_nodes[kn + 1] if j == nsub - 1 else ta + h
            if phase_of(ta + 0.5 * h, T) != phase:
                phase = phase_of(ta + 0.5 * h, T)
                h0r, h0i, f0r, f0i, g0r, g0i, ct, st, g = forcing_data(ta, gamma0, T, phase)
            h1r, h1i, f1r, f1i, g1r, g1i = h0r, h0i, f0r, f0i, g0r, g0i
            if phase != AT_REST:
                h1r, h1i, f1r, f1i, g1r, g1i, ct, st, g = forcing_data(tb, gamma0, T, phase)
            left = (h * f0r, h * f0i, h * h * g0r, h * h * g0i)
            right = (h * f1r, h * f1i, h * h * g1r, h * h * g1i)
            data[s, 0, 0], data[s, 1, 0] = h1r - h0r, h1i - h0i
            data[s, 0, 1], data[s, 1, 1], data[s, 0, 2], data[s, 1, 2] = left
            data[s, 0, 3], data[s, 1, 3], data[s, 0, 4], data[s, 1, 4] = right
            hid[s] = idx
            save[s + 1] = save_rows[kn + 1] if j == nsub - 1 else -1
            rot[s + 1, 0], rot[s + 1, 1], gam[s + 1] = ct, st, g
            h0r, h0i, f0r, f0i, g0r, g0i = h1r, h1i, f1r, f1i, g1r, g1i
            s += 1
    return n_h


def random_profiles(n: int, seed: int = 0) -> list[tuple[float, float, float, float, float]]:
    """(gamma0, T, t_end, save_dt, dt) of ``n`` random profiles, some with T on a sample."""
    rng = np.random.default_rng(seed)
    profiles = []
    for _ in range(n):
        gamma0 = math.exp(rng.uniform(math.log(0.01), math.log(2.0)))
        T = math.exp(rng.uniform(math.log(0.5), math.log(40.0)))
        dt = float(rng.choice([0.125, 0.1, 0.05, 0.3, 0.037]))
        save_dt = dt * float(rng.choice([1.0, 1.0, 3.0, 2.5, 0.7, 7.3]))
        if rng.random() < 0.3:  # T (and 2T, 3T) on a sample, or merged with one, or just apart
            shift = float(rng.choice([0.0, 1e-10, -1e-10, 2e-9, -2e-9])) * dt
            T = max(round(T / save_dt), 1) * save_dt + shift
        t_end = min(3.0 * T * rng.uniform(0.2, 2.5), 3000 * dt)
        profiles.append((gamma0, T, t_end, save_dt, dt))
    return profiles


def build(table, gamma0, T, t_end, save_dt, dt):
    """n_h and the filled arrays of one profile's table made by ``table``."""
    _, (nodes, rows) = profile_grid(T, t_end, save_dt, NODE_MERGE * dt)
    n = count_steps(nodes, dt)
    h_u, hid = np.zeros(nodes.size), np.zeros(n, np.int64)
    save, data = np.zeros(n + 1, np.int64), np.zeros((n, 2, N_DATA))
    rot, gam = np.zeros((n + 1, 2)), np.zeros(n + 1)
    n_h = table(nodes, rows, dt, gamma0, T, h_u, hid, save, data, rot, gam)
    return n_h, h_u, hid, save, data, rot, gam


def table_differences(profile):
    """Largest differences of one profile's table from the reference, each over its scale.

    Scales: 1 for e^{i theta}; gamma0 for gamma and for H(h) - H(0) (a difference of two
    values of H, |H| = gamma); each other datum's largest size over the table.
    """
    fast, ref = build(forcing_table, *profile), build(reference_table, *profile)
    for got, want in zip(fast[:4], ref[:4], strict=True):  # n_h, h_unique, hid, save
        assert np.array_equal(got, want)
    gamma0 = profile[0]
    data, want = fast[4], ref[4]
    scale = np.abs(want).max(axis=(0, 1), initial=0.0)
    scale[0] = gamma0
    data_error = (np.abs(data - want) / np.maximum(scale, 1e-300)).max(initial=0.0)
    rot_error = np.abs(fast[5] - ref[5]).max()
    gam_error = np.abs(fast[6] - ref[6]).max() / gamma0
    return data_error, rot_error, gam_error


def test_tables_equal_the_plain_evaluation_to_round_off():
    worst = np.zeros(3)
    for profile in random_profiles(PROFILES):
        worst = np.maximum(worst, table_differences(profile))
    assert worst.max() <= ROUND_OFF, worst


@pytest.mark.parametrize(
    "profile",
    [
        (0.2, 15.0, 60.0, 0.125, 0.125),  # the benchmark's profile, the motion inside t_end
        (2.0, 40.0, 60.0, 0.05, 0.05),  # large theta, t_end in the steady phase
        (0.5, 0.5, 20.0, 0.1, 0.3),  # a short profile, at rest most of the time, sub-steps
        (1.0, 2.5 + 1e-11, 9.0, 0.5, 0.125),  # T merged with a sample (within NODE_MERGE dt)
    ],
)
def test_tables_of_chosen_profiles(profile):
    assert max(table_differences(profile)) <= ROUND_OFF


def test_profile_tables_hold_each_profiles_table():
    profiles = random_profiles(8, seed=3)
    cols = [np.array(c) for c in zip(*profiles, strict=True)]
    n_steps, n_h, _, hid, save, data, rot, gam, *_ = profile_tables(*cols, NODE_MERGE, False)
    for p, profile in enumerate(profiles):
        ref = build(reference_table, *profile)
        n = n_steps[p]
        assert n_h[p] == ref[0] and np.array_equal(hid[p, :n], ref[2])
        assert np.array_equal(save[p, : n + 1], ref[3])
        assert np.allclose(data[p, :n], ref[4], rtol=ROUND_OFF, atol=ROUND_OFF * profile[0])
        assert np.allclose(rot[p, : n + 1], ref[5], rtol=0.0, atol=ROUND_OFF)
        assert np.allclose(gam[p, : n + 1], ref[6], rtol=0.0, atol=ROUND_OFF * profile[0])


def test_small_rotation_is_cos_and_sin_to_round_off():
    x = np.r_[np.linspace(-POLY_BELOW, POLY_BELOW, 2001), 1e-300, -3.0, 0.7, 40.0]
    for v in x:
        c, s = small_rotation(v)
        assert abs(c - math.cos(v)) <= 2.3e-16 and abs(s - math.sin(v)) <= 2.3e-16 * max(1, v)
