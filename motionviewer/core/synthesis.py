"""Synthesis: core components, component matching, the components blend, basic-motion exchange,
and bone-length restoration.

Core components (METHOD.md 6): thin SVD ``C = U S V^T`` (``U``, ``S`` K x K, ``V^T`` K x 3N),
``Kc = U S``. The blend of eq. 5 is ``X_syn = W1 ((1 - alpha) Kc1 + alpha Kc2) V^T``; the paper
prints ``V1`` for clip 2's basis, a typo for ``V2``. Two readings are offered:

``consistent`` (default)
    Clip 2's components are first matched to clip 1's (:func:`match_components`) and expressed in
    clip 1's basis, ``Kc2' = C2 V1``, so ``X_syn = W1 ((1 - alpha) C1 + alpha C2) V1 V1^T``.
    ``alpha = 0`` is exactly clip 1's reconstruction ``W1 C1``; ``alpha = 1`` is clip 2's
    components driven by clip 1's weights (its timing), ``W1 C2 V1 V1^T``. Two choices keep it
    independent of each component's arbitrary sign (tested): ``V1 V1^T`` projects on clip 1's
    row space only (an unused component would let the SVD complete ``V1`` with arbitrary
    directions), and a matched pair with no joint in common (cosine exactly 0, paired because
    nothing better was left), which no sign makes agree, takes the sign of its weight curves'
    correlation (both in clip 1's timing).
``literal``
    ``Kc2 = U2 S2`` as printed, mixed with ``V1``: sign- and rotation-ambiguous, kept so users can
    compare.

Everything that does not depend on ``alpha`` is precomputed in a :class:`Blender`, so a new
``alpha`` costs one (n_frames x mK) @ (mK x 3N) product.

How the result is formed (``Params.synthesis``; the pipeline does it, measured in docs/method.md):

``interpolate`` (default)
    Each of A's bones turns toward B's (in A's timing) by ``alpha`` along the great circle
    (:func:`blend_in_directions`), the body rebuilt from the root with A's bone lengths, the root
    walking A's path with steps blended toward B's stride (:func:`blend_trajectory`). ``alpha = 0``
    is A exactly, and no bone ever stretches. An exchange in this form moves only the exchanged
    basic motion's components (as ``delta``).
``delta``
    A's own motion plus what ``alpha`` changes in the components, :meth:`Blender.change`, plus the
    change of what the components leave out (B's residual minus A's), then turned in bone
    directions the same way. ``alpha = 0`` is A exactly.
``paper``
    The paper's reconstruction-only form, ``Blender.__call__``: ``alpha = 0`` is A's sparse
    reconstruction, and bone lengths are restored afterwards.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from motionviewer.core.errors import ParameterError, check_range
from motionviewer.core.lite import linear_sum_assignment  # scipy.optimize costs 0.3-0.45 s of start-up
from motionviewer.core.preprocess import set_bone_lengths
from motionviewer.core.svd import svd

if TYPE_CHECKING:
    from motionviewer.core.decomposition import BasicMotions
    from motionviewer.core.preprocess import RootTrajectory

__all__ = ["core_components", "match_components", "Blender", "READINGS", "MODES", "SYNTHESES", "FEET",
           "restore_bone_lengths", "bone_directions", "slerp_directions", "build_from_directions",
           "blend_in_directions", "trajectory_steps", "blend_trajectory", "walk_steps", "DirectionSlerp"]

READINGS = ("consistent", "literal")
SYNTHESES = ("difference", "interpolate", "paper")
FEET = ("lock", "floor", "off")
MODES = ("blend", "exchange")


def core_components(C: npt.NDArray[np.float64]) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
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
    U, S, Vt = svd(np.asarray(C, dtype=float), full_matrices=False)
    return U * S, Vt


def match_components(C1: npt.NDArray[np.float64], C2: npt.NDArray[np.float64],
                     ) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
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
    def build(cls, bm1: BasicMotions, bm2: BasicMotions, mode: str = "blend", reading: str = "consistent",
              level: int = 0) -> "Blender":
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
            # A pair whose components share no joint (cosine exactly 0: sparse rows on disjoint
            # joints, paired because nothing better was left) has no sign that makes the
            # components agree, and the +1 it got made the result depend on each component's
            # arbitrary sign (33 mm at the second basic motion of Bandai normal vs tired). Their
            # weight curves (both in clip 1's timing) decide instead: B's component plays the
            # part in time that A's plays.
            orthogonal = sim <= 1e-12
            if orthogonal.any():
                corr = np.einsum("fk,fk->k", d1.W[:, orthogonal], d2.W[:, order[orthogonal]])
                signs = signs.copy()
                signs[orthogonal] = np.where(corr < 0, -1.0, 1.0)
            matching.append({"order": order, "signs": signs, "similarity": sim})
            Ws.append(d1.W)
            Ps.append(d1.C)
            if mode == "exchange" and i != level:
                Qs.append(d1.C)
                continue
            Kc1, Vt1 = core_components(d1.C)
            if reading == "consistent":
                C2m = signs[:, None] * d2.C[order]
                # V1 V1^T must project on clip 1's row space only. Where a component is unused
                # (a zero row, which the exact solver leaves where the budget is worth more on the
                # others), the SVD completes V1 with arbitrary directions of the null space, which
                # differ from one LAPACK build (or component sign) to the next.
                S1 = np.linalg.norm(Kc1, axis=0)
                span = Vt1[S1 > 1e-12 * max(float(S1.max(initial=0.0)), 1e-300)]
                Qs.append((C2m @ span.T) @ span)
            else:
                Kc2, _ = core_components(d2.C)
                Qs.append(Kc2 @ Vt1)
        return cls(np.hstack(Ws), np.vstack(Ps), np.vstack(Qs), matching)

    def __call__(self, alpha) -> np.ndarray:
        """The synthesised motion (normalised space), shape (n_frames, 3N)."""
        alpha = check_range("alpha", alpha, 0, 1)
        return self.W @ (self.P + alpha * (self.Q - self.P))

    def change(self, alpha: float) -> np.ndarray:
        """What ``alpha`` changes in the reconstruction, ``alpha W (Q - P)``, shape (n_frames, 3N).

        The delta synthesis adds this to A's own motion, so ``alpha = 0`` is A exactly.
        """
        alpha = check_range("alpha", alpha, 0, 1)
        return self.W @ (alpha * (self.Q - self.P))


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 1e-12)


def bone_directions(positions: npt.NDArray[np.float64], parents: Sequence[int]) -> np.ndarray:
    """Unit vector of each bone, parent to joint, shape (n_frames, n_joints, 3) (zero for the root)."""
    pos = np.asarray(positions, dtype=float)
    par = np.asarray(parents)
    bones = pos - pos[:, np.where(par < 0, 0, par)]
    bones[:, par < 0] = 0.0
    return _unit(bones)


class DirectionSlerp:
    """Spherical interpolation of unit vectors with everything but ``alpha`` precomputed.

    Parameters
    ----------
    u0, u1 : ndarray, shape (..., 3)
        Unit vectors (``alpha = 0`` gives ``u0``, ``1`` gives ``u1``). Where the two are (nearly)
        parallel or opposite the normalised linear blend is used.
    """

    def __init__(self, u0: npt.ArrayLike, u1: npt.ArrayLike) -> None:
        self.u0 = np.asarray(u0, dtype=float)
        self.u1 = np.asarray(u1, dtype=float)
        dot = np.clip(np.einsum("...c,...c->...", self.u0, self.u1), -1.0, 1.0)
        self.theta = np.arccos(dot)
        s = np.sin(self.theta)
        self.ok = s > 1e-4
        self.inv_sin = np.where(self.ok, 1.0 / np.where(self.ok, s, 1.0), 0.0)

    def __call__(self, alpha) -> np.ndarray:
        """The interpolated unit vectors, shape like ``u0``."""
        w0 = np.sin((1.0 - alpha) * self.theta) * self.inv_sin
        w1 = np.sin(alpha * self.theta) * self.inv_sin
        out = w0[..., None] * self.u0 + w1[..., None] * self.u1
        if not self.ok.all():
            bad = ~self.ok
            out[bad] = _unit((1.0 - alpha) * self.u0[bad] + alpha * self.u1[bad])
        return out


def slerp_directions(u0: npt.ArrayLike, u1: npt.ArrayLike, alpha: float) -> np.ndarray:
    """Spherical interpolation of unit vectors, shape (..., 3); ``alpha`` 0 gives ``u0``, 1 ``u1``.

    Where the two are (nearly) parallel or opposite, the normalised linear blend is used. See
    :class:`DirectionSlerp` to interpolate the same pair at many ``alpha``.
    """
    return DirectionSlerp(u0, u1)(alpha)


def build_from_directions(root: npt.NDArray[np.float64], directions: npt.NDArray[np.float64], parents: Sequence[int],
                          lengths: npt.NDArray[np.float64]) -> np.ndarray:
    """Joint positions from the root path and bone directions, shape (n_frames, n_joints, 3).

    Parameters
    ----------
    root : ndarray, shape (n_frames, 3)
    directions : ndarray, shape (n_frames, n_joints, 3)
        Unit bone directions (the root's is ignored).
    parents : sequence of int
        Parents first (the canonical order).
    lengths : ndarray, shape (n_joints,)
    """
    from motionviewer.core.preprocess import _tree_levels

    par = tuple(int(p) for p in parents)
    # joints-first so each level's joints are contiguous blocks; one step per tree level, not per joint
    d = np.ascontiguousarray(np.asarray(directions, dtype=float).transpose(1, 0, 2))
    d *= np.asarray(lengths, dtype=float)[:, None, None]
    out = np.empty_like(d)
    out[par.index(-1)] = root
    for js, ps in _tree_levels(par):
        out[js] = out[ps] + d[js]
    return out.transpose(1, 0, 2)


def blend_in_directions(pos_a: npt.NDArray[np.float64], pos_target: npt.NDArray[np.float64], alpha: float,
                        parents: Sequence[int], lengths: npt.NDArray[np.float64]) -> np.ndarray:
    """Move from A toward a target pose by turning bones, never stretching them.

    Each bone turns from its direction in A toward its direction in the target along the great
    circle by ``alpha`` (:func:`slerp_directions`); the root moves linearly. Bone lengths are
    ``lengths`` on every frame, so restoring them afterwards moves nothing, whereas blending joint
    positions shortens every bone whose two ends turn (a swinging arm blended with its mirror
    image folds up).

    Parameters
    ----------
    pos_a, pos_target : ndarray, shape (n_frames, n_joints, 3)
        A, and what ``alpha = 1`` should look like.
    alpha : float
    parents : sequence of int
    lengths : ndarray, shape (n_joints,)

    Returns
    -------
    ndarray, shape (n_frames, n_joints, 3)
    """
    par = np.asarray(parents)
    root = int(np.flatnonzero(par < 0)[0])
    d = slerp_directions(bone_directions(pos_a, parents), bone_directions(pos_target, parents), alpha)
    r = pos_a[:, root] + alpha * (pos_target[:, root] - pos_a[:, root])
    return build_from_directions(r, d, parents, lengths)


def _yaw2(d, cos, sin):
    """Rotate ground-plane vectors (F, 2) ``(x, z)`` about +Y, the way ``preprocess._rotate_yaw`` does."""
    return np.column_stack([cos * d[:, 0] + sin * d[:, 1], cos * d[:, 1] - sin * d[:, 0]])


def trajectory_steps(trajectory: RootTrajectory) -> np.ndarray:
    """Per-frame ground-plane steps of a root trajectory in its own heading frame, shape (n_frames, 2).

    Row 0 is zero; row ``i`` is the move from frame ``i - 1`` to ``i`` as (left, forward) metres.
    """
    d = np.diff(trajectory.xz, axis=0, prepend=trajectory.xz[:1])
    return _yaw2(d, trajectory.cos, -trajectory.sin)


def blend_trajectory(trajectory_a: RootTrajectory, steps_a: npt.NDArray[np.float64], steps_b: npt.NDArray[np.float64],
                     alpha: float) -> RootTrajectory:
    """A's path, walked with steps blended between A's and B's (in A's timing).

    B's legs carry B's stride: put on A's root speed they slide over the floor. Blending the step
    (forward and sideways distance per frame, in the walker's own frame) lets the root move as far
    per step as the blended legs reach, while A's heading (where it turns) is kept.

    Parameters
    ----------
    trajectory_a : RootTrajectory
    steps_a, steps_b : ndarray, shape (n_frames, 2)
        :func:`trajectory_steps` of A and of B in A's timing.
    alpha : float

    Returns
    -------
    RootTrajectory
    """
    return walk_steps(trajectory_a, steps_a + alpha * (steps_b - steps_a))


def walk_steps(trajectory: RootTrajectory, steps: npt.NDArray[np.float64]) -> RootTrajectory:
    """A path with ``trajectory``'s start and heading, walked with ``steps`` (n_frames, 2).

    ``steps`` are (left, forward) metres per frame in the walker's frame (:func:`trajectory_steps`);
    ``walk_steps(t, trajectory_steps(t))`` is ``t`` again.
    """
    from motionviewer.core.preprocess import RootTrajectory

    world = _yaw2(np.asarray(steps, dtype=float), trajectory.cos, trajectory.sin)
    return RootTrajectory(trajectory.xz[0] + np.cumsum(world, axis=0), trajectory.heading)


def restore_bone_lengths(positions: npt.NDArray[np.float64], parents: Sequence[int],
                         lengths: npt.NDArray[np.float64]) -> np.ndarray:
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
