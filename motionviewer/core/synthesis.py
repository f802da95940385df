"""Synthesis: core components, component matching, the components blend, basic-motion exchange,
and bone-length restoration.

Core components (METHOD.md 6): thin SVD ``C = U S V^T`` (``U``, ``S`` K x K, ``V^T`` K x 3N),
``Kc = U S``. The blend of eq. 5 is ``X_syn = W1 ((1 - alpha) Kc1 + alpha Kc2) V^T``; the paper
prints ``V1`` for clip 2's basis, a typo for ``V2``. Two readings are offered:

``consistent`` (default)
    Clip 2's components are first matched to clip 1's (:func:`match_components`) and expressed in
    clip 1's basis, ``Kc2' = C2 V1``, so ``X_syn = W1 ((1 - alpha) C1 + alpha C2) V1 V1^T``.
    ``alpha = 0`` is exactly clip 1's reconstruction ``W1 C1``; ``alpha = 1`` is clip 2's
    components driven by clip 1's weights (its timing), ``W1 C2 V1 V1^T``.
``literal``
    ``Kc2 = U2 S2`` as printed, mixed with ``V1``: sign- and rotation-ambiguous, kept so users can
    compare.

Everything that does not depend on ``alpha`` is precomputed in a :class:`Blender`, so a new
``alpha`` costs one (n_frames x mK) @ (mK x 3N) product.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from motionviewer.core.errors import ParameterError, check_range
from motionviewer.core.preprocess import set_bone_lengths

__all__ = ["core_components", "match_components", "Blender", "READINGS", "MODES", "SYNTHESES", "FEET",
           "restore_bone_lengths"]

READINGS = ("consistent", "literal")
SYNTHESES = ("delta", "paper", "interpolate")
FEET = ("lock", "off")
MODES = ("blend", "exchange")


def core_components(C):
    """Thin SVD of the components.

    Parameters
    ----------
    C : ndarray, shape (K, 3N)

    Returns
    -------
    Kc : ndarray, shape (K, K)
        Core component ``U S``.
    Vt : ndarray, shape (K, 3N)
        Basis ``V^T`` (orthonormal rows; ``C = Kc @ Vt``).
    """
    U, S, Vt = np.linalg.svd(np.asarray(C, dtype=float), full_matrices=False)
    return U * S, Vt


def match_components(C1, C2):
    """Pair each component of clip 1 with one of clip 2 (Hungarian matching on |cosine|).

    Parameters
    ----------
    C1, C2 : ndarray, shape (K, 3N)

    Returns
    -------
    order : ndarray, shape (K,), int
        ``C2[order[k]]`` is matched to ``C1[k]``.
    signs : ndarray, shape (K,)
        +1 or -1: the sign that makes the matched pair agree (a component's sign is arbitrary).
    similarity : ndarray, shape (K,)
        |cosine| of each matched pair (0 where either is zero).
    """
    C1 = np.asarray(C1, float)
    C2 = np.asarray(C2, float)
    n1 = np.linalg.norm(C1, axis=1)
    n2 = np.linalg.norm(C2, axis=1)
    cos = (C1 @ C2.T) / np.maximum(np.outer(n1, n2), 1e-300)
    rows, cols = linear_sum_assignment(-np.abs(cos))
    order = np.empty(C1.shape[0], dtype=int)
    order[rows] = cols
    sim = cos[np.arange(C1.shape[0]), order]
    signs = np.where(sim < 0, -1.0, 1.0)
    return order, signs, np.abs(sim)


@dataclass(frozen=True, eq=False)
class Blender:
    """``X_syn(alpha) = W @ (P + alpha * (Q - P))`` with everything but ``alpha`` precomputed.

    Attributes
    ----------
    W : ndarray, shape (n_frames, sum K_i)
        Clip 1's weights of every level side by side.
    P : ndarray, shape (sum K_i, 3N)
        Clip 1's components (``alpha = 0``).
    Q : ndarray, shape (sum K_i, 3N)
        What ``alpha = 1`` gives, per the mode and reading.
    matching : list of dict
        Per level: ``order``, ``signs``, ``similarity`` of the component matching.
    """

    W: np.ndarray
    P: np.ndarray
    Q: np.ndarray
    matching: list

    @classmethod
    def build(cls, bm1, bm2, mode="blend", reading="consistent", level=0) -> "Blender":
        """Precompute the blend (or exchange) of two :class:`~motionviewer.core.decomposition.BasicMotions`.

        Parameters
        ----------
        bm1, bm2 : BasicMotions
            Of clip 1 and clip 2 (same frames after DTW, same joints, same K per level).
        mode : {"blend", "exchange"}
            ``blend``: every level moves toward clip 2 by ``alpha``. ``exchange``: only basic motion
            ``level`` moves (``alpha = 1`` swaps its core component for clip 2's); the others stay clip 1's.
        reading : {"consistent", "literal"}
        level : int
            Exchanged basic motion (0-based), for ``mode="exchange"``.
        """
        if mode not in MODES:
            raise ParameterError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
        if reading not in READINGS:
            raise ParameterError(f"reading must be one of {', '.join(READINGS)}, got {reading!r}")
        m = len(bm1.levels)
        if len(bm2.levels) != m:
            raise ParameterError("the two clips have different numbers of basic motions")
        if mode == "exchange":
            check_range("level (exchanged basic motion, 0-based)", level, 0, m - 1, integer=True)
        Ws, Ps, Qs, matching = [], [], [], []
        for i, (d1, d2) in enumerate(zip(bm1.levels, bm2.levels)):
            if d1.C.shape != d2.C.shape:
                raise ParameterError("the two clips' decompositions differ in shape (same K and joints needed)")
            order, signs, sim = match_components(d1.C, d2.C)
            matching.append({"order": order, "signs": signs, "similarity": sim})
            Ws.append(d1.W)
            Ps.append(d1.C)
            if mode == "exchange" and i != level:
                Qs.append(d1.C)
                continue
            _, Vt1 = core_components(d1.C)
            if reading == "consistent":
                C2m = signs[:, None] * d2.C[order]
                Qs.append((C2m @ Vt1.T) @ Vt1)
            else:
                Kc2, _ = core_components(d2.C)
                Qs.append(Kc2 @ Vt1)
        return cls(np.hstack(Ws), np.vstack(Ps), np.vstack(Qs), matching)

    def __call__(self, alpha) -> np.ndarray:
        """The synthesised motion (normalised space), shape (n_frames, 3N)."""
        alpha = check_range("alpha", alpha, 0, 1)
        return self.W @ (self.P + alpha * (self.Q - self.P))


def restore_bone_lengths(positions, parents, lengths) -> np.ndarray:
    """Post-processing: walk the tree from the root, keep each bone's direction, set its length.

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_joints, 3)
    parents : sequence of int
    lengths : ndarray, shape (n_joints,)
        Reference bone lengths (the reference clip's).

    Returns
    -------
    ndarray, shape (n_frames, n_joints, 3)
    """
    return set_bone_lengths(positions, parents, lengths)
