"""Degenerate components, found and mended after a decomposition.

Two kinds turn up on real clips (measured on the Bandai and CMU walks, k = 10, f = 0.1):

* **empty** components: the best allocation of the sparsity budget can leave a component with no
  joint at all (two of ten with the exact step on most walks), and a component whose weight curve
  is zero is as empty. The inspector then shows fewer components than ``k`` says, and the matching
  between two clips pairs nothing with something.
* **cancelling pairs**: two components on the same joints pointing opposite ways (cosine -0.99)
  with weights far larger than the others', whose sum is a small motion (seen with entry
  thresholding on Bandai happy, 23x the median contribution). The inspector then calls a walk
  "97% right hand".

:func:`repair` merges each cancelling pair into one component (the best rank-1 fit of their sum
on the joints they use, so no budget is added) and re-seeds every empty component where the rank
allows, as the paper's initialisation does: on the joint (or entry) of largest residual energy,
its rank-1 SVD. The budget stays within the sparsity: a re-seeded component takes one group from
the component that has the most. The weights are then refitted by least squares. The result is
kept only where the error grows by at most ``max_loss`` (default 2 %); every step is logged.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
import numpy.typing as npt

from motionviewer.core.svd import svd

__all__ = ["find_degenerate", "repair"]

log = logging.getLogger(__name__)


def _groups(C, thresholding):
    """Group scores (K, G) and the column indices of each group: joints (3 columns) or entries."""
    K, D = C.shape
    if thresholding == "joint":
        return np.einsum("kgc,kgc->kg", C.reshape(K, -1, 3), C.reshape(K, -1, 3)), 3
    return C * C, 1


def _contribution(W, C):
    """Frobenius norm of each component's ``w_k c_k``, shape (K,)."""
    return np.linalg.norm(W, axis=0) * np.linalg.norm(C, axis=1)


def find_degenerate(W: npt.NDArray[np.float64], C: npt.NDArray[np.float64], cos_max: float = 0.95,
                    scale: float = 2.0) -> tuple[list[int], list[tuple[int, int]]]:
    """Empty components and cancelling pairs of one decomposition.

    Parameters
    ----------
    W : ndarray, shape (n_frames, K)
    C : ndarray, shape (K, 3N)
    cos_max : float
        Two components whose |cosine| exceeds this ...
    scale : float
        ... and whose contributions both exceed ``scale`` times the median are a cancelling pair.

    Returns
    -------
    empty : list of int
    pairs : list of (int, int)
    """
    contrib = _contribution(W, C)
    empty = [int(k) for k in np.flatnonzero(contrib <= 1e-12 * max(contrib.max(), 1e-300))]
    n = np.linalg.norm(C, axis=1)
    cos = (C @ C.T) / np.maximum(np.outer(n, n), 1e-300)
    np.fill_diagonal(cos, 0.0)
    live = contrib[contrib > 0]
    big = contrib > scale * (np.median(live) if len(live) else 0.0)
    pairs: list[tuple[int, int]] = []
    used: set[int] = set()
    for i, j in zip(*np.nonzero(np.triu(np.abs(cos) > cos_max))):
        if big[i] and big[j] and i not in used and j not in used and i not in empty and j not in empty:
            pairs.append((int(i), int(j)))
            used.update((i, j))
    return empty, pairs


def _normalise(W, C):
    """Max-normalise each weight column (``max |w| = 1``), moving the scale into ``C``."""
    s = np.abs(W).max(axis=0)
    s = np.where(s > 0, s, 1.0)
    return W / s, C * s[:, None]


def _refit_weights(X, C, weights):
    """Least-squares weights for fixed components, projected as the decomposition projects them."""
    G = C @ C.T
    W = np.linalg.lstsq(G.T, (X @ C.T).T, rcond=None)[0].T
    if weights == "nonneg":
        W = np.maximum(W, 0.0)
    return W


