"""Sparse coding decomposition ``X ~= W C`` and the chain of basic motions.

``X`` is (n_frames, 3 N) with columns ``x1 y1 z1 x2 ...`` (normalised motion), ``W`` (n_frames, K)
holds the weight curves and ``C`` (K, 3 N) the sparse components. The algorithm follows
METHOD.md (SPLOCS with the group-lasso component step replaced by L2/L0 iterative hard
thresholding); the readings chosen where the paper is unclear:

* **Initialisation**, K times on the residual: the joint of largest residual energy; a rank-1 SVD
  of its (n_frames, 3) block gives the weight column (its sign: the largest entry positive, since
  an SVD's depends on the LAPACK build); the component is ``w^T R / (w^T w)`` restricted to the
  ``f``-sparse support; subtract.
* **Weights**, per component: the least-squares column given the others, then the projection
  ``P_v``. ``signed`` (default) is ``w / max|w|``: with mean-subtracted motion it reaches the rank-K
  SVD bound at f = 1, while SPLOCS's non-negative ``max(0, w) / max(w)`` (``nonneg``) stalls above it.
  The projection's scale is moved into the component row, so normalising a weight curve never
  changes ``W C`` (the energy cannot rise in this step).
* **Components** (``solver="iht"``, the paper's): IHT ``C <- H_s(C - mu W^T (W C - X))`` in Gram
  form, with ``mu = 1 / ||W^T W||_2`` (the classical IHT guarantee; the paper's ``2 / ||W^T W||``
  sits on the stability boundary).
* **Components** (``solver="exact"``, default for K <= 12): the exact minimiser over ``C`` of the
  same sparsity-constrained problem for fixed weights (:func:`exact_components`), alternated with
  exact weights that are extrapolated between steps. It never does worse than IHT on the real
  clips and is what beats SparsePCA everywhere (docs/method.md has the measurements).
* **Sparsity unit**: ``H_s`` keeps the ``round(f K N)`` joint groups of largest norm over the whole of
  ``C`` (``thresholding="joint"``, default: the fraction of joints the components employ), or the
  ``round(f K 3N)`` largest entries (``"entry"``). A component row may thus use more or fewer
  joints than another; the fraction over ``C`` is ``f`` exactly when ``f K N`` is whole.
* **Stopping**: relative energy change below ``tol`` or ``max_iter`` outer iterations.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import logging
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from motionviewer.core.svd import svd
from motionviewer.core.errors import ParameterError, check_range

try:  # the compiled component step (motionviewer/core/_sparse.c, built by setup.py)
    from motionviewer.core import _sparse
except ImportError:  # not built: the numpy path below gives the same components, slower
    _sparse = None  # type: ignore[assignment]

__all__ = ["STEPS", "INITS", "SOLVERS", "EXACT_MAX_K", "solver_note", "Decomposition", "BasicMotions", "decompose",
           "decompose_levels", "exact_components", "hard_threshold", "joint_energy", "svd_bound",
           "THRESHOLDINGS", "WEIGHTS"]

log = logging.getLogger(__name__)
THRESHOLDINGS = ("joint", "entry")
WEIGHTS = ("signed", "nonneg")
_TINY = 1e-12
_LAPACK: Any = None


def _lapack() -> Any:
    """scipy's LAPACK wrappers, imported when an IHT or non-negative step first needs them.

    The default exact solver with signed weights never does (its least squares are numpy's and the
    compiled kernel's), and importing scipy.linalg costs a command about 150 ms of start-up, a
    third of a whole ``synth`` run. Its BLAS gets the one-thread limit the process asked for.
    """
    global _LAPACK
    if _LAPACK is None:
        from scipy.linalg import lapack

        from motionviewer.core.blas import limit_new_libraries

        limit_new_libraries()
        _LAPACK = lapack
    return _LAPACK


#: magnitudes beyond which (or below whose inverse) decompose rescales its input first
_EXTREME = 1e100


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
        total = np.zeros_like(self.residual)
        for d in self.levels:
            total += d.reconstruct()
        return total

    @property
    def n_iter(self) -> int:
        return int(sum(d.n_iter for d in self.levels))


def joint_energy(C: np.ndarray) -> np.ndarray:
    """Energy of each joint in each component, shape (K, N), from ``C`` of shape (K, 3 N)."""
    C = np.asarray(C)
    return (C.reshape(C.shape[0], -1, 3) ** 2).sum(-1)


def _n_keep(sparsity, n_groups):
    return min(max(int(round(sparsity * n_groups)), 0), n_groups)


def hard_threshold(C: np.ndarray, sparsity: float, thresholding: str = "joint") -> np.ndarray:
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
    w, _, info = _lapack().dsyevd(G, compute_v=0)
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
            _, sol, info = _lapack().dposv(sub, CX)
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
SOLVERS = ("auto", "exact", "iht")
INITS = ("best", "greedy", "greedy-dense")


def _greedy_init(X, K, sparsity, thresholding, weights, restrict):
    """METHOD.md's greedy initialisation on the residual, K times.

    ``restrict=True`` limits each new component to the ``f``-sparse support of its own row before it
    is subtracted (the paper's "restricted to a sparse support"); ``False`` subtracts the dense
    component and leaves the sparsity to the global threshold that follows.

    The weight curve of each component is the leading left singular vector of its joint's
    residual block times its singular value, with the sign that makes its largest-magnitude
    entry positive: an SVD's own sign depends on the LAPACK build, and a component's sign means
    nothing (the synthesis matches components up to sign). The compiled kernel takes the whole
    loop where it is built (``_sparse.greedy``: about 0.13 ms on a Bandai walk against numpy's
    0.6-1 ms, most of that the call overhead of ten small operations per component); this is its
    numpy oracle.
    """
    F, D = X.shape
    N = D // 3
    row_keep = max(1, _n_keep(sparsity, N))
    restrict = restrict and row_keep < N
    if _sparse is not None:
        W = np.zeros((F, K))
        C = np.zeros((K, D))
        keep = _n_keep(row_keep / N, N if thresholding == "joint" else D) if restrict else 0
        _sparse.greedy(np.ascontiguousarray(X, dtype=np.float64), F, D, K, keep, 3 if thresholding == "joint" else 1,
                       int(weights == "nonneg"), W, C)
        return W, hard_threshold(C, sparsity, thresholding)
    # The residual R = X - W C is never formed: each step needs only its joint energies (kept per
    # column and updated by the new component), the block R_j of the chosen joint (three columns,
    # from X and the components so far) and w^T R = w^T X - (w^T W) C. Same components as
    # subtracting w c from an (F, 3N) residual every time, to rounding (1e-14 on the real clips),
    # in two thirds of the time; it runs twice per decomposition.
    W = np.zeros((F, K))
    C = np.zeros((K, D))
    col = np.einsum("ij,ij->j", X, X)
    xx = float(col.sum())
    for k in range(K):
        e = col.reshape(N, 3).sum(axis=1)
        j = int(np.argmax(e))
        if e[j] <= _TINY * max(xx, 1.0):
            break  # the residual is exhausted: the remaining components stay zero
        Rj = X[:, 3 * j:3 * j + 3] - W[:, :k] @ C[:k, 3 * j:3 * j + 3]
        u, s, _ = svd(Rj, full_matrices=False)
        w = u[:, 0] * s[0]
        if w[int(np.argmax(np.abs(w)))] < 0:
            w = -w  # the sign an SVD leaves is arbitrary: the largest entry positive (what P_v keeps)
        w, scale = _project(w, weights)
        if scale == 0.0:
            break
        ww = float(w @ w)
        g = w @ X - (w @ W[:, :k]) @ C[:k]
        c = g / ww
        if restrict:
            c = hard_threshold(c[None], row_keep / N, thresholding)[0]
        W[:, k], C[k] = w, c
        col -= c * (2.0 * g - ww * c)  # ||R_d - w c_d||^2 = ||R_d||^2 - 2 c_d w^T R_d + c_d^2 w^T w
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


# ---------------------------------------------------------------------------------------------
# The exact component step (solver="exact")
#
# Given W, the best C under the sparsity budget separates by column group (an entry, or a joint's
# three coordinates): for each group and each number r of components it may use, the best subset
# of r components is a least-squares problem on G_SS = W_S^T W_S, and K <= EXACT_MAX_K leaves few
# enough subsets (2^K - 1) to try them all; an exact allocation (_allocate) then shares the budget
# between the groups. This is the exact minimiser over C, where one IHT step is only a descent
# step, and it is what lets the supports move where IHT stalls (benchmarks/decomposition.py).
# ---------------------------------------------------------------------------------------------

#: largest K the exact solver enumerates (2^K - 1 subsets per step); above it ``auto`` uses IHT
EXACT_MAX_K = 12


def solver_note(solver: str, n_components: int) -> str | None:
    """One line saying that ``solver="auto"`` switched to the paper's IHT step, or ``None``.

    Above :data:`EXACT_MAX_K` components ``auto`` cannot enumerate the subsets and runs IHT, which
    is slower and less accurate at the same sparsity (on a Bandai walk at k = 13 it hit the
    300-iteration cap: 2.2 s against 0.17 s at k = 12); the command line and the viewer's status
    bar say so instead of switching without a word.

    Parameters
    ----------
    solver : {"auto", "exact", "iht"}
    n_components : int
        k, the components per basic motion.

    Returns
    -------
    note : str or None
        ``None`` unless ``solver`` is ``"auto"`` and ``n_components > EXACT_MAX_K``.
    """
    if solver != "auto" or int(n_components) <= EXACT_MAX_K:
        return None
    return (f"k {int(n_components)} is above {EXACT_MAX_K}: solver auto runs the paper's IHT step (the exact step "
            f"enumerates 2^k subsets), slower and less accurate; k <= {EXACT_MAX_K} keeps the exact one")


@functools.lru_cache(maxsize=None)
def _subset_plan(K):
    """Every non-empty subset of ``range(K)``, size by size in lexicographic order.

    Returns ``(levels, n)``: per size r = 1..K a tuple ``(S, parent, offset, k, gk, lin_last,
    lin_k)`` with ``S`` (n_r, r) the subsets, ``parent`` (n_r,) the row in level r-1 of ``S``
    without its last element, ``offset`` the first row of the level in the flat list of all
    ``n = 2^K - 1`` subsets and ``k`` each subset's last element; the other three are the flat
    indices :func:`_whitening_rows` gathers and scatters with (they depend on K only, so cached).
    """
    levels: list[tuple[Any, ...]] = []  # (S, parent, offset, k, gk, lin_last, lin_k)
    pos: dict[tuple[int, ...], int] = {(): -1}
    off = 0
    for r in range(1, K + 1):
        combos = list(itertools.combinations(range(K), r))
        S = np.array(combos, dtype=np.intp).reshape(-1, r)
        parent = np.array([pos[c[:-1]] for c in combos], dtype=np.intp)
        k = S[:, -1].copy()
        at = np.arange(off, off + len(S))
        gk = (S[:, :-1] * K + k[:, None])
        lin_last = (at[:, None] * K + S[:, :-1]).ravel()
        lin_k = at * K + k
        for a in (S, parent, k, gk, lin_last, lin_k):
            a.flags.writeable = False
        levels.append((S, parent, off, k, gk, lin_last, lin_k))
        pos = {c: i for i, c in enumerate(combos)}
        off += len(combos)
    return tuple(levels), off


def _whitening_rows(G, r_max):
    """For every subset S with ``|S| <= r_max``, the last row of ``L_S^-1`` (``L_S L_S^T = G_SS``).

    Scattered into a (n_subsets, K) matrix ``M`` so that ``(M @ B)[S]`` is the coordinate that the
    last element of S adds to its parent's whitened projection; the gain of S on a column is then
    the sum of these squares along its prefixes. A near-dependent element (Schur complement below
    1e-10 of its diagonal) gets a zero row: it adds nothing, so no subset holding it is preferred.
    """
    K = G.shape[0]
    levels, n_all = _subset_plan(K)
    n = levels[r_max][2] if r_max < K else n_all
    rows = np.zeros(n * K)
    g = np.ascontiguousarray(G).ravel()
    diag = np.diag(G)
    floor = 1e-10 * np.maximum(diag, _TINY)
    inv = 1.0 / np.sqrt(np.where(diag > _TINY * max(float(diag.max()), _TINY), diag, np.inf))
    rows[levels[0][6]] = inv
    M = inv[:, None, None]
    for r in range(2, r_max + 1):
        S, parent, off, k, gk, lin_last, lin_k = levels[r - 1]
        Mp = np.take(M, parent, axis=0)
        l = Mp @ np.take(g, gk)[:, :, None]
        lt = l.transpose(0, 2, 1)
        schur = diag[k] - (lt @ l)[:, 0, 0]
        inv_d = 1.0 / np.sqrt(np.where(schur > floor[k], schur, np.inf))
        last = (lt @ Mp)[:, 0, :]
        last *= -inv_d[:, None]
        if r < r_max:
            M = np.zeros((len(S), r, r))
            M[:, :-1, :-1] = Mp
            M[:, -1, :-1] = last
            M[:, -1, -1] = inv_d
        rows[lin_last] = last.ravel()
        rows[lin_k] = inv_d
    return rows.reshape(n, K)


@functools.lru_cache(maxsize=None)
def _hull_plan(R1):
    """Triples ``a < r < b`` of ``range(R1)`` sorted by r, for the concave majorants in :func:`_allocate`."""
    trip = [(a, r, b) for r in range(1, R1 - 1) for a in range(r) for b in range(r + 1, R1)]
    if not trip:
        return None
    a, r, b = (np.array(x, dtype=np.intp) for x in zip(*trip))
    w = (r - a) / (b - a)
    starts = np.searchsorted(r, np.arange(1, R1 - 1))
    for x in (a, b, w, starts):
        x.flags.writeable = False
    return a, b, w, starts


def _allocate(gain, budget):
    """Share ``budget`` non-zeros between groups: maximise ``sum_j gain[j, r_j]``, ``sum_j r_j <= budget``.

    ``gain`` (n_groups, R + 1) is each group's best gain with r = 0..R components (column 0 is 0,
    rows non-decreasing). The curves are not concave in general, so taking the largest increments
    is not enough by itself; it is done on each curve's concave majorant, and the answer is kept
    when every group lands on a point where the majorant touches its curve: the majorant problem's
    optimum bounds the true one from above and that choice reaches it, so it is optimal (a
    Lagrangian certificate). Otherwise (about 5% of the calls on the real clips) an exact dynamic
    programme decides. The certificate path costs a fifth of the programme.
    """
    ng, R1 = gain.shape
    budget = min(int(budget), ng * (R1 - 1))
    if budget <= 0:
        return np.zeros(ng, dtype=np.intp)
    h = gain
    plan = _hull_plan(R1)
    if plan is not None:
        a, b, w, starts = plan
        interp = gain[:, a] * (1.0 - w) + gain[:, b] * w
        h = gain.copy()
        h[:, 1:R1 - 1] = np.maximum(gain[:, 1:R1 - 1], np.maximum.reduceat(interp, starts, axis=1))
    inc = np.diff(h, axis=1)
    flat = inc.ravel()
    kth = flat.size - budget
    tau = np.partition(flat, kth)[kth] if kth > 0 else flat.min()
    take = inc > tau
    need = budget - int(np.count_nonzero(take))
    if need > 0 and tau > 0:
        # ties at the threshold: leftmost first within each group, so every choice stays a prefix
        ties = (inc == tau) & ~take
        take = take.ravel()
        take[np.argsort(~ties, axis=None, kind="stable")[:need]] = True
        take = take.reshape(inc.shape)
    r = np.count_nonzero(take, axis=1)
    at = np.arange(ng)
    scale = max(float(np.abs(gain[:, -1]).max()), _TINY)
    if np.all(gain[at, r] >= h[at, r] - 1e-12 * scale) and not np.any(take[:, 1:] > take[:, :-1]):
        return r
    return _allocate_dp(gain, budget)


def _allocate_dp(gain, budget):
    """:func:`_allocate` by an exact dynamic programme over the groups; ties go to the smaller r."""
    ng, R1 = gain.shape
    budget = min(int(budget), ng * (R1 - 1))
    b = np.arange(budget + 1)[:, None] - np.arange(R1)[None, :]
    valid = b >= 0
    src = np.where(valid, b, 0)
    pen = np.where(valid, 0.0, -np.inf)
    val = np.full(budget + 1, -np.inf)
    val[0] = 0.0
    choice = np.empty((ng, budget + 1), dtype=np.intp)
    at = np.arange(budget + 1)
    for j in range(ng):
        cand = val[src] + pen + gain[j]
        c = cand.argmax(axis=1)
        choice[j] = c
        val = cand[at, c]
    r = np.empty(ng, dtype=np.intp)
    rem = int(np.argmax(val))
    for j in range(ng - 1, -1, -1):
        r[j] = choice[j, rem]
        rem -= r[j]
    return r


@functools.lru_cache(maxsize=None)
def _flat_plan(K):
    """Every non-empty subset of ``range(K)`` in :func:`_subset_plan`'s order, for the compiled step.

    Returns ``(size, last, chain, uncle, grand, ends)``: per subset its size, its last element, the
    flat indices of its prefixes (``chain[i, t]`` is the prefix of size ``t + 1``; ``chain[i, size -
    1] = i``), of the subset without its second-to-last element (``-1`` for single elements: the
    kernel's recurrence starts from it) and of the subset without its third-to-last element (``-1``
    below size 3: the kernel's coefficients continue its sum), and ``ends[r]`` the number of subsets
    of size at most ``r``. Prefixes and those smaller subsets come first, so the subsets up to a
    size are a prefix of these arrays.
    """
    levels, n = _subset_plan(K)
    size = np.empty(n, np.int64)
    last = np.empty(n, np.int64)
    chain = np.zeros((n, K), np.int64)
    uncle = np.full(n, -1, np.int64)
    grand = np.full(n, -1, np.int64)
    ends = np.zeros(K + 1, np.int64)
    prev_off = 0
    index: dict[tuple[int, ...], int] = {}
    for r, (S, parent, off, k, *_rest) in enumerate(levels, start=1):
        rows = np.arange(off, off + len(S))
        size[rows], last[rows] = r, k
        if r > 1:  # a subset's prefixes are its parent's, then itself
            chain[rows, :r - 1] = chain[prev_off + parent, :r - 1]
            uncle[rows] = [index[tuple(s[:-2]) + (int(s[-1]),)] for s in S.tolist()]
        if r > 2:
            grand[rows] = [index[tuple(s[:-3]) + (int(s[-2]), int(s[-1]))] for s in S.tolist()]
        chain[rows, r - 1] = rows
        index.update((tuple(s), int(i)) for s, i in zip(S.tolist(), rows))
        ends[r] = off + len(S)
        prev_off = off
    for a in (size, last, chain, uncle, grand, ends):
        a.flags.writeable = False
    return size, last, chain, uncle, grand, ends


#: largest K and DP table (groups x budget) the compiled step takes; beyond, the numpy path runs
_KERNEL_MAX_K, _KERNEL_MAX_TABLE = 16, 4_000_000


def _kernel_takes(K, ng, n_keep, r_max):
    """Whether the compiled step (and loop) takes a problem of this size."""
    return (_sparse is not None and K <= _KERNEL_MAX_K
            and ng * (min(int(n_keep), ng * r_max) + 1) <= _KERNEL_MAX_TABLE)


def _kernel_components(G, B, n_keep, group, r_max):
    """:func:`exact_components` by the compiled kernel (``_sparse.step``); same arguments."""
    K, D = B.shape
    ng = D // group
    size, last, chain, uncle, grand, ends = _flat_plan(K)
    n = int(ends[r_max])
    budget = min(int(n_keep), ng * r_max)
    G = np.ascontiguousarray(G, dtype=np.float64)
    B = np.ascontiguousarray(B, dtype=np.float64)
    C = np.empty((K, D))
    ridge = _TINY * max(float(np.trace(G)) / K, 1.0)
    ngp = -(-ng // 4) * 4  # the kernel pads the groups to whole vectors of 4
    _sparse.step(G, B, K, D, group, budget, r_max, n, size, last, chain, uncle, grand, np.empty(n * group * ngp),
                 np.empty(2 * n), np.empty(n), np.empty(n * ngp), np.empty(ng * (r_max + 1)),
                 np.empty(ng * (r_max + 1), np.int64), np.empty(budget + 1), np.empty(budget + 1),
                 np.empty(ng * (budget + 1), np.int64), np.empty(ng, np.int64), C, ridge, np.empty(2 * n),
                 np.empty(ngp), np.empty(ngp, np.int64))
    return C


def exact_components(G: np.ndarray, B: np.ndarray, n_keep: int, group: int = 1,
                     r_max: int | None = None) -> np.ndarray:
    """The best sparse ``C`` for fixed weights: ``argmin ||X - W C||^2`` with ``n_keep`` non-zero groups.

    Parameters
    ----------
    G : ndarray, shape (K, K)
        ``W^T W``.
    B : ndarray, shape (K, D)
        ``W^T X``.
    n_keep : int
        Number of non-zero groups allowed over the whole of ``C``.
    group : {1, 3}
        Columns per group: 1 for entries, 3 for joints (``D`` a multiple of 3).
    r_max : int, optional
        Most components one group may use (default ``K``: the exact minimiser).

    Returns
    -------
    ndarray, shape (K, D)
    """
    K, D = B.shape
    ng = D // group
    r_max = K if r_max is None else max(1, min(int(r_max), K))
    if n_keep <= 0:
        return np.zeros((K, D))
    if _kernel_takes(K, ng, n_keep, r_max) and np.isfinite(G).all() and np.isfinite(B).all():
        return _kernel_components(G, B, n_keep, group, r_max)
    return _numpy_components(G, B, n_keep, group, r_max)


def _numpy_components(G, B, n_keep, group, r_max):
    """:func:`exact_components` in numpy (the fallback where the kernel is not built, and its oracle)."""
    K, D = B.shape
    ng = D // group
    C = np.zeros((K, ng, group))
    levels, _ = _subset_plan(K)
    # groups along rows, subsets along columns: the per-level maxima then reduce contiguous rows
    Z = B.T @ _whitening_rows(G, r_max).T
    Z *= Z
    if group > 1:
        Z = Z.reshape(ng, group, -1).sum(1)
    gain = np.zeros((ng, r_max + 1))
    per_level = []
    g = Z[:, :0]
    for r in range(1, r_max + 1):
        S, parent, off = levels[r - 1][:3]
        g = Z[:, off:off + len(S)] if r == 1 else np.take(g, parent, axis=1) + Z[:, off:off + len(S)]
        per_level.append(g)
        gain[:, r] = g.max(axis=1)
    rs = _allocate(gain, n_keep)
    Bg = B.reshape(K, ng, group)
    ridge = _TINY * max(float(np.trace(G)) / K, 1.0)
    for r in np.unique(rs):
        if r == 0:
            continue
        js = np.nonzero(rs == r)[0]
        S = levels[r - 1][0][per_level[r - 1][js].argmax(axis=1)]
        Gs = G[S[:, :, None], S[:, None, :]] + ridge * np.eye(r)
        C[S, js[:, None], :] = np.linalg.solve(Gs, Bg[S, js[:, None], :])
    return C.reshape(K, D)


def _spd_solve(S, R):
    """``S^-1 R`` for symmetric ``S`` (K x K, K small): by Cholesky where ``S`` is positive definite, else
    the pseudo-inverse. The two triangular solves row by row, as the compiled loop does them, so the
    numpy path stays its oracle where ``S`` is ill-conditioned (numpy has no triangular solver, and
    LU would round differently)."""
    try:
        L = np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        return np.linalg.pinv(S) @ R
    n = S.shape[0]
    Y = np.array(R, dtype=np.float64)
    for a in range(n):
        if a:
            Y[a] -= L[a, :a] @ Y[:a]
        Y[a] /= L[a, a]
    for a in range(n - 1, -1, -1):
        if a < n - 1:
            Y[a] -= L[a + 1:, a] @ Y[a + 1:]
        Y[a] /= L[a, a]
    return Y


def _ls_weights(C):
    """``P`` (D, K) with ``X P`` the least-squares weights for ``C`` (``P = C^T (C C^T)^+``).

    numpy's Cholesky, not scipy's LAPACK: with the compiled loop this runs a few times per
    decomposition, and the default path then never imports scipy (see :func:`_lapack`).
    """
    K, D = C.shape
    if _sparse is not None and K <= _KERNEL_MAX_K:
        # the compiled loop's own arithmetic, for the iterations it hands back (this one's rows
        # are a Python loop: 0.1 ms a call); False where the live block is not positive definite
        Pt = np.empty((K, D))
        if _sparse.lsq(np.ascontiguousarray(C, dtype=np.float64), K, D, Pt):
            return Pt.T
    CCt = C @ C.T
    d = np.diag(CCt)
    live = d > _TINY * max(float(d.max(initial=0.0)), _TINY)  # relative: C carries the data's scale
    if live.all():  # the common case, without the fancy indexing
        return _spd_solve(CCt, C).T
    P = np.zeros((D, K))
    if live.any():
        P[:, live] = _spd_solve(CCt[np.ix_(live, live)], C[live]).T
    return P


#: first extrapolation length of the exact solver, and its growth after each success
_BETA0, _BETA_GROW, _BETA_MAX = 0.5, 1.5, 8.0

#: whether the compiled loop computes each group's larger subsets only where the allocation may
#: take them (``run_components`` in ``_sparse.c``). Each group is searched up to one component
#: more than it uses (two, for 30 steps after the programme last took its bound); beyond, the
#: programme sees an upper bound of the group's gains (its projection on all K weight curves), and
#: an allocation that takes no bound is the exact one. Where one takes a bound, that group is
#: computed to the global cap and the programme runs again. The steps are the same to the bit as
#: without it (tested); on the Bandai walks at f = 0.3 it computes 0.6-0.8 of the group chunks
#: of the plain search. False: the plain search, for that comparison.
_CERTIFY = True


def _step_cap(C, group, r_max):
    """Most components one group may take in the next exact step.

    ``r_max`` when given; else one more than the most any group uses now. The search then skips the
    large subsets no group is near (at f = 0.1 the best supports use at most 3-4 of 10 components
    per joint or entry), and the cap follows the solution as it grows, by one per step. Measured on
    the 11 real clips at f = 0.1 and 0.3, joint and entry: the same results as the full search in
    about half the time.
    """
    if r_max is not None:
        return r_max
    K = C.shape[0]
    used = (C.reshape(K, -1, group) != 0).any(-1).sum(0)
    return min(K, int(used.max(initial=0)) + 1)


def _revive(A, P, C, dead):
    """Point unused weight columns at the residual's leading directions.

    A component whose row of ``C`` is all zero has a zero weight column and, with it, no gain in
    any later step: it would stay unused for good although the budget it gave up may be worth more
    on it now. ``P`` gets, for each such column, a leading eigenvector ``v`` of the residual's
    ``Q^T A Q`` (``Q = I - P C``) as ``Q v``, so that ``X P`` is the residual's principal direction;
    the next exact step takes it only where that lowers the energy (the current ``C`` stays feasible,
    so the energy cannot rise).
    """
    D = A.shape[0]
    Q = np.eye(D) - P @ C
    lam, V = np.linalg.eigh(Q.T @ A @ Q)
    P = P.copy()
    top = np.trace(A) * 1e-12
    for i, k in enumerate(np.nonzero(dead)[0]):
        j = D - 1 - i
        if j < 0 or lam[j] <= top:
            break
        P[:, k] = Q @ V[:, j] / np.sqrt(lam[j])
    return P


class _ExactRun:
    """One run of the exact solver with signed weights, resumable (so a race can pause it).

    Alternates exact weights and exact components. The weights are kept as ``W = X P`` so every
    step works on ``A = X^T X`` (D x D) and never on the frames. Each iteration first tries the
    component step at weights extrapolated along the last change, ``P + beta (P - P_prev)`` (the
    line-search acceleration of alternating least squares, Bro 1998); it is kept only when it
    lowers the energy, else the plain step is taken and ``beta`` halves. Measured on the 11 real
    clips (entries, f = 0.1): 1-9x fewer steps than plain alternation (median 2.8x), and lower
    minima on 8 of them, since the longer moves cross support changes that the plain steps only
    creep towards.

    The iterations run compiled where the kernel is built (``_sparse.run``, the same iterations
    to rounding, tested); :meth:`_python_iteration` is their numpy oracle and takes the ones the
    compiled loop hands back.
    """

    def __init__(self, A, C, energies, n_keep, group, tol, r_max):
        self.A, self.xx = A, float(np.trace(A))
        self.C, self.energies = C, energies
        self.n_keep, self.group, self.tol, self.r_max = n_keep, group, tol, r_max
        self.P = _ls_weights(C)
        self.e = self._energy(self.P, C)
        energies[-1] = min(energies[-1], self.e)
        self.P_prev, self.beta, self.stuck = None, _BETA0, None
        self.converged, self.n_run = False, 0
        self.kernel_steps = self.kernel_refined = 0  # the compiled loop's component steps (see _CERTIFY)

    def _energy(self, P, C):
        # ||X - X P C||^2 = tr(A) - tr(P C A) for the projector P C (A symmetric); vdot, as einsum's
        # three-operand path costs ten times more here
        return max(self.xx - float(np.vdot(P @ C, self.A)), 0.0)

    def _step(self, P):
        AP = self.A @ P
        cap = _step_cap(self.C, self.group, self.r_max)
        C = exact_components(P.T @ AP, AP.T, self.n_keep, self.group, cap)
        Pn = _ls_weights(C)
        return self._energy(Pn, C), C, Pn

    def run(self, n_max):
        """Up to ``n_max`` more iterations (fewer when converged); returns ``self``.

        The compiled loop (``_sparse.run``) takes the iterations where it can; it hands back an
        iteration it cannot take (a revival, a singular ``C C^T``, a non-finite value) before
        committing it, and that one runs here (:meth:`_python_iteration`).
        """
        left = int(n_max)
        while left > 0 and not self.converged:
            if self._compiled():
                done, status = self._compiled_run(left)
                left -= done
                if status == 1:
                    self.converged = True
                if status != 2 or left <= 0:
                    break
            self._python_iteration()
            left -= 1
        return self

    def _compiled(self):
        K, D = self.C.shape
        return self.n_keep > 0 and _kernel_takes(K, D // self.group, self.n_keep, K)

    def _compiled_run(self, n_max):
        K, D = self.C.shape
        size, last, chain, uncle, grand, ends = _flat_plan(K)
        # the loop keeps the weights transposed, (K, D) like C and like B = P^T A = (A P)^T
        C = np.array(self.C, dtype=np.float64, order="C")
        Pt = np.array(self.P.T, dtype=np.float64, order="C")
        P_prev = self.P_prev
        has_prev = P_prev is not None
        Pt_prev = np.array(P_prev.T, dtype=np.float64, order="C") if P_prev is not None else np.zeros_like(Pt)
        APt, APt_prev = Pt @ self.A, Pt_prev @ self.A
        scal = np.array([self.e, self.beta, float(has_prev)])
        stuck = np.zeros(K + 1, np.int64)
        if self.stuck is not None:
            stuck[0], stuck[1:] = 1, self.stuck
        out = np.empty(n_max)
        done, status, steps, refined = _sparse.run(self.A, K, D, self.group, self.n_keep, self.r_max or 0, n_max,
                                                   self.tol, self.xx, size, last, chain, uncle, grand, ends, C, Pt, APt,
                                                   Pt_prev, APt_prev, scal, stuck, out, int(_CERTIFY))
        self.kernel_steps += steps
        self.kernel_refined += refined
        self.energies.extend(out[:done].tolist())
        self.n_run += done
        self.C, self.P, self.e, self.beta = C, Pt.T, float(scal[0]), float(scal[1])
        if scal[2]:
            self.P_prev = Pt_prev.T
        self.stuck = tuple(bool(x) for x in stuck[1:]) if stuck[0] else None
        return done, status

    def _python_iteration(self):
        """One iteration in numpy (the oracle of the compiled loop, and the path where it cannot go)."""
        A, C, P, e, beta = self.A, self.C, self.P, self.e, self.beta
        step = None
        if self.P_prev is not None and beta > 0:
            cand = self._step(P + beta * (P - self.P_prev))
            if cand[0] < e:
                step = cand
                beta = min(beta * _BETA_GROW, _BETA_MAX)
            else:
                beta = beta / 2 if beta > 0.05 else 0.0
        if step is None:
            dead = ~C.any(axis=1)
            Pr = _revive(A, P, C, dead) if dead.any() and tuple(dead) != self.stuck else P
            step = self._step(Pr)
            # a component the step leaves unused even at the residual's direction stays unused
            self.stuck = tuple(bool(x) for x in ~step[1].any(axis=1)) if dead.any() else None
            if step[0] >= e:  # an exact block step cannot do better: a fixed point
                self.converged = True
                self.beta = beta
                return
            if beta == 0.0:
                beta = _BETA0 / 5
        e_old = e
        e, C, P_new = step
        self.P_prev, P = P, P_new
        self.energies.append(e)
        self.n_run += 1
        if e_old <= _TINY * max(self.xx, 1.0) or e_old - e <= self.tol * e_old:
            self.converged = True
        self.C, self.P, self.e, self.beta = C, P, e, beta

    def result(self, X):
        """``(W, C)`` with max-normalised weight curves (unused components all zero)."""
        W = X @ self.P
        scale = np.abs(W).max(axis=0)
        ok = (scale > _TINY) & self.C.any(axis=1)
        W = W / np.where(ok, scale, 1.0)
        W[:, ~ok] = 0.0
        return W, self.C * np.where(ok, scale, 0.0)[:, None]


def _exact_iterate_nonneg(X, W, C, energies, n_max, n_keep, group, tol, r_max):
    """Exact components with SPLOCS's non-negative weight step (per column, exact under ``P_v``)."""
    xx = float(np.einsum("ij,ij->", X, X))
    for it in range(n_max):
        W_new, C_new = W.copy(), C.copy()
        _update_weights(X, W_new, C_new, "nonneg")
        G, B = W_new.T @ W_new, W_new.T @ X
        C_new = exact_components(G, B, n_keep, group, _step_cap(C, group, r_max))
        e = _energy(xx, G, B, C_new)
        prev = energies[-1]
        if e >= prev:
            return W, C, it, True
        W, C = W_new, C_new
        energies.append(e)
        if prev <= _TINY * max(xx, 1.0) or prev - e <= tol * prev:
            return W, C, it + 1, True
    return W, C, n_max, False


#: iterations each initialisation runs before ``init="best"`` keeps the better one (IHT)
RACE_ITERATIONS = 25
#: the same for the exact solver: after 5 steps the leader is the final winner on 40 of the 44
#: runs measured (11 clips, joint and entry, f = 0.1 and 0.3)
EXACT_RACE_ITERATIONS = 5


def decompose(X: np.ndarray, n_components: int = 10, sparsity: float = 0.1, *, thresholding: str = "joint",
              weights: str = "signed", solver: str = "auto", step: str = "adaptive", init: str = "best",
              max_iter: int = 300, tol: float = 1e-5, r_max: int | None = None) -> Decomposition:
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
    solver : {"auto", "exact", "iht"}
        How ``C`` is updated for fixed weights. ``iht`` is the paper's: one iterative-hard-
        thresholding step per iteration. ``exact`` solves that sub-problem exactly (every subset of
        components per joint or entry, an exact allocation of the budget, see
        :func:`exact_components`) and extrapolates the weights between steps; it reaches lower
        error on every real clip measured, in less time with joint groups. ``auto`` (default) is ``exact``
        for ``K <= EXACT_MAX_K`` and ``iht`` above, where 2^K subsets are too many.
    step : {"adaptive", "fixed"}
        IHT step (``solver="iht"`` only): ``fixed`` is ``1 / ||W^T W||_2`` only; ``adaptive``
        (default) also tries the normalised-IHT step and keeps whichever lowers the energy more
        (see ``_update_components``).
    init : {"best", "greedy", "greedy-dense"}
        ``greedy`` is the paper's initialisation (each new component restricted to a sparse
        support before it is subtracted); ``greedy-dense`` subtracts dense components and leaves
        sparsity to the global threshold. Neither wins everywhere (on the Bandai walks at f = 0.3
        the happy walk ends at 2.1x the SVD bound from ``greedy`` and 1.8x from ``greedy-dense``;
        at f = 0.1 ``greedy`` is better on every clip), so ``best`` (default) runs both for
        ``RACE_ITERATIONS`` iterations and carries on with the one of lower energy; the exact
        solver races them for ``EXACT_RACE_ITERATIONS`` steps (its steps go further). It ends lower
        from ``greedy`` on most clips, but not everywhere: with entries at f = 0.1, ``greedy-dense``
        ends lower on Bandai sad (1.87x against 2.01x the SVD bound) and on CMU 142_08 (1.56x
        against 1.67x). The race picks it for CMU 142_08; it misses Bandai sad.
    max_iter : int
        Cap on outer iterations (weights, then components), counting the race.
    tol : float
        Stop when the relative energy change of an iteration is below this.
    r_max : int, optional
        Exact solver only: the most components one joint (or entry) may take in a step. ``None``
        (default) follows the solution (one more than the most any joint uses, see
        ``_step_cap``); ``K`` searches every subset.

    Returns
    -------
    Decomposition

    Notes
    -----
    At ``f = 1`` the sparsity constraint is void and the exact solver returns the truncated SVD
    itself (the optimum) with signed weights.
    """
    X = _check(X, n_components, sparsity, thresholding, weights, max_iter, tol)
    peak = float(np.abs(X).max())
    if peak > _EXTREME or 0 < peak < 1 / _EXTREME:
        # squares of such values overflow or underflow double precision: work on X / peak (the
        # problem is scale-free) and scale the components back
        d = decompose(X / peak, n_components, sparsity, thresholding=thresholding, weights=weights,
                      solver=solver, step=step, init=init, max_iter=max_iter, tol=tol, r_max=r_max)
        with np.errstate(over="ignore"):  # an energy beyond double range is reported as inf
            return dataclasses.replace(d, C=d.C * peak, energy=d.energy * peak * peak)
    if step not in STEPS:
        raise ParameterError(f"step must be one of {', '.join(STEPS)}, got {step!r}")
    if init not in INITS:
        raise ParameterError(f"init must be one of {', '.join(INITS)}, got {init!r}")
    F, D = X.shape
    K = int(n_components)
    if solver not in SOLVERS:
        raise ParameterError(f"solver must be one of {', '.join(SOLVERS)}, got {solver!r}")
    if solver == "exact" and K > EXACT_MAX_K:
        raise ParameterError(f"the exact solver enumerates 2^K subsets: k must be at most {EXACT_MAX_K}, "
                             f"got {K} (use solver='iht' or 'auto')")
    if r_max is not None:
        check_range("r_max", r_max, 1, K, integer=True)
    xx = float(np.einsum("ij,ij->", X, X))
    if sparsity == 0:
        W, C = np.zeros((F, K)), np.zeros((K, D))
        return Decomposition(W, C, 0.0, thresholding, weights, 0, True, np.array([xx]))
    if solver == "exact" or (solver == "auto" and K <= EXACT_MAX_K):
        return _decompose_exact(X, K, float(sparsity), thresholding, weights, init, int(max_iter), tol, r_max)
    opts = (sparsity, thresholding, weights, step, tol)
    if init == "best":
        race = min(RACE_ITERATIONS, int(max_iter))
        runs: list[tuple[list[float], np.ndarray, np.ndarray, int, bool]] = []
        for restrict in (True, False):
            W, C = _greedy_init(X, K, sparsity, thresholding, weights, restrict)
            energies = [_energy(xx, W.T @ W, W.T @ X, C)]
            W, C, n_run, done = _iterate(X, xx, W, C, energies, race, *opts)
            runs.append((energies, W, C, int(n_run), bool(done)))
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


def _decompose_exact(X, K, sparsity, thresholding, weights, init, max_iter, tol, r_max):
    F, D = X.shape
    group = 3 if thresholding == "joint" else 1
    n_keep = _n_keep(sparsity, K * D // group)
    xx = float(np.einsum("ij,ij->", X, X))
    if n_keep >= K * D // group and weights == "signed":
        # no sparsity left to impose: the optimum is the truncated SVD
        U, s, Vt = svd(X, full_matrices=False)
        r = min(K, len(s))
        W = np.zeros((F, K))
        C = np.zeros((K, D))
        W[:, :r], C[:r] = U[:, :r], s[:r, None] * Vt[:r]
        scale = np.abs(W).max(axis=0)
        ok = scale > _TINY
        W[:, ok] /= scale[ok]
        C[ok] *= scale[ok, None]
        C[~ok] = 0.0
        e = float(np.sum(s[r:] ** 2))
        return Decomposition(W, C, sparsity, thresholding, weights, 0, True, np.array([xx, e]))
    starts = (True, False) if init == "best" else (init == "greedy",)
    race = min(EXACT_RACE_ITERATIONS, max_iter) if len(starts) > 1 else max_iter
    A = X.T @ X if weights == "signed" else None
    runs = []
    for restrict in starts:
        W, C = _greedy_init(X, K, sparsity, thresholding, weights, restrict)
        energies = [_energy(xx, W.T @ W, W.T @ X, C)]
        if weights == "signed":
            runs.append((energies, _ExactRun(A, C, energies, n_keep, group, tol, r_max).run(race)))
        else:
            runs.append((energies, _exact_iterate_nonneg(X, W, C, energies, race, n_keep, group, tol, r_max)))
    energies, state = min(runs, key=lambda r: r[0][-1])
    if weights == "signed":
        state.run(max_iter - state.n_run)
        W, C = state.result(X)
        n_iter, converged = state.n_run, state.converged
    else:
        W, C, n_iter, converged = state
        if not converged and n_iter < max_iter:
            W, C, n_more, converged = _exact_iterate_nonneg(X, W, C, energies, max_iter - n_iter, n_keep, group,
                                                            tol, r_max)
            n_iter += n_more
    log.debug("decompose (exact): K=%d f=%.3f %d iterations, energy %.4g -> %.4g", K, sparsity, n_iter,
              energies[0], energies[-1])
    return Decomposition(W, C, sparsity, thresholding, weights, n_iter, converged, np.array(energies))


def _repaired(X, d: Decomposition) -> Decomposition:
    """``d`` with its empty components re-seeded and cancelling pairs merged (:mod:`motionviewer.core.repair`)."""
    from motionviewer.core.repair import repair

    if d.sparsity == 0:
        return d
    W, C, report = repair(X, d.W, d.C, d.thresholding, d.weights)
    if not report["kept"]:
        return d
    energy = np.append(d.energy, report["energy_after"])
    return dataclasses.replace(d, W=W, C=C, energy=energy)


def decompose_levels(X: np.ndarray, n_levels: int = 1, n_components: int | Sequence[int] = 10,
                     sparsity: float | Sequence[float] = 0.1, **kwargs: Any) -> BasicMotions:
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
    ks = [int(k) for k in n_components] if isinstance(n_components, Sequence) else [int(n_components)] * m
    fs = [float(f) for f in sparsity] if isinstance(sparsity, Sequence) else [float(sparsity)] * m
    if len(ks) != m or len(fs) != m:
        raise ParameterError(f"give one k and one f for all levels or one per level ({m})")
    X = np.asarray(X, dtype=np.float64)
    total = float(np.einsum("ij,ij->", X, X))
    R = X.copy()
    levels, shares = [], []
    for k, f in zip(ks, fs):
        d = _repaired(R, decompose(R, k, f, **kwargs))
        before = float(np.einsum("ij,ij->", R, R))
        R = R - d.reconstruct()
        after = float(np.einsum("ij,ij->", R, R))
        levels.append(d)
        shares.append((before - after) / total if total > 0 else 0.0)
    return BasicMotions(levels, R, np.array(shares))


def svd_bound(X: npt.ArrayLike, rank: int) -> float:
    """``||X - X_rank||_F``: the error of the best rank-``rank`` approximation (truncated SVD).

    No ``W C`` with ``K = rank`` can do better; this is the lower bound the decomposition is
    measured against.
    """
    s = svd(np.asarray(X, dtype=float), compute_uv=False)
    return float(np.sqrt(np.sum(s[int(rank):] ** 2)))
