"""The whole method as cached stages: :class:`Params` and :class:`Session`.

Data flow (DESIGN.md): file -> ``Motion`` -> map to the canonical joints -> keep the joints both
clips have -> retarget both to clip A's bone lengths -> resample to 30 fps -> split off the root
trajectory and heading -> DTW of B onto A on both feet's heights (open ends) -> warp B to A's
frames (index smoothed) -> normalise (one deviation pooled over both, each clip centred on its own
mean pose) -> decompose each (a chain of ``levels`` basic motions, degenerate components repaired)
-> the result in the chosen form (``synthesis``: A's bones turned toward B's, or A plus the
components' change, or the paper's reconstruction) on a stride-blended root path -> feet kept out
of the floor (and planted, ``feet="lock"``) -> ``Motion``.

Mean pose (a choice the paper leaves open): each clip is centred on its own mean pose before it is
decomposed, and the blend moves the mean pose from A's to B's with the same ``alpha`` as the core
components. Centring on a pooled mean instead would leave a dense offset (the difference of the
two mean postures) for the sparse components to carry: on the Bandai normal/old pair it made the
error 5x the SVD bound at f = 0.1 instead of 2.9x. An exchange keeps A's mean pose.

A :class:`Session` caches each stage keyed on the parameters it depends on, so a change of
``alpha`` re-runs only the blend and the post-processing; ``k``/``f``/``levels`` the decomposition;
the DTW settings the alignment. :meth:`Session.decompose` is thread-safe (the viewer calls it in
a worker thread) and :meth:`Session.synthesize` is fast once the decomposition is cached.

BLAS threads: the matrices of this method are small, and two BLAS threads make them slower and
erratic on this kind of machine (DESIGN.md), so a Session limits BLAS to one thread for the
process (``limit_blas=False`` opts out; see :mod:`motionviewer.core.blas`).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
import threading
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from motionviewer.core import dtw as dtw_mod
from motionviewer.core.blas import limit_blas_threads  # re-exported: its home before core.blas
from motionviewer.core.decomposition import BasicMotions, decompose_levels, svd_bound
from motionviewer.core.difference import CANCEL_LIMIT, WEIGHT_SMOOTH, StyleDifference, rebuild_rep, style_rep
from motionviewer.core.errors import MotionViewerError
from motionviewer.core.contacts import (
    blend_contacts, blend_slides, detect_contacts, foot_slides, keep_feet_above_floor, plant_feet,
)
from motionviewer.core.metrics import (
    bone_error_mm, displacement_mm, floor_heights, floor_penetration_mm, foot_skate_mm, jitter_mm, pose_distance_mm,
    rmse_mm, skating_mm,
)
from motionviewer.core.style import features_of_positions, gap_share, style_block
from motionviewer.core.motion import Motion
from motionviewer.core.params import PARAM_RANGES, Params  # Params lives with its table; re-exported here
from motionviewer.core.preprocess import (
    MIN_FRAMES, Normaliser, RootTrajectory, fit_normaliser, flatten, join_root, reference_lengths, resample,
    retarget, split_root, unflatten,
)
from motionviewer.core.skeleton import CANONICAL_JOINTS, map_to_canonical
from motionviewer.core.synthesis import (
    Blender, DirectionSlerp, blend_trajectory, bone_directions,
    build_from_directions, restore_bone_lengths, trajectory_steps, walk_steps,
)

__all__ = ["Params", "Session", "Prepared", "Result", "ClipDecomposition", "decompose_clip", "canonical_clip",
           "limit_blas_threads", "PARAM_RANGES"]

log = logging.getLogger(__name__)

#: Gaussian width (frames at 30 fps; scaled with the working rate) of the warp-index smoothing:
#: the DTW path's stair steps make warped B stop and start. Re-measured once the DTW followed B's
#: walk (feet-z), on the 13 benchmark pairs and 8 more (swapped CMU pairs, Bandai styles against
#: each other, the demo pairs the other way): 4 frames keeps as many pairs with every feature
#: monotone and >= 0.8 of the gap as 2 (14 of 21), and brings the jitter within 1.5x A's on 19 of
#: 21 instead of 15 and the skating within its bound on 17 instead of 16 (6 frames: 14, 19, 16).
#: Played 1.2-2.3x faster in places, B's third differences grow with the cube of the rate.
WARP_SMOOTH_FRAMES = 4


def _ratio(rmse, bound) -> float:
    """RMSE over the SVD bound; 1 when both are rounding noise (K at or above the rank)."""
    if bound > 1e-9:
        return rmse / bound
    return 1.0 if rmse < 1e-6 else float("inf")


def canonical_clip(motion: Motion, user_mapping: dict[str, str] | None = None) -> Motion:
    """``motion`` mapped onto the canonical joints (a clip already on them passes through)."""
    if set(motion.joint_names) <= set(CANONICAL_JOINTS) and "mapping" in motion.meta:
        return motion
    return map_to_canonical(motion, user=user_mapping)


def _working_clip(m: Motion, lengths, fps):
    """A canonical clip retargeted to ``lengths`` and resampled to ``fps``, with its root split off.

    The one preparation both :class:`Session` (per clip of a pair) and :func:`decompose_clip` run.

    Returns
    -------
    (Motion, ndarray (F, N, 3), RootTrajectory)
    """
    _check_frames(m, "as read")
    m = resample(retarget(m, lengths), fps)
    _check_frames(m, f"at {fps:g} fps")
    local, traj = split_root(m)
    return m, local, traj


def _basic_motions(X, params):
    """:func:`decompose_levels` of ``X`` (F, 3N) with every decomposition option of ``params``."""
    return decompose_levels(X, params.levels, params.k, params.f, thresholding=params.thresholding,
                            weights=params.weights, solver=params.solver, step=params.step, init=params.init,
                            max_iter=params.max_iter, tol=params.tol)


def _reconstruction_metrics(X, bm, std, rank) -> dict:
    """RMSE of ``bm`` against ``X`` (normalised, (F, 3N)) in mm, the rank-``rank`` SVD bound, their
    ratio, and the sparsity of the components."""
    F, D = X.shape
    r = rmse_mm(X, bm.reconstruct(), std)
    b = float(svd_bound(X, rank) * std * 1000.0 / np.sqrt(F * D))
    C = np.vstack([d.C for d in bm.levels])
    return {"rmse_mm": r, "svd_bound_mm": b, "ratio_to_svd_bound": _ratio(r, b),
            "nnz_fraction": float(np.count_nonzero(C)) / C.size,
            "joint_fraction": float(np.mean([d.joint_fraction for d in bm.levels]))}


def _check_frames(m: Motion, stage: str):
    if m.n_frames < MIN_FRAMES:
        raise MotionViewerError(
            f"{m.name} has {m.n_frames} frame{'s' if m.n_frames != 1 else ''} {stage}; the method needs at least "
            f"{MIN_FRAMES} frames ({MIN_FRAMES / 30:.2f} s at 30 fps)")


@dataclass(frozen=True, eq=False)
class Prepared:
    """Both clips pre-processed and aligned (everything before the decomposition).

    Attributes
    ----------
    joint_names : tuple of str
        Canonical slots both clips have, in canonical order (N of them).
    parents : tuple of int
    absent : tuple of str
        Canonical slots left out because a clip lacks them.
    lengths : ndarray, shape (N,)
        Reference bone lengths (clip A's medians), metres.
    a, b : Motion
        Both clips retargeted to ``lengths`` and at the working rate, world space.
    b_warped : Motion
        B's motion in A's timing (DTW), on A's trajectory.
    traj_a, traj_b : RootTrajectory
    local_a : ndarray, shape (F1, N, 3)
    local_b : ndarray, shape (F2, N, 3)
        Root-relative motion (see :func:`motionviewer.core.preprocess.split_root`).
    alignment : Alignment
    normaliser : Normaliser
        One global deviation pooled over A and warped B, with A's mean pose.
    mean_b : ndarray, shape (3N,)
        Warped B's own mean pose.
    X1, X2 : ndarray, shape (F1, 3N)
        Normalised motion of A and of warped B, each centred on its own mean pose.
    timings_ms : dict
    """

    joint_names: tuple
    parents: tuple
    absent: tuple
    lengths: np.ndarray
    a: Motion
    b: Motion
    b_warped: Motion
    traj_a: RootTrajectory
    traj_b: RootTrajectory
    local_a: np.ndarray
    local_b: np.ndarray
    alignment: dtw_mod.Alignment
    normaliser: Normaliser
    mean_b: np.ndarray
    X1: np.ndarray
    X2: np.ndarray
    timings_ms: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return self.X1.shape[0]

    @property
    def warp_index(self) -> np.ndarray:
        """B's fractional frame for each of A's frames, the DTW path's index smoothed, shape (F1,):
        the one warp B's joints, root path and feet are all taken at."""
        return dtw_mod.smooth_index(self.alignment.index_b, WARP_SMOOTH_FRAMES * self.a.fps / 30.0)

    def joint_heights(self, joint: str = "l_ankle") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One joint's height in A, in B and in B warped to A's timing, shapes (F1,), (F2,), (F1,).

        A readable curve to draw under the DTW path when the aligned signal itself is not (the
        ``pose`` feature's principal axes, the ``feet-z`` feature's standardised heights).
        """
        j = self.joint_names.index(joint)
        return self.local_a[:, j, 1], self.local_b[:, j, 1], self.b_warped.positions[:, j, 1]

    def mean_pose(self, alpha: float = 0.0) -> np.ndarray:
        """``(1 - alpha) mean_A + alpha mean_B``, shape (3N,)."""
        return self.normaliser.mean + alpha * (self.mean_b - self.normaliser.mean)

    def to_world(self, Xn: np.ndarray, alpha: float = 0.0) -> np.ndarray:
        """Normalised motion (F1, 3N) -> world positions (F1, N, 3) on A's trajectory (no restoration).

        The mean pose added back is :meth:`mean_pose` of ``alpha``.
        """
        X = np.asarray(Xn) * self.normaliser.std + self.mean_pose(alpha)
        return join_root(unflatten(X), self.traj_a)


@dataclass(frozen=True, eq=False)
class Result:
    """A synthesised motion and what measures it.

    Attributes
    ----------
    motion : Motion
        Synthesised clip, world space, canonical joints, A's timing, bone lengths restored.
    before_restoration : ndarray, shape (F1, N, 3)
        The same before bone-length restoration.
    metrics : dict
        JSON-ready numbers (see :meth:`Session.synthesize`).
    timings_ms : dict
        Milliseconds per stage of this call (0 for cached stages).
    params : Params
    prepared : Prepared
    basic_motions : tuple of (BasicMotions, BasicMotions)
        Decompositions of A and of warped B.
    """

    motion: Motion
    before_restoration: np.ndarray
    metrics: dict
    timings_ms: dict
    params: Params
    prepared: Prepared
    basic_motions: tuple


class Session:
    """Two clips and the cached stages of the method between them.

    Parameters
    ----------
    motion_a, motion_b : Motion
        Clip A (the timing, trajectory and bone lengths of the result) and clip B (the style
        blended in). Any skeleton the mapping understands; any frame rate.
    user_mapping : dict, optional
        Joint-mapping overrides for both clips (see :func:`motionviewer.core.skeleton.load_mapping_file`).
    limit_blas : bool
        Limit BLAS to one thread (see the module docstring).
    """

    def __init__(self, motion_a: Motion, motion_b: Motion, user_mapping: dict[str, str] | None = None,
                 limit_blas: bool = True) -> None:
        if limit_blas:
            limit_blas_threads()
        self.motion_a = motion_a
        self.motion_b = motion_b
        self.user_mapping = user_mapping
        self._lock = threading.RLock()
        # caches, keyed by fps or by the Params key of the stage (see Params._prep_key etc.)
        self._canon: dict[float, tuple[Any, ...]] = {}
        self._prepared: dict[tuple[Any, ...], Prepared] = {}
        self._decomp: dict[tuple[Any, ...], tuple[BasicMotions, BasicMotions]] = {}
        self._blend: dict[tuple[Any, ...], Any] = {}  # Blender, and the directions form's tuple
        self._decomp_metrics: dict[tuple[Any, ...], dict[str, Any]] = {}
        self._feet: dict[tuple[Any, ...], Any] = {}
        self._difference: dict[tuple[Any, ...], StyleDifference] = {}
        self._difference_ms: dict[tuple[Any, ...], float] = {}
        self._explained: dict[tuple[Any, ...], dict[str, Any] | None] = {}
        # A's and B's style features, or False where a joint they need is absent
        self._styles: dict[tuple[Any, ...], tuple[dict[str, float], dict[str, float]] | Literal[False]] = {}

    # -- stages ---------------------------------------------------------------------------
    def _canonical(self, fps):
        with self._lock:
            if fps in self._canon:
                return self._canon[fps]
        t0 = time.perf_counter()
        a = canonical_clip(self.motion_a, self.user_mapping)
        b = canonical_clip(self.motion_b, self.user_mapping)
        common = tuple(n for n in CANONICAL_JOINTS if n in a.joint_names and n in b.joint_names)
        absent = tuple(n for n in CANONICAL_JOINTS if n not in common)
        a, b = a.subset(common), b.subset(common)
        _check_frames(a, "as read")
        _check_frames(b, "as read")
        lengths = reference_lengths(a)
        a, local_a, traj_a = _working_clip(a, lengths, fps)
        b, local_b, traj_b = _working_clip(b, lengths, fps)
        out = (common, absent, lengths, a, b, local_a, traj_a, local_b, traj_b, (time.perf_counter() - t0) * 1e3)
        with self._lock:
            self._canon[fps] = out
        return out

    def prepared(self, params: Params | None = None) -> Prepared:
        """Pre-processing and DTW for ``params`` (cached on fps and the DTW settings)."""
        params = (params or Params()).validate()
        key = params._prep_key()
        with self._lock:
            if key in self._prepared:
                return self._prepared[key]
        common, absent, lengths, a, b, local_a, traj_a, local_b, traj_b, t_canon = self._canonical(params.fps)
        t0 = time.perf_counter()
        sa = dtw_mod.foot_signal(local_a, common, params.dtw_joint, params.dtw_feature, params.fps)
        sb = dtw_mod.foot_signal(local_b, common, params.dtw_joint, params.dtw_feature, params.fps)
        if params.dtw_feature == "pose":
            # all 3N coordinates cost the kernel 7x the time of their leading axes, for the same path
            sa, sb = dtw_mod.reduce_pair(sa, sb)
        alignment = dtw_mod.align(sa, sb, params.dtw_window, open_end=params.dtw_open)
        t_dtw = (time.perf_counter() - t0) * 1e3
        t0 = time.perf_counter()
        # the path's stair steps would make warped B stop and start (jitter): smooth the index
        local_bw = dtw_mod.warp(local_b, dtw_mod.smooth_index(alignment.index_b, WARP_SMOOTH_FRAMES * params.fps / 30.0))
        X1, X2 = flatten(local_a), flatten(local_bw)
        # one deviation pooled over both puts the components in one space; each clip is centred
        # on its own mean pose, so that no dense offset between the two mean poses has to be
        # carried by sparse components (it is blended on its own, see ``mean_pose``)
        pooled = fit_normaliser(X1, X2)
        norm = Normaliser(X1.mean(axis=0), pooled.std)
        mean_b = X2.mean(axis=0)
        b_warped = Motion(join_root(local_bw, traj_a), params.fps, common, a.parents, f"{b.name} (in {a.name}'s timing)",
                          b.source, dict(b.meta))
        prep = Prepared(common, a.parents, absent, lengths, a, b, b_warped, traj_a, traj_b, local_a, local_b,
                        alignment, norm, mean_b, norm.normalise(X1), (X2 - mean_b) / norm.std,
                        {"preprocess": t_canon, "dtw": t_dtw, "normalise": (time.perf_counter() - t0) * 1e3})
        with self._lock:
            self._prepared.setdefault(key, prep)
            return self._prepared[key]

    def has_decomposition(self, params: Params) -> bool:
        """True when :meth:`decompose` for ``params`` would return at once."""
        params = params.validate()
        key = params._decomp_key()
        with self._lock:
            return key in self._decomp and (params.synthesis != "difference" or key in self._difference)

    def style_difference(self, params: Params | None = None) -> StyleDifference:
        """The A-to-B difference and its basic motions (:mod:`motionviewer.core.difference`; cached
        on k, f, levels, the options and the preparation).

        The difference is taken in :func:`~motionviewer.core.difference.style_rep`: A's bones and
        warped B's on A's lengths, the pelvis height and each frame's step, in the walker's frame.
        """
        params = (params or Params()).validate()
        key = params._decomp_key()
        with self._lock:
            if key in self._difference:
                return self._difference[key]
        prep = self.prepared(params)
        t0 = time.perf_counter()
        idx = prep.warp_index
        rep_a = style_rep(prep.local_a, trajectory_steps(prep.traj_a), prep.parents, prep.lengths)
        rep_b = style_rep(dtw_mod.warp(prep.local_b, idx), trajectory_steps(prep.traj_b.resampled(idx)), prep.parents,
                          prep.lengths)
        sd = StyleDifference.build(rep_a, rep_b, params.levels, params.k, params.f,
                                   smooth=WEIGHT_SMOOTH * params.fps / 30.0, thresholding=params.thresholding,
                                   weights=params.weights, solver=params.solver, step=params.step, init=params.init,
                                   max_iter=params.max_iter, tol=params.tol)
        elapsed = (time.perf_counter() - t0) * 1e3
        with self._lock:
            if key not in self._difference:
                self._difference[key] = sd
                self._difference_ms[key] = elapsed
            return self._difference[key]

    def decompose(self, params: Params | None = None) -> tuple[BasicMotions, BasicMotions]:
        """Basic motions of A and of warped B (cached on k, f, levels and the options).

        Returns
        -------
        (BasicMotions, BasicMotions)
        """
        params = (params or Params()).validate()
        key = params._decomp_key()
        if params.synthesis == "difference":
            self.style_difference(params)
        with self._lock:
            if key in self._decomp:
                return self._decomp[key]
        prep = self.prepared(params)
        t0 = time.perf_counter()
        bm1 = _basic_motions(prep.X1, params)
        bm2 = _basic_motions(prep.X2, params)
        elapsed = (time.perf_counter() - t0) * 1e3
        with self._lock:
            if key not in self._decomp:
                self._decomp[key] = (bm1, bm2)
                self._decomp_metrics[key] = self._decomposition_metrics(prep, params, bm1, bm2, elapsed)
            return self._decomp[key]

    @staticmethod
    def _decomposition_metrics(prep, params, bm1, bm2, elapsed_ms):
        rank = params.k * params.levels
        std = prep.normaliser.std
        out = _reconstruction_metrics(prep.X1, bm1, std, rank)
        b = _reconstruction_metrics(prep.X2, bm2, std, rank)
        out.update({
            "rmse_b_mm": b["rmse_mm"], "svd_bound_b_mm": b["svd_bound_mm"],
            "n_iter": bm1.n_iter, "n_iter_b": bm2.n_iter,
            "converged": bool(all(d.converged for d in bm1.levels + bm2.levels)),
            "energy_share": [float(x) for x in bm1.energy_share],
            "decompose_ms": elapsed_ms,
        })
        return out

    def blender(self, params: Params) -> Blender:
        """The precomputed blend for ``params`` (everything but ``alpha``)."""
        params = params.validate()
        key = params._blend_key()
        with self._lock:
            if key in self._blend:
                return self._blend[key]
        bm1, bm2 = self.decompose(params)
        bl = Blender.build(bm1, bm2, params.mode, params.reading, params.level_index)
        with self._lock:
            self._blend.setdefault(key, bl)
            return self._blend[key]

    def _feet_data(self, params: Params):
        """A's floor, A's contacts and B's contacts in A's timing (cached with the preparation)."""
        key = params._prep_key()
        with self._lock:
            if key in self._feet:
                return self._feet[key]
        prep = self.prepared(params)
        names, fps = prep.joint_names, params.fps
        floor = floor_heights(prep.a.positions, names)
        ca = detect_contacts(prep.a.positions, names, fps, floor)
        # B's contacts on B's own motion (its feet really stop there), carried into A's timing
        cb = detect_contacts(prep.b.positions, names, fps)
        idx = np.clip(np.rint(prep.alignment.index_b).astype(int), 0, prep.b.n_frames - 1)
        cb = cb[idx]
        out = (floor, ca, cb)
        with self._lock:
            self._feet.setdefault(key, out)
            return self._feet[key]

    def _form(self, params: Params, prep: Prepared, bms, bl: Blender):
        """The synthesised motion in normalised space, and the alpha its mean pose moves by
        (the ``paper`` and ``interpolate`` forms; see :mod:`motionviewer.core.synthesis`).
        """
        alpha = params.alpha
        mean_alpha = alpha if params.mode == "blend" else 0.0
        if params.synthesis == "paper":
            return bl(alpha), mean_alpha
        if params.mode == "blend":
            return prep.X1 + alpha * (prep.X2 - prep.X1), alpha
        # an exchange in the interpolate form: A plus the change of the exchanged basic motion
        return prep.X1 + bl.change(alpha), mean_alpha

    def _carried_share(self, params: Params) -> float:
        """How far toward B the carried part of the style goes, 0 to 1, for the feet: the share of the
        difference's energy the carried levels reproduce over what all of them do (1 in the other
        forms' blend, and for every level carried; 0 with none). The feet follow A's and B's own
        slides in that proportion times alpha, so a result that carries nothing is A, feet included."""
        if params.synthesis != "difference":
            return 1.0 if params.mode == "blend" else 0.0
        key = params._blend_key() + ("carried share",)
        with self._lock:
            if key in self._blend:  # per blend, not per alpha: the whole capture was 0.3 ms of every alpha change
                return self._blend[key]
        whole = self.style_difference(params).captured()
        share = float(np.clip(self._captured_carried(params) / whole, 0.0, 1.0)) if whole > 0 else 0.0
        with self._lock:
            return self._blend.setdefault(key, share)

    def _captured_carried(self, params: Params) -> float:
        """:meth:`StyleDifference.captured` of the carried levels, cached per blend (not per alpha)."""
        key = params._blend_key() + ("captured carried",)
        with self._lock:
            if key in self._blend:
                return self._blend[key]
        share = self.style_difference(params).captured(params.carried)
        with self._lock:
            return self._blend.setdefault(key, share)

    def _carried(self, params: Params) -> tuple[np.ndarray, np.ndarray]:
        """A's style representation and the carried basic motions' sum, both (F1, 3N) (cached per blend)."""
        key = params._blend_key() + ("difference",)
        with self._lock:
            if key in self._blend:
                return self._blend[key]
        sd = self.style_difference(params)
        out = (sd.rep_a, sd.carried(params.carried))
        with self._lock:
            self._blend.setdefault(key, out)
            return self._blend[key]

    def _directions(self, params: Params, prep: Prepared, bms, bl: Blender):
        """Bone directions and root path of A and of the ``alpha = 1`` target (cached per blend).

        The interpolate form turns A's bones toward the target's by ``alpha``
        (:func:`motionviewer.core.synthesis.blend_in_directions`), so bones keep their lengths.
        """
        key = params._blend_key() + ("directions",)
        with self._lock:
            if key in self._blend:
                return self._blend[key]
        Xt, mean_alpha = self._form(params.replace(alpha=1.0), prep, bms, bl)
        target = unflatten(np.asarray(Xt) * prep.normaliser.std + prep.mean_pose(mean_alpha))
        root = prep.parents.index(-1)
        a = prep.local_a
        steps_a = trajectory_steps(prep.traj_a)
        if params.mode == "blend":
            steps_b = trajectory_steps(prep.traj_b.resampled(prep.warp_index))
        else:
            steps_b = steps_a  # an exchange keeps A's stride
        out = (DirectionSlerp(bone_directions(a, prep.parents), bone_directions(target, prep.parents)),
               a[:, root], target[:, root], steps_a, steps_b)
        with self._lock:
            self._blend.setdefault(key, out)
            return self._blend[key]

    def synthesize(self, params: Params | None = None) -> Result:
        """Run (or reuse) every stage for ``params`` and synthesise.

        Returns
        -------
        Result
            ``metrics`` holds: ``rmse_mm`` (the reconstruction error of A by its basic motions,
            RMSE over coordinates; it does not depend on ``alpha``), ``svd_bound_mm`` (rank
            ``k * levels`` truncated-SVD error of A), ``ratio_to_svd_bound``, the same for B
            (``rmse_b_mm``, ``svd_bound_b_mm``), ``nnz_fraction`` and ``joint_fraction`` of A's
            components, ``distance_to_a_mm`` / ``distance_to_b_mm`` (mean joint distance of the
            result's poses from A's and from B's in A's timing, root ground position removed),
            ``style`` (gait features of A, B and the result and the share of the A->B gap,
            :func:`motionviewer.core.style.style_block`; None where a joint it needs is absent),
            ``feet_moved_mean_mm`` / ``feet_moved_max_mm`` (what foot locking moved), ``bone_error_before_mm`` /
            ``bone_error_after_mm`` (synthesised, against A's lengths), ``restore_mean_mm`` /
            ``restore_max_mm`` (what restoration moved), ``foot_skate_mm`` (the result),
            ``foot_skate_before_mm`` (before restoration and locking), ``foot_skate_a_mm`` (clip A),
            ``floor_penetration_mm`` (deepest foot below A's floor), ``jitter_mm`` and
            ``jitter_a_mm``, ``contact_frames`` (frames locked per foot), ``dtw_cost``, ``n_iter``,
            ``converged``, ``energy_share``, ``joints``, ``absent_joints``, ``n_frames``, ``fps``,
            ``matching``, ``synthesis`` and ``feet`` (what was used).
        """
        params = (params or Params()).validate()
        timings = {}
        t0 = time.perf_counter()
        prep = self.prepared(params)
        timings["prepare"] = (time.perf_counter() - t0) * 1e3
        t0 = time.perf_counter()
        bms = self.decompose(params)
        timings["decompose"] = (time.perf_counter() - t0) * 1e3
        t0 = time.perf_counter()
        bl = self.blender(params)
        feet = self._feet_data(params) if params.feet != "off" else None
        if params.synthesis == "interpolate":
            self._directions(params, prep, bms, bl)
        elif params.synthesis == "difference":
            self._carried(params)
        timings["blend_setup"] = (time.perf_counter() - t0) * 1e3
        t0 = time.perf_counter()
        if params.synthesis == "paper":
            Xs, mean_alpha = self._form(params, prep, bms, bl)
            before = prep.to_world(Xs, mean_alpha)
        elif params.synthesis == "difference":
            rep_a, carried = self._carried(params)
            local, steps = rebuild_rep(rep_a + params.alpha * carried, prep.parents, prep.lengths)
            before = join_root(local, walk_steps(prep.traj_a, steps))
        else:
            slerp, ra, r1, steps_a, steps_b = self._directions(params, prep, bms, bl)
            local = build_from_directions(ra + params.alpha * (r1 - ra), slerp(params.alpha), prep.parents, prep.lengths)
            before = join_root(local, blend_trajectory(prep.traj_a, steps_a, steps_b, params.alpha))
        timings["blend"] = (time.perf_counter() - t0) * 1e3
        t0 = time.perf_counter()
        # the difference and interpolate forms build every bone with A's length: restoring is the identity
        after = restore_bone_lengths(before, prep.parents, prep.lengths) if params.synthesis == "paper" else before
        timings["restore"] = (time.perf_counter() - t0) * 1e3
        t0 = time.perf_counter()
        restored = after
        contacts = None
        if feet is not None:
            floor, ca, cb = feet
            toward_b = params.alpha * self._carried_share(params)
            contacts = blend_contacts(ca, cb, toward_b)
            if params.feet == "lock":
                sa, sb = self._slides(params, prep)
                after = plant_feet(after, prep.joint_names, prep.lengths, floor,
                                   blend_slides(sa, sb, toward_b))
            else:
                after = keep_feet_above_floor(after, prep.joint_names, prep.lengths, floor)
        timings["feet"] = (time.perf_counter() - t0) * 1e3
        t0 = time.perf_counter()
        metrics = self._result_metrics(params, prep, bl, before, restored, after, contacts)
        timings["metrics"] = (time.perf_counter() - t0) * 1e3
        name = f"{params.mode}({prep.a.name}, {prep.b.name}, alpha={params.alpha:g})"
        meta = {"format": "synthesised", "params": params.as_dict(), "mapping": prep.a.meta.get("mapping")}
        motion = Motion(after, params.fps, prep.joint_names, prep.parents, name, None, meta)
        return Result(motion, before, metrics, timings, params, prep, bms)

    def _features_ab(self, params, prep):
        """A's and warped B's gait features (cached with the preparation), or None where a joint they need is absent."""
        key = params._prep_key()
        with self._lock:
            ab = self._styles.get(key)
        if ab is None:
            try:
                ab = (features_of_positions(prep.a.positions, prep.joint_names, params.fps),
                      features_of_positions(prep.b_warped.positions, prep.joint_names, params.fps))
            except MotionViewerError:
                ab = False
            with self._lock:
                self._styles[key] = ab
        return ab or None

    def _style(self, params, prep, positions):
        """The ``style`` block (:func:`motionviewer.core.style.style_block`), or None where a joint it needs is absent."""
        ab = self._features_ab(params, prep)
        if ab is None:
            return None
        return style_block(ab[0], ab[1], features_of_positions(positions, prep.joint_names, params.fps))

    def carried_gap_shares(self, params: Params, levels: Sequence[int] | None = None) -> dict[str, float | None] | None:
        """The share of each gait feature's A-to-B gap that A plus some basic motions of the style cover.

        At alpha = 1 and before the feet are planted (difference form), for the basic motions
        ``levels`` (1-based; every one by default). What ``style_components`` reports per level and
        the viewer's plot of the style against k.

        Returns
        -------
        dict or None
            :func:`motionviewer.core.style.gap_share` of the rebuilt motion; None where a joint the
            gait features need is absent.
        """
        params = params.validate()
        prep = self.prepared(params)
        ab = self._features_ab(params, prep)
        if ab is None:
            return None
        sd = self.style_difference(params)
        levels = range(1, params.levels + 1) if levels is None else levels
        local, steps = rebuild_rep(sd.rep_a + sd.carried(levels), prep.parents, prep.lengths)
        world = join_root(local, walk_steps(prep.traj_a, steps))
        return gap_share(ab[0], ab[1], features_of_positions(world, prep.joint_names, params.fps))

    def _slides(self, params: Params, prep: Prepared):
        """:func:`~motionviewer.core.contacts.foot_slides` of A and of B in A's timing (cached with the preparation)."""
        key = params._prep_key() + ("slides",)
        with self._lock:
            if key in self._feet:
                return self._feet[key]
        names = prep.joint_names
        idx = prep.warp_index
        sa = foot_slides(prep.a.positions, names, prep.traj_a.heading, floor_heights(prep.a.positions, names))
        # B's feet in B's own world at the warped times: they slide only as much as B's capture does
        sb = foot_slides(dtw_mod.warp(prep.b.positions, idx), names, prep.traj_b.resampled(idx).heading,
                         floor_heights(prep.b.positions, names))
        with self._lock:
            return self._feet.setdefault(key, (sa, sb))

    def _skating_ab(self, params: Params, prep: Prepared) -> tuple[float, float]:
        """:func:`~motionviewer.core.metrics.skating_mm` of A and of B (its own motion and floor), cached."""
        key = params._prep_key() + ("skating",)
        with self._lock:
            if key in self._feet:
                return self._feet[key]
        names, fps = prep.joint_names, params.fps
        out = (skating_mm(prep.a.positions, names, fps), skating_mm(prep.b.positions, names, fps))
        with self._lock:
            return self._feet.setdefault(key, out)

    def style_components(self, params: Params | None = None) -> dict[str, Any] | None:
        """What each basic motion of the style carries (the ``style_components`` block; difference form).

        Returns
        -------
        dict or None
            ``{"levels": [{"level": 1, "energy_share": ..., "feature_shares": {feature: share of
            its A-to-B gap that A plus this level alone covers at alpha = 1}, "joints": [...],
            "components": [{"joints": [...], "energy_share": ...}, ...]}, ...], "captured": share
            of the difference's energy all levels reproduce, "carried": the carried levels,
            "captured_carried": the same for those, "cancellation": sum of the components' energies
            over the energy of their sum, "cancelling": whether that exceeds CANCEL_LIMIT,
            "note": a sentence where they cancel, else None}``; energies are shares of ``||D||^2``
            (:mod:`motionviewer.core.difference`). None for the other forms, or where a joint
            the gait features need is absent (then ``feature_shares`` is empty, the rest stays).
        """
        params = (params or Params()).validate()
        if params.synthesis != "difference":
            return None
        key = params._decomp_key()
        with self._lock:
            block = self._explained.get(key)
        if block is None:
            block = self._explain(params)
            with self._lock:
                self._explained.setdefault(key, block)
        return {**block, "carried": list(params.carried), "captured_carried": self._captured_carried(params)}

    def _explain(self, params: Params) -> dict[str, Any]:
        prep = self.prepared(params)
        sd = self.style_difference(params)
        names = prep.joint_names
        comps = sd.components(names)
        levels = []
        for i, (share, rows) in enumerate(zip(sd.basic_motions.energy_share, comps), start=1):
            got = self.carried_gap_shares(params, (i,))
            shares = {} if got is None else {k: (None if v is None else round(v, 4)) for k, v in got.items()}
            joints = [n for n in names if any(n in c["joints"] for c in rows)]
            levels.append({"level": i, "energy_share": float(share), "feature_shares": shares, "joints": joints,
                           "components": [{"joints": c["joints"], "energy_share": round(c["energy_share"], 5)}
                                          for c in rows]})
        cancel = sd.cancellation()
        cancelling = cancel > CANCEL_LIMIT
        note = (f"the components cancel each other (their energies add up to {cancel:.1f}x the energy of their sum, "
                f"over {CANCEL_LIMIT:g}x): single components and levels mean little here; lower k or levels"
                if cancelling else None)
        return {"levels": levels, "captured": sd.captured(), "cancellation": cancel, "cancelling": cancelling,
                "note": note, "decompose_ms": self._difference_ms.get(params._decomp_key())}

    def _result_metrics(self, params, prep, bl, before, restored, after, contacts) -> dict:
        with self._lock:
            metrics = dict(self._decomp_metrics[params._decomp_key()])
        fps, names = params.fps, prep.joint_names
        floor = floor_heights(prep.a.positions, names)
        rm, rx = displacement_mm(before, restored)
        lm, lx = displacement_mm(restored, after)
        skating_ab = self._skating_ab(params, prep)
        metrics.update({
            "feet_moved_mean_mm": lm, "feet_moved_max_mm": lx,
            "synthesis": params.synthesis, "feet": params.feet,
            "distance_to_a_mm": pose_distance_mm(after, prep.a.positions),
            "distance_to_b_mm": pose_distance_mm(after, prep.b_warped.positions),
            "style": self._style(params, prep, after),
            "bone_error_before_mm": bone_error_mm(before, prep.parents, prep.lengths),
            "bone_error_after_mm": bone_error_mm(after, prep.parents, prep.lengths),
            "restore_mean_mm": rm, "restore_max_mm": rx,
            "foot_skate_mm": foot_skate_mm(after, names, fps),
            "foot_skate_before_mm": foot_skate_mm(before, names, fps),
            "foot_skate_a_mm": foot_skate_mm(prep.a.positions, names, fps),
            "floor_penetration_mm": floor_penetration_mm(after, names, floor),
            "jitter_mm": jitter_mm(after), "jitter_a_mm": jitter_mm(prep.a.positions),
            "contact_frames": None if contacts is None else [int(x) for x in contacts.sum(axis=0)],
            "dtw_cost": float(prep.alignment.cost),
            "joints": list(names), "absent_joints": list(prep.absent),
            "n_frames": prep.n_frames, "fps": fps,
            "matching": [{"order": m["order"].tolist(), "similarity": [round(float(s), 4) for s in m["similarity"]]}
                         for m in bl.matching],
            "skating_mm": skating_mm(after, names, fps, floor),
            "skating_a_mm": skating_ab[0], "skating_b_mm": skating_ab[1],
            "style_components": self.style_components(params),
        })
        return metrics


@dataclass(frozen=True, eq=False)
class ClipDecomposition:
    """One clip decomposed on its own (``motionviewer decompose``).

    Attributes
    ----------
    motion : Motion
        The canonical clip at the working rate, retargeted to its own median bone lengths.
    basic_motions : BasicMotions
    reconstruction : Motion
        Its reconstruction from the basic motions, bone lengths restored.
    metrics, timings_ms : dict
    """

    motion: Motion
    basic_motions: BasicMotions
    reconstruction: Motion
    normaliser: Normaliser
    metrics: dict
    timings_ms: dict


def decompose_clip(motion: Motion, params: Params | None = None,
                   user_mapping: dict[str, str] | None = None) -> ClipDecomposition:
    """Decompose one clip into ``levels`` basic motions and measure the reconstruction.

    The same preparation, decomposition and reconstruction measures as a :class:`Session`'s
    (``_working_clip``, ``_basic_motions``, ``_reconstruction_metrics``), for one clip on its own
    bone lengths and its own normalisation (no second clip to pool with, no DTW).
    """
    limit_blas_threads()
    params = (params or Params()).validate()
    timings = {}
    t0 = time.perf_counter()
    m = canonical_clip(motion, user_mapping)
    _check_frames(m, "as read")
    lengths = reference_lengths(m)
    m, local, traj = _working_clip(m, lengths, params.fps)
    X = flatten(local)
    norm = fit_normaliser(X)
    Xn = norm.normalise(X)
    timings["preprocess"] = (time.perf_counter() - t0) * 1e3
    t0 = time.perf_counter()
    bm = _basic_motions(Xn, params)
    timings["decompose"] = (time.perf_counter() - t0) * 1e3
    t0 = time.perf_counter()
    rec = bm.reconstruct()
    before = join_root(unflatten(norm.denormalise(rec)), traj)
    after = restore_bone_lengths(before, m.parents, lengths)
    metrics = _reconstruction_metrics(Xn, bm, norm.std, params.k * params.levels)
    metrics.update({
        "bone_error_before_mm": bone_error_mm(before, m.parents, lengths),
        "bone_error_after_mm": bone_error_mm(after, m.parents, lengths),
        "foot_skate_mm": foot_skate_mm(after, m.joint_names, params.fps),
        "foot_skate_input_mm": foot_skate_mm(m.positions, m.joint_names, params.fps),
        "dtw_cost": None, "n_iter": bm.n_iter, "converged": bool(all(d.converged for d in bm.levels)),
        "energy_share": [float(x) for x in bm.energy_share],
        "joints": list(m.joint_names), "absent_joints": [n for n in CANONICAL_JOINTS if n not in m.joint_names],
        "n_frames": m.n_frames, "fps": params.fps,
    })
    timings["postprocess"] = (time.perf_counter() - t0) * 1e3
    rec_m = Motion(after, params.fps, m.joint_names, m.parents, f"reconstruction of {m.name}", m.source,
                   {"format": "reconstruction", "params": params.as_dict()})
    return ClipDecomposition(m, bm, rec_m, norm, metrics, timings)
