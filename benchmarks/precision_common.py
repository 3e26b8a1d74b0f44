"""Shared pieces of the work-precision benchmarks: cases, references, scipy baselines, timing.

Imported by ``work_precision.py``, ``spatial_error.py``, ``rk4_roofline.py`` and
``kernel_speed.py`` (run as scripts from the repository root, so this directory is on
``sys.path``).

- Cases: the paper's Fig. 5 prescribed case (tau in [0, 60]) at N = 4 and N = 12 and its
  Fig. 8 torque case (tau in [0, 50]) at N = 4, all stored every 0.05.
- Error: the largest |tip error| over the stored samples divided by the largest |tip| of
  the reference, taken for tip_v and tip_w and the larger of the two kept (a relative
  l-inf on the trajectory, as ``core_timing.py``).
- Time: wall time of one whole case (model set-up and output packing included, compile
  excluded): a warm-up call, then the median of repeats.
- Baselines: scipy ``solve_ivp`` on a plain numpy right-hand side, what a user would write
  otherwise: the rotating-frame eq. (26) with M^-1 K0 and M^-1 a precomputed for the
  prescribed scene; the dense state-dependent mass matrix of eq. (23) solved at every call
  for the torque scene.
"""

from __future__ import annotations

import itertools
import math
import os
import statistics
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from hubrod_sweep.execute.worker import simulate
from hubrod_sweep.kernels import layout
from hubrod_sweep.kernels.dense_modes import modal_decoupling
from hubrod_sweep.kernels.rk4.solve import rk4_modal_solve
from hubrod_sweep.methods import rk4 as rk4_method
from hubrod_sweep.methods import step_limits, stepped
from hubrod_sweep.methods.step_limits import StabilityError
from hubrod_sweep.model import rod as modal
from hubrod_sweep.scenes import common as scenes
from hubrod_sweep.scenes import torque as torque_scene

TWO_PI = 2.0 * math.pi
# Sample spacing of every case (the paper's figures).
SAVE_DT = 0.05
# The paper's Fig. 5 case (prescribed spin-up, steady rotation, spin-down), tau in [0, 60].
FIG05 = {
    "alpha": 0.1,
    "beta": 1.0,
    "delta": 0.1,
    "gamma0": 0.2,
    "T": 15.0,
    "t_end": 60.0,
    "save_dt": SAVE_DT,
    "model": "galerkin",
}
# The paper's Fig. 8 case (torque-driven hub), tau in [0, 50].
FIG08 = {
    "alpha": 0.5,
    "beta": 1.0,
    "delta": 0.05,
    "E0": 1.0,
    "T": 40.0,
    "eta_h": 20.0,
    "eta_1": 0.01**2 / 8.0,
    "t_end": 50.0,
    "save_dt": SAVE_DT,
    "model": "galerkin",
}
# Repeats of a timing after its warm-up (the median is quoted) ...
REPEATS = 7
# ... cut down so that the repeats of one point take about this long (slow scipy runs).
REPEAT_BUDGET_SECONDS = 2.0
# Tolerance of the converged references (docs/model.md's fixed-axes form for the prescribed
# scene; the torque scene's DOP853 cross-check runs at TORQUE_CHECK_RTOL).
REFERENCE_RTOL = 1e-13
TORQUE_CHECK_RTOL = 1e-12
# Absolute tolerance of the references: rtol times this times the largest |tip| of the case.
REFERENCE_ATOL_SCALE = 1e-3
# Torque reference: RK4 at save_dt / TORQUE_REF_SUBSTEPS (error ~1e-13 at N = 4).
TORQUE_REF_SUBSTEPS = 256
# Modal cross-check of the prescribed reference at save_dt / MODAL_REF_SUBSTEPS.
MODAL_REF_SUBSTEPS = 8
# With --wait-idle, a timing starts once this share of the CPU time is idle. Other users
# share this 2-vCPU machine, and a busy neighbour vCPU slows a single-threaded kernel by up
# to 2x (measured: 177 against 310-330 ns per step), so both should be idle.
IDLE_NEEDED = 0.9
# Sampling interval of the idle measurement.
IDLE_SAMPLE_SECONDS = 1.0
# A timing batch lasts at least this long (the load of other processes is measured over it,
# at the 10 ms resolution of /proc/stat) ...
MIN_BATCH_SECONDS = 0.5
# ... and is repeated (after waiting up to IDLE_WAIT_SECONDS for an idle CPU, at most
# LOAD_RETRIES times) if other processes used more than OTHER_LOAD_MAX cores meanwhile.
OTHER_LOAD_MAX = 0.15
LOAD_RETRIES = 3
IDLE_WAIT_SECONDS = 120.0
# Kernel clock ticks per second (the unit of /proc/stat).
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


