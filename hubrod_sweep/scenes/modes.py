"""Frequencies at steady rotation (eqs. 29-31): an eigenproblem, no time stepping.

M x'' + 2 gamma G x' + (K0 - gamma^2 M) x = 0, x = (c, e), G = [[0, -M], [M, 0]].
Its state-space eigenvalues are +-i mu; for the isotropic rod the mu are exactly
|omega_k - gamma| and omega_k + gamma (``docs/model.md``), which the tests use as the check and
``shortcut_frequencies`` evaluates from one eigen-solve of (K0, M) for any gamma.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable, Mapping

import numpy as np

from hubrod_sweep.model import exact
from hubrod_sweep.model.recent import RecentValues
from hubrod_sweep.model.rod import RodModel
from hubrod_sweep.scenes import common
from hubrod_sweep.scenes import outputs as o


def orthonormal_stiffness(model: RodModel) -> np.ndarray:
    """K0 in M-orthonormal coordinates: L^-1 K0 L^-T with M = L L^T, symmetrised. (N, N)."""
    from scipy.linalg import cho_factor  # (late: the time-stepped scenes never need scipy)

    L = np.tril(cho_factor(model.M, lower=True)[0])
    Linv = np.linalg.inv(L)  # tiny and well-conditioned (M = I + rank one)
    K = Linv @ model.K0 @ Linv.T
    return 0.5 * (K + K.T)


def state_matrix(model: RodModel, gamma: float) -> np.ndarray:
    """First-order form y' = S y of eq. (29), y = (x, x'), in M-orthonormal coordinates; (4N, 4N).

    With M = L L^T and x = L^-T z the mass matrix becomes I, G becomes [[0, -I], [I, 0]],
    and the stiffness K = L^-1 K0 L^-T - gamma^2 I stays symmetric.
    """
    n = model.n
    K = orthonormal_stiffness(model) - gamma**2 * np.eye(n)
    zero = np.zeros((n, n))
    eye = np.eye(n)
    stiff = np.block([[K, zero], [zero, K]])
    gyro = np.block([[zero, -eye], [eye, zero]])
    return np.block([[np.zeros((2 * n, 2 * n)), np.eye(2 * n)], [-stiff, -2.0 * gamma * gyro]])


def rotating_frequencies(model: RodModel, gamma: float) -> np.ndarray:
    """All 2N rotating-frame frequencies mu >= 0 at speed ``gamma``, ascending; shape (2N,)."""
    lam = np.linalg.eigvals(state_matrix(model, gamma))  # LAPACK geev, balanced
    mu = np.sort(np.abs(lam.imag))
    return mu[1::2]  # each mu appears as the pair +-i mu


# Whirl labels: in the direction of the hub's rotation (seen from fixed axes) or against it.
FORWARD, BACKWARD = 1, -1
# Eigenvalues closer than this times ||S||_1 are one repeated eigenvalue. At exact crossings
# LAPACK splits them by at most 4e-17 ||S||; crossings missed by 1e-7 of gamma are apart by
# at least 7e-15 ||S|| (rods of N = 4, 8, 40).
DOUBLE_RTOL = 5e-16


def labelled_frequencies(model: RodModel, gamma: float) -> tuple[np.ndarray, ...]:
    """Rotating-frame frequencies with the branch each belongs to, from the eigenvectors.

    Returns mu (ascending), mode (k, 1-based) and whirl (FORWARD or BACKWARD), each (2N,).
    Each eigenvector is projected on the modes of the rod at rest; the modes are assigned two
    eigenvectors each, one to one, maximising the total share (``linear_sum_assignment``),
    which names the mode k. At a crossing the two vectors of the double frequency are any mix
    of the two branches, and naming each by its largest share alone could name one mode twice.
    The phase between the radial and tangential parts of that mode gives the direction of its
    whirl in the rotating frame; adding gamma gives it in fixed axes: forward (with the hub,
    mu = |omega_k - gamma|) or backward (mu = omega_k + gamma). The labels follow a branch
    through crossings, where sorting by value would swap them.
    """
    n = model.n
    S = state_matrix(model, gamma)
    lam, vec = np.linalg.eig(S)
    keep = lam.imag > 0  # one of each pair +-i mu; mu = 0 (gamma = omega_k) handled below
    if np.count_nonzero(keep) < 2 * n:
        keep = np.argsort(-lam.imag)[: 2 * n]
    lam, vec = lam[keep], vec[:, keep]
    vec = _split_double_frequencies(S, lam, vec)
    _, V = np.linalg.eigh(orthonormal_stiffness(model))
    zc, ze = V.T @ vec[:n], V.T @ vec[n : 2 * n]
    share = np.abs(zc) ** 2 + np.abs(ze) ** 2  # (mode, eigenvector)
    # two eigenvectors per mode, one to one, the total share largest (see above)
    from scipy.optimize import linear_sum_assignment

    slots, cols = linear_sum_assignment(np.vstack([share, share]), maximize=True)
    mode = np.empty(lam.size, dtype=np.int64)
    mode[cols] = slots % n + 1
    k = mode - 1
    cols = np.arange(lam.size)
    # e = -i c: c + i e turns forward in the rotating frame; read in the vector's own mode
    # (in a mixed vector the other branch's part is another mode's)
    turn = -np.sign(np.imag(np.conj(zc[k, cols]) * ze[k, cols]))
    mu = np.abs(lam.imag)
    whirl = np.where(turn * mu + gamma > 0, FORWARD, BACKWARD)
    for kk in range(1, n + 1):
        pair = np.nonzero(mode == kk)[0]
        if pair.size == 2 and whirl[pair[0]] == whirl[pair[1]]:
            # a degenerate pair (gamma = 0: any mix of the two whirls is an eigenvector):
            # the lower frequency is the forward one, |omega_k - gamma| <= omega_k + gamma
            lo, hi = pair[np.argsort(mu[pair], kind="stable")]
            whirl[lo], whirl[hi] = FORWARD, BACKWARD
    mu = np.abs(lam.imag)
    order = np.argsort(mu, kind="stable")
    return mu[order], mode[order], whirl[order]


def _split_double_frequencies(S: np.ndarray, lam: np.ndarray, vec: np.ndarray) -> np.ndarray:
    """``vec`` with the eigenvectors of each repeated eigenvalue replaced by an orthonormal
    basis of its eigenspace (the null space of S - lam I, by SVD).

    Where two branches cross, LAPACK's eigenvectors of the double eigenvalue can come out
    nearly parallel (measured: both 97-99.8 % in one mode, the other branch's mode all but
    absent), so no labelling could find both branches in them.
    """
    scale = np.linalg.norm(S, 1)
    order = np.argsort(lam.imag)
    vec = vec.copy()
    start = 0
    while start < order.size:
        stop = start + 1
        while (
            stop < order.size
            and lam[order[stop]].imag - lam[order[stop - 1]].imag <= DOUBLE_RTOL * scale
        ):
            stop += 1
        if stop - start > 1:
            cluster = order[start:stop]
            shift = lam[cluster].mean()
            _, _, vh = np.linalg.svd(S - shift * np.eye(S.shape[0]))
            vec[:, cluster] = vh[-cluster.size :].conj().T
        start = stop
    return vec


def rest_frequencies(model: RodModel) -> np.ndarray:
    """omega_k, square roots of the eigenvalues of (K0, M), ascending. Shape (N,)."""
    return model.frequencies()


def shortcut_frequencies(omega: np.ndarray, gamma: float) -> tuple[np.ndarray, ...]:
    """What ``labelled_frequencies`` returns (mu, mode, whirl, each (2N,)), in closed form from
    the rest frequencies ``omega`` (mode k = 1..N in this order) at steady speed ``gamma``.

    For the isotropic rod mode k whirls forward at mu = |omega_k - gamma| and backward at mu =
    |omega_k + gamma| (= omega_k + gamma for gamma >= 0), docs/model.md "Steady rotation". The
    whirl is the sign of the frequency seen from fixed axes, +omega_k for FORWARD and -omega_k
    for BACKWARD, so |omega_k - gamma| stays FORWARD past gamma = omega_k (where it is 0) and a
    branch keeps its label through crossings. Equal frequencies (gamma = 0, crossings) keep the
    order mode 1 forward, mode 1 backward, mode 2 forward, ...
    """
    omega = np.asarray(omega, dtype=float)
    n = omega.size
    mu = np.empty(2 * n)
    mu[0::2] = np.abs(omega - gamma)
    mu[1::2] = np.abs(omega + gamma)
    mode = np.repeat(np.arange(1, n + 1), 2)
    whirl = np.tile(np.array([FORWARD, BACKWARD]), n)
    order = np.argsort(mu, kind="stable")
    return mu[order], mode[order], whirl[order]


class RestFrequencyCache(RecentValues):
    """Rest frequencies of the last ``size`` rod models: one eigen-solve serves a gamma axis.

    Entries are looked up by a key that determines the model (the model object's identity,
    or its name and inputs) and hold the model, so an ``id`` is not reused while cached.
    Safe to share between threads; the arrays returned are read-only.
    """

    def get(self, key: Hashable, build: Callable[[], RodModel]) -> np.ndarray:
        """omega_k of the model ``key`` names; ``build()`` makes it on a miss. Shape (N,)."""
        return super().get(key, lambda: _with_frequencies(build()))[1]


def _with_frequencies(model: RodModel) -> tuple[RodModel, np.ndarray]:
    omega = np.array(rest_frequencies(model), dtype=float)
    omega.setflags(write=False)
    return model, omega


def steady_deflection(model: RodModel, gamma: float, delta: float) -> np.ndarray:
    """Steady centrifugal deflection c solving (K0 - gamma^2 M) c = gamma^2 delta a."""
    K = model.K0 - gamma**2 * model.M
    return np.linalg.solve(K, gamma**2 * delta * model.a)


# Values of the whirl coordinate: forward (with the hub), backward.
WHIRLS = (1, -1)
SCENE = o.Scene(
    name="modes",
    outputs=(
        o.Output(
            "frequency", ("mode",), "1", "rotating-frame natural frequency mu",
            "frequencies at steady speed gamma, ascending; NaN beyond those the model has",
        ),
        o.Output(
            "omega", ("mode",), "1", "natural frequency at rest",
            "omega_k of the non-rotating rod, ascending; NaN beyond those the model has",
        ),
        o.Output(
            "branch_frequency", ("branch_mode", "whirl"), "1",
            "rotating-frame frequency of each branch",
            "mu of rest mode k (branch_mode) whirling forward (whirl = 1: with the hub, "
            "|omega_k - gamma|) or backward (whirl = -1: omega_k + gamma), labelled from the "
            "eigenvectors so that a branch can be followed through crossings",
        ),
        o.Output(
            "critical_speed_ratio", (), "1", "critical hub speed ratio",
            "the steady speed |gamma| at which the lowest rotating-frame frequency vanishes: "
            "omega_1 of the rod at rest (isotropic rod, docs/model.md \"Steady rotation\"); a "
            "property of the rod, the same at every gamma",
        ),
        o.STATUS,
    ),
    time_stepped=False,
)  # fmt: skip


# Rest frequencies of recent rod models (shortcuts on): one eigen-solve per model for a gamma axis.
MODES_REST_CACHE = RestFrequencyCache(size=32)


def _modes_rest_frequencies(inputs: Mapping, model: RodModel | None) -> np.ndarray:
    """omega_k of the case's rod from ``MODES_REST_CACHE``, by model object or by inputs."""
    if model is not None:  # the worker passes one object per (model, alpha, beta, N)
        return MODES_REST_CACHE.get(("object", id(model)), lambda: model)
    key = (
        "inputs",
        inputs.get("model", "galerkin"),
        float(inputs["alpha"]),
        float(inputs["beta"]),
        int(inputs["N"]),
    )
    return MODES_REST_CACHE.get(key, lambda: common.build_model(inputs))