def _merge(W, C, i, j):
    """Component i becomes the best rank-1 fit of ``w_i c_i + w_j c_j`` on their joints; j is emptied."""
    cols = np.flatnonzero((C[i] != 0) | (C[j] != 0))
    M = np.outer(W[:, i], C[i, cols]) + np.outer(W[:, j], C[j, cols])
    u, s, vt = svd(M, full_matrices=False)
    W[:, i] = u[:, 0] * s[0]
    C[i] = 0.0
    C[i, cols] = vt[0]
    W[:, j] = 0.0
    C[j] = 0.0


def _seed(X, W, C, k, thresholding):
    """Re-seed empty component k on the group of largest residual energy, taking one group from
    the component that has the most (so the number of non-zero groups does not grow)."""
    score, width = _groups(C, thresholding)
    counts = np.count_nonzero(score, axis=1)
    donor = int(np.argmax(counts))
    if counts[donor] < 2:
        return False
    # the donor gives up its weakest group
    live = np.flatnonzero(score[donor])
    weakest = live[np.argmin(score[donor, live] * np.sum(W[:, donor] ** 2))]
    C[donor, weakest * width:(weakest + 1) * width] = 0.0
    R = X - W @ C
    energy = np.einsum("fgc,fgc->g", R.reshape(R.shape[0], -1, width), R.reshape(R.shape[0], -1, width))
    g = int(np.argmax(energy))
    block = R[:, g * width:(g + 1) * width]
    u, s, vt = svd(block, full_matrices=False)
    if s[0] <= 0:
        return False
    W[:, k] = u[:, 0] * s[0]
    C[k] = 0.0
    C[k, g * width:(g + 1) * width] = vt[0]
    return True


def repair(X: npt.NDArray[np.float64], W: npt.NDArray[np.float64], C: npt.NDArray[np.float64],
           thresholding: str = "joint", weights: str = "signed",
           max_loss: float = 0.02) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], dict[str, Any]]:
    """Merge cancelling pairs and re-seed empty components (see the module docstring).

    Parameters
    ----------
    X : ndarray, shape (n_frames, 3N)
        The motion decomposed.
    W : ndarray, shape (n_frames, K)
    C : ndarray, shape (K, 3N)
    thresholding : {"joint", "entry"}
    weights : {"signed", "nonneg"}
    max_loss : float
        Largest relative rise of ``||X - W C||^2`` accepted for the repair.

    Returns
    -------
    W, C : ndarray
        Repaired (or the inputs unchanged where nothing was degenerate or the repair cost too much).
    report : dict
        ``empty`` and ``pairs`` found, ``seeded`` components, ``energy_before`` and ``energy_after``,
        ``kept`` (whether the repair was taken).
    """
    X = np.asarray(X, dtype=float)
    empty, pairs = find_degenerate(W, C)
    e0 = float(np.sum((X - W @ C) ** 2))
    report: dict[str, Any] = {"empty": empty, "pairs": pairs, "seeded": [], "energy_before": e0, "energy_after": e0,
                              "kept": False}
    if not empty and not pairs:
        return W, C, report
    W2, C2 = np.array(W, dtype=float), np.array(C, dtype=float)
    for i, j in pairs:
        _merge(W2, C2, i, j)
        empty.append(j)
    rank = np.linalg.matrix_rank(X) if min(X.shape) <= 400 else min(X.shape)
    for k in sorted(set(empty)):
        if np.count_nonzero(np.linalg.norm(C2, axis=1)) >= rank:
            break  # the rank allows no more components
        if _seed(X, W2, C2, k, thresholding):
            report["seeded"].append(k)
    if np.count_nonzero(np.linalg.norm(C2, axis=1)) >= 1:
        W2 = _refit_weights(X, C2, weights)
    W2, C2 = _normalise(W2, C2)
    e1 = float(np.sum((X - W2 @ C2) ** 2))
    report["energy_after"] = e1
    if e1 <= e0 * (1.0 + max_loss) + 1e-12:
        report["kept"] = True
        log.info("repaired a decomposition: %d empty, %d cancelling pairs, error %.4g -> %.4g",
                 len(report["empty"]), len(pairs), e0, e1)
        return W2, C2, report
    log.info("left a degenerate decomposition as it was: the repair would raise the error %.4g -> %.4g", e0, e1)
    return W, C, report