@dataclass(frozen=True)
class Case:
    """One benchmark case: a scene and its inputs (without method and dt)."""

    name: str
    scene: str
    inputs: dict = field(hash=False)

    @property
    def n(self) -> int:
        return int(self.inputs["N"])

    @property
    def tau(self) -> np.ndarray:
        return scenes.time_grid(self.inputs["t_end"], self.inputs["save_dt"], 1.0).tau


def cases(t_end: float | None = None) -> dict[str, Case]:
    """The three benchmark cases, optionally cut to ``t_end`` (quick runs)."""
    out = {}
    for name, scene, base, n in (
        ("fig05_N4", "prescribed", FIG05, 4),
        ("fig05_N12", "prescribed", FIG05, 12),
        ("fig08_N4", "torque", FIG08, 4),
    ):
        inputs = {**base, "N": n}
        if t_end is not None:
            inputs["t_end"] = min(t_end, inputs["t_end"])
        out[name] = Case(name, scene, inputs)
    return out


def with_n(case: Case, n: int) -> Case:
    """The same case with ``n`` modes."""
    return Case(f"{case.name.split('_N')[0]}_N{n}", case.scene, {**case.inputs, "N": n})


# --------------------------------------------------------------------------- error, time


def tip_error(tip_v, tip_w, ref_v, ref_w) -> float:
    """max over samples of |tip error| / max |tip|, the larger of the v and w figures."""
    err = 0.0
    for x, ref in ((tip_v, ref_v), (tip_w, ref_w)):
        diff = np.abs(np.asarray(x) - ref).max()
        err = max(err, float(diff / np.abs(ref).max()))
    return err if np.isfinite(err) else math.inf


def _machine_busy_seconds() -> float:
    """CPU seconds all CPUs have spent busy since boot (from /proc/stat)."""
    with open("/proc/stat") as f:
        fields = [int(x) for x in f.readline().split()[1:]]
    busy = sum(fields) - fields[3] - fields[4]  # all but idle and iowait
    return busy / CLOCK_TICKS


def _own_cpu_seconds() -> float:
    """CPU seconds this process has used."""
    t = os.times()
    return t.user + t.system


def other_load(fn, n: int) -> tuple[list[float], float]:
    """Wall times of ``n`` calls of ``fn`` and the other processes' load meanwhile [cores]."""
    busy0, own0, wall0 = _machine_busy_seconds(), _own_cpu_seconds(), time.perf_counter()
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    wall = time.perf_counter() - wall0
    others = (_machine_busy_seconds() - busy0) - (_own_cpu_seconds() - own0)
    return times, max(0.0, others) / max(wall, 1e-9)


