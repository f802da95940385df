"""A SPLOCS reference (Neumann et al., SIGGRAPH Asia 2013), the baseline of the decomposition benchmark.

Written from the paper's algorithm (and the structure of its public reference code) for the
benchmark only, never used by motionviewer itself: greedy initialisation at the joint of largest
residual energy (rank-1 SVD of its block), then a fixed number of outer iterations, each a pass of
per-component weight updates with SPLOCS's projection ``max(0, w) / max(w)`` followed by ADMM on the
components with the group-lasso penalty ``lambda * sum ||C[k, joint]||_2`` (10 ADMM steps,
``rho = 10``, the reference code's defaults). There is no mesh here, so the support maps are
uniform: every joint has the same penalty. The data is scaled to unit variance first, as the
reference code does, and the penalty is bisected by :func:`fit_at_sparsity` until the components
use a given fraction of the joints, so both methods are compared at the same sparsity.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import cho_factor, cho_solve


def _prox_l1l2(lam, x, beta):
    """Group shrinkage of each (K, N, 3) joint triple by ``lam * beta``."""
    norm = np.sqrt((x * x).sum(axis=2, keepdims=True))
    shrink = np.maximum(0.0, 1.0 - lam * beta / np.maximum(norm, 1e-12))
    return x * shrink


def splocs(X, K=10, lam=2.0, n_iter=10, n_admm=10, rho=10.0):
    """SPLOCS on ``X`` (F, 3N); returns ``(W (F, K), C (K, 3N))`` in ``X``'s units."""
    F, D = X.shape
    N = D // 3
    scale = X.std()
    Xs = (X / scale).reshape(F, N, 3)
    R = Xs.copy()
    W = np.zeros((F, K))
    C = np.zeros((K, N, 3))
    for k in range(K):
        j = int(np.argmax((R * R).sum(axis=(0, 2))))
        u, s, _ = np.linalg.svd(R[:, j, :], full_matrices=False)
        w = u[:, 0] * s[0]
        ck = np.tensordot(w, R, (0, 0)) / max(float(w @ w), 1e-12)
        W[:, k], C[k] = w, ck
        R -= w[:, None, None] * ck[None]
    Xf = Xs.reshape(F, D)
    U = np.zeros_like(C)
    for _ in range(n_iter):
        Rf = Xf - W @ C.reshape(K, D)
        for k in range(K):
            ck = C[k].ravel()
            n2 = float(ck @ ck)
            if n2 <= 1e-8:
                Rf += np.outer(W[:, k], ck)
                W[:, k] = 0.0
                continue
            Rf += np.outer(W[:, k], ck)
            w = np.maximum(Rf @ ck / n2, 0.0)
            top = w.max()
            w = w / top if top > 0 else w
            W[:, k] = w
            Rf -= np.outer(w, ck)
        WtW, WtX = W.T @ W, W.T @ Xf
        factor = cho_factor(WtW + rho * np.eye(K))
        Z = C.copy()
        for _ in range(n_admm):
            C = cho_solve(factor, WtX + rho * (Z - U).reshape(K, D)).reshape(K, N, 3)
            Z = _prox_l1l2(lam, C + U, 1.0 / rho)
            U = U + C - Z
        C = Z
    return W, C.reshape(K, D) * scale


def joint_fraction(C):
    """Fraction of (component, joint) groups that are non-zero."""
    K, D = C.shape
    return float(np.count_nonzero(np.abs(C.reshape(K, D // 3, 3)).sum(-1))) / (K * D // 3)


def fit_at_sparsity(X, f, K=10):
    """The penalty (bisected, 14 steps) at which SPLOCS's components use fraction ``f`` of the joints.

    Returns ``(lam, fraction, W, C)`` of the run closest to ``f``.
    """
    lo, hi, best = 1e-3, 1e3, None
    for _ in range(14):
        lam = np.sqrt(lo * hi)
        W, C = splocs(X, K, lam)
        fr = joint_fraction(C)
        if best is None or abs(fr - f) < abs(best[1] - f):
            best = (lam, fr, W, C)
        if fr > f:
            lo = lam
        else:
            hi = lam
    return best
