"""Sparse coding decomposition ``X ~= W C`` and the chain of basic motions.

``X`` is (n_frames, 3 N) with columns ``x1 y1 z1 x2 ...`` (normalised motion), ``W`` (n_frames, K)
holds the weight curves and ``C`` (K, 3 N) the sparse components. The algorithm follows
METHOD.md (SPLOCS with the group-lasso component step replaced by L2/L0 iterative hard
thresholding); the readings chosen where the paper is unclear:

* **Initialisation**, K times on the residual: the joint of largest residual energy; a rank-1 SVD
  of its (n_frames, 3) block gives the weight column; the component is ``w^T R / (w^T w)`` restricted
  to the ``f``-sparse support; subtract.
* **Weights**, per component: the least-squares column given the others, then the projection
  ``P_v``. ``signed`` (default) is ``w / max|w|``: with mean-subtracted motion it reaches the rank-K
  SVD bound at f = 1, while SPLOCS's non-negative ``max(0, w) / max(w)`` (``nonneg``) stalls above it.
  The projection's scale is moved into the component row, so normalising a weight curve never
  changes ``W C`` (the energy cannot rise in this step).
* **Components**: IHT ``C <- H_s(C - mu W^T (W C - X))`` in Gram form, with ``mu = 1 / ||W^T W||_2``
  (the classical IHT guarantee; the paper's ``2 / ||W^T W||`` sits on the stability boundary).
* **Sparsity unit**: ``H_s`` keeps the ``round(f K N)`` joint groups of largest norm over the whole of
  ``C`` (``thresholding="joint"``, default: the fraction of joints the components employ), or the
  ``round(f K 3N)`` largest entries (``"entry"``). A component row may thus use more or fewer
  joints than another; the fraction over ``C`` is ``f`` exactly when ``f K N`` is whole.
* **Stopping**: relative energy change below ``tol`` or ``max_iter`` outer iterations.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from scipy.linalg.lapack import dposv as _dposv, dsyevd as _dsyevd

from motionviewer.core.errors import ParameterError, check_range

__all__ = ["STEPS", "INITS", "Decomposition", "BasicMotions", "decompose", "decompose_levels", "hard_threshold",
           "joint_energy", "svd_bound", "THRESHOLDINGS", "WEIGHTS"]

log = logging.getLogger(__name__)
THRESHOLDINGS = ("joint", "entry")
WEIGHTS = ("signed", "nonneg")
_TINY = 1e-12


@dataclass(frozen=True, eq=False)
class Decomposition:
    """One sparse decomposition ``X ~= W C``.

    Attributes
    ----------
    W : ndarray, shape (n_frames, K)
        Weight curves, each max-normalised (``max |w| = 1``).
    C : ndarray, shape (K, 3 N)
        Sparse components.
    sparsity : float
    thresholding, weights : str
    n_iter : int
        Outer iterations run.
    converged : bool
        True when the relative energy change fell below ``tol``.
    energy : ndarray, shape (n_iter + 1,)
        ``||X - W C||_F^2`` after initialisation and after every iteration.
    """

    W: np.ndarray
    C: np.ndarray
    sparsity: float
    thresholding: str
    weights: str
    n_iter: int
    converged: bool
    energy: np.ndarray = field(repr=False)

    @property
    def n_components(self) -> int:
        return self.C.shape[0]

    def reconstruct(self) -> np.ndarray:
        """``W C``, shape (n_frames, 3 N)."""
        return self.W @ self.C

    @property
    def nnz_fraction(self) -> float:
        """Fraction of non-zero entries of ``C``."""
        return float(np.count_nonzero(self.C)) / self.C.size

    @property
    def joint_fraction(self) -> float:
        """Fraction of (component, joint) groups of ``C`` that are non-zero."""
        return float(np.count_nonzero(joint_energy(self.C))) / (self.C.shape[0] * (self.C.shape[1] // 3))


@dataclass(frozen=True, eq=False)
class BasicMotions:
    """The chain ``X = sum_i W_i C_i + R``.

    Attributes
    ----------
    levels : list of Decomposition
        One per basic motion, in the order extracted.
    residual : ndarray, shape (n_frames, 3 N)
        What is left after the last level.
    energy_share : ndarray, shape (n_levels,)
        Fraction of ``||X||^2`` each level removed.
    """

    levels: list
    residual: np.ndarray = field(repr=False)
    energy_share: np.ndarray

    def reconstruct(self) -> np.ndarray:
        """``sum_i W_i C_i``, shape (n_frames, 3 N)."""
        return sum(d.reconstruct() for d in self.levels)

    @property
    def n_iter(self) -> int:
        return int(sum(d.n_iter for d in self.levels))


def joint_energy(C) -> np.ndarray:
    """Energy of each joint in each component, shape (K, N), from ``C`` of shape (K, 3 N)."""
    C = np.asarray(C)
    return (C.reshape(C.shape[0], -1, 3) ** 2).sum(-1)


def _n_keep(sparsity, n_groups):
    return min(max(int(round(sparsity * n_groups)), 0), n_groups)


def hard_threshold(C, sparsity, thresholding="joint") -> np.ndarray:
    """``H_s``: keep the largest joint groups (or entries) of ``C`` so that a fraction ``sparsity`` remains.

    Parameters
    ----------
    C : ndarray, shape (K, 3 N)
    sparsity : float in [0, 1]
    thresholding : {"joint", "entry"}

    Returns
    -------
    ndarray, shape (K, 3 N)
        A copy with all but the ``round(sparsity * groups)`` largest groups set to zero.
    """
    K, D = C.shape
    joint = thresholding == "joint"
    score = joint_energy(C).ravel() if joint else np.abs(C).ravel()
    keep = _n_keep(sparsity, score.size)
    if keep >= score.size:
        return C.copy()
    if keep == 0:
        return np.zeros_like(C)
    kth = score.size - keep
    thr = np.partition(score, kth)[kth]
    mask = score >= thr
    if thr <= 0:
        mask = score > 0  # fewer non-zero groups than allowed: keep them all
    elif np.count_nonzero(mask) != keep:
        # ties at the threshold: keep exactly ``keep`` of them
        mask = np.zeros(score.size, bool)
        mask[np.argpartition(score, kth)[kth:]] = True
    if joint:
        return (C.reshape(K, -1, 3) * mask.reshape(K, -1, 1)).reshape(K, D)
    return C * mask.reshape(K, D)


def _project(w, weights):
    """``P_v`` and the scale it divided by (0 when the column dies)."""
    if weights == "signed":
        s = float(np.max(np.abs(w)))
        return (w / s, s) if s > _TINY else (np.zeros_like(w), 0.0)
    w = np.maximum(w, 0.0)
    s = float(w.max())
    return (w / s, s) if s > _TINY else (np.zeros_like(w), 0.0)


def _check(X, n_components, sparsity, thresholding, weights, max_iter, tol):
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] % 3:
        raise ParameterError(f"X must have shape (n_frames, 3 * n_joints), got {X.shape}")
    if X.shape[0] < 2:
        raise ParameterError(f"X needs at least 2 frames, got {X.shape[0]}")
    if not np.all(np.isfinite(X)):
        raise ParameterError("X holds NaN or infinite values")
    check_range("k (number of components)", n_components, 1, 500, integer=True)
    check_range("f (sparsity)", sparsity, 0, 1)
    if thresholding not in THRESHOLDINGS:
        raise ParameterError(f"thresholding must be one of {', '.join(THRESHOLDINGS)}, got {thresholding!r}")
    if weights not in WEIGHTS:
        raise ParameterError(f"weights must be one of {', '.join(WEIGHTS)}, got {weights!r}")
    check_range("max_iter", max_iter, 1, 100000, integer=True)
    check_range("tol", tol, 0, 1)
    return X


def _largest_eigenvalue(G) -> float:
    """``||G||_2`` of a symmetric positive semi-definite matrix."""
    if G.shape[0] == 1:
        return float(G[0, 0])
    w, _, info = _dsyevd(G, compute_v=0)
    return float(w[-1]) if info == 0 else float(np.linalg.eigvalsh(G)[-1])


def _energy(xx, G, B, C):
    """``||X - W C||^2`` from ``||X||^2``, ``G = W^T W`` and ``B = W^T X`` (no (F, 3N) product)."""
    return max(xx - 2.0 * float(np.einsum("ij,ij->", B, C)) + float(np.einsum("ij,ij->", G @ C, C)), 0.0)


def _update_weights(X, W, C, weights):
    """Least-squares weight curves given ``C``, projected with ``P_v``; the scale moves into ``C``."""
    K = C.shape[0]
    CCt = C @ C.T
    if weights == "signed":
        # the signed projection is only a scale, so all columns can be solved jointly (exact block step)
        live = np.diag(CCt) > _TINY
        if live.any():
            all_live = live.all()
            sub = CCt if all_live else CCt[np.ix_(live, live)]
            CX = (C if all_live else C[live]) @ X.T
            # LAPACK's SPD solver directly: numpy's wrappers cost more than the 10 x 10 solve itself
            _, sol, info = _dposv(sub, CX)
            Wl = sol.T if info == 0 else np.linalg.lstsq(sub, CX, rcond=None)[0].T
            scale = np.abs(Wl).max(axis=0)
            ok = scale > _TINY
            Wl /= np.where(ok, scale, 1.0)
            scale = np.where(ok, scale, 0.0)
            if all_live:
                W[:] = Wl
                C *= scale[:, None]
            else:
                W[:, live] = Wl
                C[live] *= scale[:, None]
        return
    # non-negative: one column at a time with the others fixed (block coordinate descent)
    XCt = X @ C.T
    for k in range(K):
        ckk = CCt[k, k]
        if ckk <= _TINY:
            continue
        w = (XCt[:, k] - W @ CCt[:, k]) / ckk + W[:, k]
        w, scale = _project(w, weights)
        W[:, k] = w
        C[k] *= scale
        CCt[k, :] *= scale
        CCt[:, k] *= scale
        XCt[:, k] *= scale


def _update_components(xx, G, B, C, sparsity, thresholding, step):
    """One IHT step on ``C``; returns the new ``C`` and its energy.

    ``mu = 1 / ||G||_2`` always decreases the energy (the classical guarantee, METHOD.md). With
    ``step="adaptive"`` the normalised-IHT step ``||g_S||^2 / ||W g_S||^2`` (g the gradient on
    the current support S; Blumensath & Davies 2010) and twice and four times it are tried as
    well, and the candidate of lowest energy is kept, so the energy still never rises. The longer
    steps let supports change where the short one is stuck: on the Bandai walks at f = 0.3 the
    error falls from 2.0x to 1.7x the SVD bound.
    """
    L = _largest_eigenvalue(G)
    if L <= _TINY:
        return C, _energy(xx, G, B, C)
    g = G @ C - B
    best = hard_threshold(C - g / L, sparsity, thresholding)
    e_best = _energy(xx, G, B, best)
    if step == "adaptive":
        gs = np.where(C != 0, g, 0.0)
        den = float(np.einsum("ij,ij->", G @ gs, gs))
        if den > _TINY:
            mu = float(np.einsum("ij,ij->", gs, gs)) / den
            for mult in (4.0, 2.0, 1.0):
                if mult * mu <= 1.0 / L:
                    break
                cand = hard_threshold(C - (mult * mu) * g, sparsity, thresholding)
                e = _energy(xx, G, B, cand)
                if e < e_best:
                    best, e_best = cand, e
    return best, e_best


STEPS = ("adaptive", "fixed")
INITS = ("best", "greedy", "greedy-dense")


def _greedy_init(X, K, sparsity, thresholding, weights, restrict):
    """METHOD.md's greedy initialisation on the residual, K times.

    ``restrict=True`` limits each new component to the ``f``-sparse support of its own row before it
    is subtracted (the paper's "restricted to a sparse support"); ``False`` subtracts the dense
    component and leaves the sparsity to the global threshold that follows.
    """
    F, D = X.shape
    N = D // 3
    W = np.zeros((F, K))
    C = np.zeros((K, D))
    xx = float(np.einsum("ij,ij->", X, X))
    row_keep = max(1, _n_keep(sparsity, N))
    R = X.copy()
    for k in range(K):
        e = (R.reshape(F, N, 3) ** 2).sum(axis=(0, 2))
        j = int(np.argmax(e))
        if e[j] <= _TINY * max(xx, 1.0):
            break  # the residual is exhausted: the remaining components stay zero
        u, s, _ = np.linalg.svd(R[:, 3 * j:3 * j + 3], full_matrices=False)
        w = u[:, 0] * s[0]
        if weights == "nonneg" and w.max() < -w.min():
            w = -w  # the rank-1 factor's sign is arbitrary: take the one the projection keeps
        w, _ = _project(w, weights)
        if not np.any(w):
            break
        c = (w @ R) / (w @ w)
        if restrict and row_keep < N:
            c = hard_threshold(c[None], row_keep / N, thresholding)[0]
        W[:, k], C[k] = w, c
        R -= np.outer(w, c)
    return W, hard_threshold(C, sparsity, thresholding)


def _iterate(X, xx, W, C, energies, n_max, sparsity, thresholding, weights, step, tol):
    """Alternate weight and component updates up to ``n_max`` times; returns (W, C, n_run, converged)."""
    for it in range(n_max):
        _update_weights(X, W, C, weights)
        G, B = W.T @ W, W.T @ X
        C, e = _update_components(xx, G, B, C, sparsity, thresholding, step)
        energies.append(e)
        prev = energies[-2]
        if prev <= _TINY * max(xx, 1.0) or abs(prev - e) <= tol * prev:
            return W, C, it + 1, True
    return W, C, n_max, False


#: iterations each initialisation runs before ``init="best"`` keeps the better one
RACE_ITERATIONS = 25


def decompose(X, n_components=10, sparsity=0.1, *, thresholding="joint", weights="signed",
              step="adaptive", init="best", max_iter=300, tol=1e-5) -> Decomposition:
    """Sparse decomposition ``X ~= W C``.

    Parameters
    ----------
    X : ndarray, shape (n_frames, 3 N)
        Normalised motion (mean pose subtracted).
    n_components : int
        ``K``. More components than the rank of ``X`` is allowed: the extra ones come out zero.
    sparsity : float in [0, 1]
        ``f``, the fraction of ``C`` kept non-zero (in joint groups or entries). ``f = 0`` gives
        the all-zero decomposition (the mean pose).
    thresholding : {"joint", "entry"}
    weights : {"signed", "nonneg"}
    step : {"adaptive", "fixed"}
        IHT step: ``fixed`` is ``1 / ||W^T W||_2`` only; ``adaptive`` (default) also tries the
        normalised-IHT step and keeps whichever lowers the energy more (see ``_update_components``).
    init : {"best", "greedy", "greedy-dense"}
        ``greedy`` is the paper's initialisation (each new component restricted to a sparse
        support before it is subtracted); ``greedy-dense`` subtracts dense components and leaves
        sparsity to the global threshold. Neither wins everywhere (on the Bandai walks at f = 0.3
        the happy walk ends at 2.1x the SVD bound from ``greedy`` and 1.8x from ``greedy-dense``;
        at f = 0.1 ``greedy`` is better on every clip), so ``best`` (default) runs both for
        ``RACE_ITERATIONS`` iterations and carries on with the one of lower energy.
    max_iter : int
        Cap on outer iterations (weights, then components), counting the race.
    tol : float
        Stop when the relative energy change of an iteration is below this.

    Returns
    -------
    Decomposition
    """
    X = _check(X, n_components, sparsity, thresholding, weights, max_iter, tol)
    if step not in STEPS:
        raise ParameterError(f"step must be one of {', '.join(STEPS)}, got {step!r}")
    if init not in INITS:
        raise ParameterError(f"init must be one of {', '.join(INITS)}, got {init!r}")
    F, D = X.shape
    K = int(n_components)
    xx = float(np.einsum("ij,ij->", X, X))
    if sparsity == 0:
        W, C = np.zeros((F, K)), np.zeros((K, D))
        return Decomposition(W, C, 0.0, thresholding, weights, 0, True, np.array([xx]))
    opts = (sparsity, thresholding, weights, step, tol)
    if init == "best":
        race = min(RACE_ITERATIONS, int(max_iter))
        runs = []
        for restrict in (True, False):
            W, C = _greedy_init(X, K, sparsity, thresholding, weights, restrict)
            energies = [_energy(xx, W.T @ W, W.T @ X, C)]
            runs.append((energies, *_iterate(X, xx, W, C, energies, race, *opts)))
        energies, W, C, n_iter, converged = min(runs, key=lambda r: r[0][-1])
    else:
        W, C = _greedy_init(X, K, sparsity, thresholding, weights, init == "greedy")
        energies = [_energy(xx, W.T @ W, W.T @ X, C)]
        n_iter, converged = 0, False
    if not converged and n_iter < max_iter:
        W, C, n_more, converged = _iterate(X, xx, W, C, energies, int(max_iter) - n_iter, *opts)
        n_iter += n_more
    log.debug("decompose: K=%d f=%.3f %d iterations, energy %.4g -> %.4g", K, sparsity, n_iter, energies[0], energies[-1])
    return Decomposition(W, C, float(sparsity), thresholding, weights, n_iter, converged, np.array(energies))


def decompose_levels(X, n_levels=1, n_components=10, sparsity=0.1, **kwargs) -> BasicMotions:
    """The chain of basic motions: ``n_levels`` decompositions, each of the previous residual.

    Parameters
    ----------
    X : ndarray, shape (n_frames, 3 N)
    n_levels : int
        ``m``.
    n_components : int or sequence of int
        ``K`` per level (one value for all, or one each).
    sparsity : float or sequence of float
        ``f_i`` per level.
    **kwargs
        Passed to :func:`decompose`.

    Returns
    -------
    BasicMotions
    """
    m = check_range("levels (number of basic motions)", n_levels, 1, 20, integer=True)
    ks = list(n_components) if np.ndim(n_components) else [n_components] * m
    fs = list(sparsity) if np.ndim(sparsity) else [sparsity] * m
    if len(ks) != m or len(fs) != m:
        raise ParameterError(f"give one k and one f for all levels or one per level ({m})")
    X = np.asarray(X, dtype=np.float64)
    total = float(np.einsum("ij,ij->", X, X))
    R = X.copy()
    levels, shares = [], []
    for k, f in zip(ks, fs):
        d = decompose(R, k, f, **kwargs)
        before = float(np.einsum("ij,ij->", R, R))
        R = R - d.reconstruct()
        after = float(np.einsum("ij,ij->", R, R))
        levels.append(d)
        shares.append((before - after) / total if total > 0 else 0.0)
    return BasicMotions(levels, R, np.array(shares))


def svd_bound(X, rank) -> float:
    """``||X - X_rank||_F``: the error of the best rank-``rank`` approximation (truncated SVD).

    No ``W C`` with ``K = rank`` can do better; this is the lower bound the decomposition is
    measured against.
    """
    s = np.linalg.svd(np.asarray(X, dtype=float), compute_uv=False)
    return float(np.sqrt(np.sum(s[int(rank):] ** 2)))