def timed(
    fn,
    repeats: int = REPEATS,
    budget: float = REPEAT_BUDGET_SECONDS,
    min_batch: float = MIN_BATCH_SECONDS,
    retries: int = LOAD_RETRIES,
):
    """Warm ``fn`` up, then time it; returns (median seconds, repeats, result, other load).

    At least ``repeats`` calls and at least ``min_batch`` seconds of them (so that the load
    of other processes can be measured over the batch), at most ``budget`` seconds' worth
    judged from the warm-up call (at least one call: slow scipy runs get few repeats).
    If other processes used more than OTHER_LOAD_MAX cores during the batch (this
    2-vCPU machine is shared, and a busy neighbour slows a kernel up to 2x), the batch
    is repeated after waiting for an idle CPU, up to ``retries`` times; the quietest
    batch is kept; its load (cores used by other processes) is returned.
    """
    t0 = time.perf_counter()
    result = fn()
    warm = time.perf_counter() - t0
    if warm < budget:
        # a second call sizes the batch (the first may include loading compiled code)
        t0 = time.perf_counter()
        fn()
        warm = time.perf_counter() - t0
    warm = max(warm, 1e-9)
    n = max(repeats, math.ceil(min_batch / warm))
    n = int(max(1, min(n, budget // warm)))
    best = None
    for attempt in range(retries + 1):
        times, load = other_load(fn, n)
        if best is None or load < best[1]:
            best = (times, load)
        if load <= OTHER_LOAD_MAX or attempt == retries:
            break
        wait_for_idle(IDLE_WAIT_SECONDS)
    return statistics.median(best[0]), n, result, best[1]


def idle_fraction(seconds: float = IDLE_SAMPLE_SECONDS) -> float:
    """Share of the machine's CPU time that was idle over ``seconds`` (from /proc/stat)."""

    def sample() -> tuple[int, int]:
        with open("/proc/stat") as f:
            fields = [int(x) for x in f.readline().split()[1:]]
        return fields[3] + fields[4], sum(fields)  # idle + iowait, total

    idle0, total0 = sample()
    time.sleep(seconds)
    idle1, total1 = sample()
    return (idle1 - idle0) / max(1, total1 - total0)


def wait_for_idle(max_wait: float) -> float:
    """Wait (at most ``max_wait`` s) until IDLE_NEEDED of the CPU time is idle; the share."""
    if max_wait <= 0:
        return math.nan
    deadline = time.monotonic() + max_wait
    idle = idle_fraction()
    while idle < IDLE_NEEDED and time.monotonic() < deadline:
        idle = idle_fraction()
    return idle


# --------------------------------------------------------------------------- engine runs


def engine_inputs(case: Case, method: str, dt: float) -> dict:
    """Inputs of one engine run of ``case``."""
    return {**case.inputs, "integrator": method, "dt": float(dt)}


def rk4_stable(case: Case, dt: float) -> bool:
    """Whether RK4 accepts ``dt`` for this case (``methods.step_limits.rk4_step``'s check)."""
    try:
        step_limits.rk4_step(
            case.scene, engine_inputs(case, "rk4", dt), scenes.build_model(case.inputs)
        )
    except StabilityError:
        return False
    return True


def engine_steps(case: Case, dt: float) -> int:
    """Number of steps the engine takes (steps of at most dt that land on every node)."""
    T = case.inputs["T"]
    breaks = (T, 2 * T, 3 * T) if case.scene == "prescribed" else (T,)
    grid = scenes.time_grid(case.inputs["t_end"], case.inputs["save_dt"], dt, breaks)
    return int(sum(max(int(math.ceil(s / dt - 1e-9)), 1) for s in np.diff(grid.nodes)))


def run_engine(case: Case, method: str, dt: float) -> dict:
    """One case through the public per-case entry point ``execute.worker.simulate``."""
    return simulate(case.scene, engine_inputs(case, method, dt))


def kernel_call(case: Case, dt: float):
    """A closure running the scene's RK4 kernel alone on arguments built once.

    No per-case set-up is timed. Both scenes run in modal coordinates, as the rk4 method
    runs them (``kernels.rk4.solve.rk4_modal_solve``, probe rows from
    ``methods.rk4.MODAL_PROBES``).
    """
    inputs = engine_inputs(case, "rk4", dt)
    model = scenes.build_model(inputs)
    to_modal = rk4_method.MODAL_PROBES[case.scene]
    w2, phi, phi_a = modal_decoupling(model.M, model.K0, model.a)
    prm = np.zeros(layout.N_PARAMS)
    prm[layout.P_T], prm[layout.P_DELTA] = inputs["T"], inputs["delta"]
    T = inputs["T"]
    if case.scene == "prescribed":
        prm[layout.P_AMP] = inputs["gamma0"]
        breaks, offset, nq = (T, 2 * T, 3 * T), 0, 2 * model.n
    else:
        prm[layout.P_AMP] = inputs["E0"]
        prm[layout.P_JEFF] = torque_scene.j_eff(
            model, inputs["eta_h"], inputs["eta_1"], inputs["delta"]
        )
        breaks, offset, nq = (T,), 1, 2 * model.n + 1
    grid = scenes.time_grid(inputs["t_end"], inputs["save_dt"], dt, breaks)
    probe = to_modal(scenes.probes(model, offset, nq, False), phi)
    n_mon = len(scenes.MONITORED)
    samples = np.full((grid.tau.size, probe.shape[0]), np.nan)
    peaks = np.zeros(n_mon)
    ny = probe.shape[1]

    def call():
        rk4_modal_solve(  # (from rest each time: the kernel integrates its state in place)
            stepped.SCENE_IDS[case.scene], prm, w2, phi_a, np.zeros(ny), grid.nodes, grid.save_rows,
            dt, probe, n_mon, scenes.DIVERGENCE_BOUND, samples, peaks,
        )  # fmt: skip
        return samples

    return call


# --------------------------------------------------------------------------- scipy


def speed_profile(t: float, gamma0: float, T: float) -> tuple[float, float]:
    """gamma, gamma' of eq. (27) in plain Python (as a user would write it)."""
    s = TWO_PI * t / T
    if t <= 0.0:
        return 0.0, 0.0
    if t <= T:
        return gamma0 * t / T - gamma0 / TWO_PI * math.sin(s), gamma0 / T * (1 - math.cos(s))
    if t <= 2 * T:
        return gamma0, 0.0
    if t <= 3 * T:
        g = -gamma0 * (t - 3 * T) / T + gamma0 / TWO_PI * math.sin(s)
        return g, -gamma0 / T * (1 - math.cos(s))
    return 0.0, 0.0


def prescribed_rhs(case: Case):
    """y' of eq. (26) for y = (c, e, c', e'), with A = M^-1 K0 and b = M^-1 a precomputed."""
    inp = case.inputs
    m = modal.galerkin(inp["alpha"], inp["beta"], inp["N"])
    n = m.n
    Minv = np.linalg.inv(m.M)
    A, b = Minv @ m.K0, Minv @ m.a
    g0, T, delta = inp["gamma0"], inp["T"], inp["delta"]

    def rhs(t, y):
        c, e, cd, ed = y[:n], y[n : 2 * n], y[2 * n : 3 * n], y[3 * n :]
        g, gd = speed_profile(t, g0, T)
        cdd = 2 * g * ed - A @ c + g * g * c + gd * e + g * g * delta * b
        edd = -2 * g * cd - A @ e + g * g * e - gd * c - gd * delta * b
        return np.concatenate((cd, ed, cdd, edd))

    return rhs, np.zeros(4 * n), m


def torque_rhs(case: Case):
    """y' of eq. (23) for y = (theta, c, e, gamma, c', e'): dense mass matrix, solved per call."""
    inp = case.inputs
    m = modal.galerkin(inp["alpha"], inp["beta"], inp["N"])
    n = m.n
    M, K0, a = m.M, m.K0, m.a
    delta, E0, T = inp["delta"], inp["E0"], inp["T"]
    eta = inp["eta_h"] + inp["eta_1"]
    nq = 2 * n + 1
    big = np.zeros((nq, nq))
    big[1 : n + 1, 1 : n + 1] = M
    big[n + 1 :, n + 1 :] = M

    def rhs(t, y):
        c, e = y[1 : n + 1], y[n + 1 : nq]
        g, cd, ed = y[nq], y[nq + 1 : nq + 1 + n], y[nq + 1 + n :]
        Mc, Me, Mcd, Med = M @ c, M @ e, M @ cd, M @ ed
        big[0, 0] = eta + delta**2 * m.m_t + 2 * delta * a @ c + c @ Mc + e @ Me
        big[0, 1 : n + 1] = big[1 : n + 1, 0] = -Me
        big[0, n + 1 :] = big[n + 1 :, 0] = Mc + delta * a
        torque = E0 * math.sin(TWO_PI * t / T) if 0.0 < t < T else 0.0
        force = np.concatenate(
            (
                [torque - 2 * g * (delta * a @ cd + c @ Mcd + e @ Med)],
                2 * g * Med + g * g * (delta * a + Mc) - K0 @ c,
                -2 * g * Mcd + g * g * Me - K0 @ e,
            )
        )
        return np.concatenate(([g], cd, ed, np.linalg.solve(big, force)))

    return rhs, np.zeros(2 * nq), m


def run_scipy(case: Case, method: str, rtol: float, atol: float) -> dict:
    """One solve_ivp run over the case's interval, sampled at its stored times.

    One call over the whole interval with ``t_eval`` (the adaptive step control deals with
    the jumps of gamma''), from building the model to the tip series.

    Returns
    -------
    dict: tip_v, tip_w (n_save,), nfev, success.
    """
    build = prescribed_rhs if case.scene == "prescribed" else torque_rhs
    rhs, y0, m = build(case)
    tau = case.tau
    sol = solve_ivp(
        rhs, (0.0, tau[-1]), y0, method=method, rtol=rtol, atol=atol, t_eval=tau
    )  # fmt: skip
    n = m.n
    c0 = 0 if case.scene == "prescribed" else 1
    tip_v = np.full(tau.size, np.nan)
    tip_w = np.full(tau.size, np.nan)
    k = sol.y.shape[1]
    tip_v[:k] = m.tip @ sol.y[c0 : c0 + n]
    tip_w[:k] = m.tip @ sol.y[c0 + n : c0 + 2 * n]
    return {"tip_v": tip_v, "tip_w": tip_w, "nfev": int(sol.nfev), "success": bool(sol.success)}


# --------------------------------------------------------------------------- references


def fixed_axes_reference(case: Case, rtol: float, atol: float) -> dict:
    """tip_v, tip_w of the prescribed scene from docs/model.md's fixed-axes form, by DOP853.

    M Z'' + K0 Z = delta a (gamma^2 - i gamma') e^{i theta}, Z = (c + i e) e^{i theta}:
    constant coefficients, integrated piecewise between the profile's breakpoints (so
    that no step straddles a jump of gamma''), back to the rotating frame at the samples.
    """
    inp = case.inputs
    m = modal.galerkin(inp["alpha"], inp["beta"], inp["N"])
    n = m.n
    Minv = np.linalg.inv(m.M)
    MinvK, Minva = Minv @ m.K0, Minv @ m.a
    g0, T, delta = inp["gamma0"], inp["T"], inp["delta"]

    def rhs(t, y):
        X, Y, Xd, Yd, theta = y[:n], y[n : 2 * n], y[2 * n : 3 * n], y[3 * n : 4 * n], y[-1]
        g, gd = speed_profile(t, g0, T)
        force = delta * (g * g - 1j * gd) * np.exp(1j * theta)
        Zdd = force * Minva - MinvK @ (X + 1j * Y)
        return np.concatenate((Xd, Yd, Zdd.real, Zdd.imag, [g]))

    tau = case.tau
    breaks = [0.0] + [x for x in (T, 2 * T, 3 * T) if x < tau[-1]] + [float(tau[-1])]
    y = np.zeros(4 * n + 1)
    states = np.empty((tau.size, 4 * n + 1))
    nfev = 0
    for lo, hi in itertools.pairwise(breaks):
        sel = (tau >= lo) & (tau <= hi)
        t_eval = np.union1d(tau[sel], [hi])
        sol = solve_ivp(rhs, (lo, hi), y, method="DOP853", rtol=rtol, atol=atol, t_eval=t_eval)
        if not sol.success:
            raise RuntimeError(f"fixed-axes reference failed: {sol.message}")
        nfev += sol.nfev
        states[sel] = sol.y.T[np.isin(t_eval, tau[sel])]
        y = sol.y[:, -1]
    Z = states[:, :n] + 1j * states[:, n : 2 * n]
    rot = Z * np.exp(-1j * states[:, -1])[:, None]  # c + i e
    return {"tip_v": rot.real @ m.tip, "tip_w": rot.imag @ m.tip, "nfev": nfev}


def reference(case: Case, check: bool = True) -> dict:
    """The converged tip series of ``case`` and how it was obtained and checked.

    Prescribed: the fixed-axes DOP853 solution at REFERENCE_RTOL, checked against the modal
    method at save_dt / MODAL_REF_SUBSTEPS. Torque: RK4 at save_dt / TORQUE_REF_SUBSTEPS,
    checked against DOP853 at TORQUE_CHECK_RTOL on the dense numpy right-hand side.

    Returns
    -------
    dict: tip_v, tip_w, how (str), check (str), check_difference (relative l-inf between
    the reference and its check; NaN without ``check``).
    """
    save_dt = case.inputs["save_dt"]
    if case.scene == "prescribed":
        # the modal run (a few ms) sets the scale of the absolute tolerance, and checks
        other = run_engine(case, "modal", save_dt / MODAL_REF_SUBSTEPS)
        atol = REFERENCE_RTOL * REFERENCE_ATOL_SCALE * tip_scale(other)
        ref = fixed_axes_reference(case, REFERENCE_RTOL, atol)
        how = f"fixed-axes DOP853, rtol {REFERENCE_RTOL:g} ({ref['nfev']} evaluations)"
        check_how = f"modal method, dt = save_dt / {MODAL_REF_SUBSTEPS}"
    else:
        ref = run_engine(case, "rk4", save_dt / TORQUE_REF_SUBSTEPS)
        how = f"RK4, dt = save_dt / {TORQUE_REF_SUBSTEPS}"
        check_how = f"scipy DOP853 (dense numpy rhs), rtol {TORQUE_CHECK_RTOL:g}"
        scale = float(np.abs(ref["tip_v"]).max())
        other = (
            run_scipy(case, "DOP853", TORQUE_CHECK_RTOL, TORQUE_CHECK_RTOL * scale)
            if check
            else None
        )
    diff = (
        tip_error(other["tip_v"], other["tip_w"], ref["tip_v"], ref["tip_w"]) if check else math.nan
    )
    return {
        "tip_v": np.asarray(ref["tip_v"]),
        "tip_w": np.asarray(ref["tip_w"]),
        "how": how,
        "check": check_how,
        "check_difference": diff,
    }


def tip_scale(ref: dict) -> float:
    """Largest |tip| of a reference (the scale of the scipy runs' absolute tolerance)."""
    return float(max(np.abs(ref["tip_v"]).max(), np.abs(ref["tip_w"]).max()))