def simulate(
    inputs: Mapping,
    with_modal: bool = False,
    full_state: bool = False,
    model: RodModel | None = None,
) -> dict:
    """Rotating-frame frequencies at steady speed ``gamma`` and the rest frequencies.

    With ``inputs['shortcuts']`` (default true) they come from ``shortcut_frequencies`` with
    omega_k solved once per model; with it false, from the 4N x 4N state-space eigenproblem of
    each case (``labelled_frequencies``). Returns frequency (count,), omega (count,) (NaN
    beyond what the model has), branch_frequency (count, 2): mode k's forward [k - 1, 0] and
    backward [k - 1, 1] whirl branch, critical_speed_ratio (omega_1: mode 1's forward
    branch |omega_1 - gamma| vanishes at gamma = omega_1) and status.
    """
    count = int(inputs["count"])
    gamma = float(inputs["gamma"])
    if inputs.get("model") == "exact":
        # isotropic rod: mu = |omega_k - gamma|, omega_k + gamma exactly (docs/model.md)
        omega = exact.point_mass_frequencies(float(inputs["alpha"]), float(inputs["beta"]), count)
        mu, mode_k, whirl = shortcut_frequencies(omega, gamma)
    elif inputs.get("shortcuts", True):
        omega = _modes_rest_frequencies(inputs, model)
        mu, mode_k, whirl = shortcut_frequencies(omega, gamma)
    else:
        model = model or common.build_model(inputs)
        mu, mode_k, whirl = labelled_frequencies(model, gamma)
        omega = rest_frequencies(model)
    order = np.argsort(mu, kind="stable")
    frequency = np.full(count, np.nan)
    rest = np.full(count, np.nan)
    frequency[: min(count, mu.size)] = mu[order][:count]
    rest[: min(count, omega.size)] = omega[:count]
    branch = np.full((count, 2), np.nan)
    for f, k, w in zip(mu, mode_k, whirl, strict=True):
        if k <= count:
            branch[k - 1, 0 if w == FORWARD else 1] = f
    return {
        "frequency": frequency,
        "omega": rest,
        "branch_frequency": branch,
        "critical_speed_ratio": float(omega[0]),
        "status": 0,
    }
