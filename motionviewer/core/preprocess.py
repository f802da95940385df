"""Pre-processing: retarget, resample, split off the root motion, normalise (each step invertible).

Choices (see ``docs/method.md``):

* **Retargeting** keeps each bone's per-frame direction and sets its length, rebuilding from the root
  outward (:func:`set_bone_lengths`). The reference lengths are the per-bone medians of the
  reference clip (clip A by default).
* **Resampling** uses a cubic spline through the frames at the new times. When the rate falls (120 ->
  30 fps) the signal is first low-passed with a Gaussian whose cut-off sits at the new Nyquist rate,
  so that no aliasing folds foot impacts into the slow motion.
* **Root motion**: the method decomposes root-relative motion. :func:`split_root` removes the root's
  ground-plane translation per frame and the *heading* (yaw about Y). The heading is the walking
  direction, taken from the hip line and low-passed over about a second, so the pelvis's own
  swing in each step (a style cue) stays in the motion while the walk's turning goes to the
  trajectory. The root height stays in the motion (vertical bob is style too).
* **Normalisation** subtracts the mean pose and divides by *one* global standard deviation (a
  per-column z-score would give every joint equal energy and make the greedy initialisation
  degenerate). Two clips to be combined share statistics pooled over both.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from motionviewer.core.errors import MotionViewerError, check_range
from motionviewer.core.io.files import memory_budget
from motionviewer.core.lite import gaussian_filter1d
from motionviewer.core.motion import Motion, bone_lengths

__all__ = [
    "reference_lengths", "set_bone_lengths", "retarget", "resample", "RootTrajectory", "split_root",
    "join_root", "Normaliser", "fit_normaliser", "MIN_FRAMES",
]

#: shortest clip the pipeline takes: DTW, the SVD and the foot-contact metrics need a few frames
MIN_FRAMES = 4


def reference_lengths(motion: Motion) -> np.ndarray:
    """Median length of each bone over the clip, shape (n_joints,), 0 for the root."""
    return np.median(motion.bone_lengths(), axis=0)


def set_bone_lengths(positions: npt.NDArray[np.float64], parents: Sequence[int], lengths: npt.NDArray[np.float64],
                     fallback: npt.NDArray[np.float64] | None = None) -> np.ndarray:
    """Give every bone its length while keeping its per-frame direction.

    The one implementation of this step: retargeting, the synthesis's bone restoration and the
    rotations-only BVH export (whose re-import is exactly this of its input) all use it.

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_joints, 3)
    parents : sequence of int, length n_joints (parents first)
    lengths : ndarray, shape (n_joints,)
        Target length of the bone from each joint's parent to it (ignored for the root).
    fallback : ndarray, shape (n_joints, 3) or (3,), optional
        Unit direction given to a bone in a frame where it has no length (a capture dropout), so
        that it still gets its length, as a rotation hierarchy does; by default such a bone keeps
        zero length.

    Returns
    -------
    ndarray, shape (n_frames, n_joints, 3)
        The root stays where it is; each joint is placed from its (already placed) parent along
        the original bone direction. A bone of zero length keeps zero length (no direction)
        unless ``fallback`` is given.
    """
    # joints-first layout: each joint's frames are one contiguous block for the level loop below
    P = np.ascontiguousarray(np.asarray(positions, dtype=float).transpose(1, 0, 2))
    par = np.asarray(parents)
    root = par < 0
    bones = P - P[np.where(root, 0, par)]
    n = np.sqrt(np.einsum("jfc,jfc->jf", bones, bones))
    scale = np.divide(np.asarray(lengths, dtype=float)[:, None], n, out=np.zeros_like(n), where=n > 1e-12)
    bones *= scale[..., None]
    if fallback is not None:
        dead = (n <= 1e-12) & ~root[:, None]
        if np.any(dead):
            fb = np.broadcast_to(np.asarray(fallback, dtype=float), (len(par), 3))
            jj, ff = np.nonzero(dead)
            bones[jj, ff] = fb[jj] * np.asarray(lengths, dtype=float)[jj, None]
    out = np.empty_like(P)
    out[root] = P[root]
    # place the joints one tree level at a time (a handful of levels, not one step per joint)
    for js, ps in _tree_levels(tuple(int(p) for p in par)):
        out[js] = out[ps] + bones[js]
    return out.transpose(1, 0, 2)


@functools.lru_cache(maxsize=64)
def _tree_levels(parents):
    """Joints grouped by depth below the root, as (joints, their parents) index arrays per level."""
    depth: list[int] = []
    for j, p in enumerate(parents):
        depth.append(0 if p < 0 else depth[p] + 1)
    levels = []
    for d in range(1, max(depth) + 1 if depth else 1):
        js = np.array([j for j in range(len(parents)) if depth[j] == d])
        levels.append((js, np.array([parents[j] for j in js])))
    return tuple(levels)


def retarget(motion: Motion, lengths: npt.NDArray[np.float64]) -> Motion:
    """The clip with bone lengths ``lengths`` (shape (n_joints,)); see :func:`set_bone_lengths`."""
    return motion.with_positions(set_bone_lengths(motion.positions, motion.parents, np.asarray(lengths)))


def resample(motion: Motion, fps: float = 30.0) -> Motion:
    """The clip at ``fps`` frames per second, over the same duration.

    New frames sit at ``t = i / fps`` for ``i = 0 .. floor(duration * fps)``; a cubic spline
    interpolates positions (after an anti-alias low-pass when the rate falls).

    Raises
    ------
    MotionViewerError
        For a clip of fewer than two frames (nothing to interpolate).
    """
    fps = check_range("fps", fps, 1, 1000)
    if motion.n_frames < 2:
        raise MotionViewerError(f"{motion.name}: a clip of {motion.n_frames} frame cannot be resampled; it needs at least 2 frames")
    if abs(motion.fps - fps) < 1e-9:
        return motion
    pos = motion.positions
    ratio = motion.fps / fps
    n_new = _resampled_frames(motion, fps)
    t_old = np.arange(motion.n_frames) / motion.fps
    if ratio > 8:
        # a box pre-filter and every q-th frame first: the Gaussian's cost grows with its width,
        # and a 1e9 fps header would otherwise make it run for hours
        from scipy.ndimage import uniform_filter1d

        q = int(ratio // 4)
        pos = uniform_filter1d(pos, q, axis=0, mode="nearest")[::q]
        t_old, ratio = t_old[::q], ratio / q
    if ratio > 1.0:
        # Gaussian with its -3 dB point near the new Nyquist rate
        sigma = 0.35 * ratio
        pos = gaussian_filter1d(pos, sigma, axis=0, mode="nearest")
    t_new = np.arange(n_new) / fps
    # imported here, not at the top: scipy.interpolate pulls in scipy.optimize, 0.3-0.45 s of a
    # fresh process (benchmarks/startup_cli.py), and clips already at the working rate never need it
    from scipy.interpolate import CubicSpline

    spline = CubicSpline(t_old, pos, axis=0)
    meta = dict(motion.meta, source_fps=motion.meta.get("source_fps", motion.fps))
    return Motion(spline(t_new), fps, motion.joint_names, motion.parents, motion.name, motion.source, meta)


#: most frames a resampled clip may have (9 hours at 30 fps): a ``Frame Time: 1000`` header
#: would otherwise ask for millions of frames and tens of GiB
MAX_RESAMPLED_FRAMES = 1_000_000


def _resampled_frames(motion, fps) -> int:
    """Frames of ``motion`` resampled to ``fps``; refused when fewer than 2 or too many."""
    n_new = int(np.floor(motion.duration * fps + 1e-6)) + 1
    said = f"{motion.name}: {motion.n_frames} frames at {motion.fps:.6g} fps last {motion.duration:.6g} s"
    if n_new < 2:
        raise MotionViewerError(f"{said}: at {fps:g} fps that is a single frame (is the file's frame time right?)")
    if n_new > MAX_RESAMPLED_FRAMES or n_new * motion.n_joints * 3 * 8 * 6 > memory_budget():
        raise MotionViewerError(f"{said}: at {fps:g} fps that is {n_new:,} frames, more than the "
                                f"{MAX_RESAMPLED_FRAMES:,} (or the memory) a clip may take (is the file's frame time right?)")
    return n_new


@dataclass(frozen=True)
class RootTrajectory:
    """Ground-plane root motion taken out of a clip.

    Attributes
    ----------
    xz : ndarray, shape (n_frames, 2)
        Root position on the ground plane (metres).
    heading : ndarray, shape (n_frames,)
        Walking direction as yaw about +Y (radians, unwrapped, smoothed), 0 facing +Z.
    """

    xz: np.ndarray
    heading: np.ndarray
    cos: np.ndarray = field(init=False, repr=False)
    sin: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        # cached: every alpha change puts the synthesised motion back on this trajectory
        object.__setattr__(self, "cos", np.cos(self.heading))
        object.__setattr__(self, "sin", np.sin(self.heading))

    @property
    def n_frames(self) -> int:
        return self.xz.shape[0]

    def resampled(self, index: npt.NDArray[np.float64]) -> "RootTrajectory":
        """The trajectory at fractional frame indices ``index`` (shape (n,)), linearly."""
        idx = np.arange(self.n_frames)
        return RootTrajectory(
            np.column_stack([np.interp(index, idx, self.xz[:, 0]), np.interp(index, idx, self.xz[:, 1])]),
            np.interp(index, idx, self.heading))


def _rotate_yaw(points, cos, sin):
    """Rotate (F, J, 3) points about +Y by the per-frame angle whose cosine and sine are given (F,)."""
    c, s = cos[:, None], sin[:, None]
    x, z = points[..., 0], points[..., 2]
    out = np.empty_like(points)
    out[..., 0] = c * x + s * z
    out[..., 1] = points[..., 1]
    out[..., 2] = c * z - s * x
    return out


def heading_of(positions: npt.NDArray[np.float64], joint_names: Sequence[str], smooth_s: float = 1.0,
               fps: float = 30.0) -> np.ndarray:
    """Walking direction per frame from the hip line (radians, unwrapped), shape (n_frames,).

    The hip line ``l_hip - r_hip`` on the ground plane is the character's left; its forward is
    ``left x up``. Low-passed with a Gaussian of ``smooth_s / 2`` seconds so the pelvis's swing
    within a step is not taken as turning.
    """
    li, ri = joint_names.index("l_hip"), joint_names.index("r_hip")
    left = positions[:, li] - positions[:, ri]
    fwd_x, fwd_z = -left[:, 2], left[:, 0]  # left x up, with up = +Y
    ang = np.unwrap(np.arctan2(fwd_x, fwd_z))
    if smooth_s > 0 and len(ang) > 1:
        ang = gaussian_filter1d(ang, 0.5 * smooth_s * fps, mode="nearest")
    return ang


def split_root(motion: Motion, smooth_s: float = 1.0) -> tuple[npt.NDArray[np.float64], RootTrajectory]:
    """Remove the root's ground-plane translation and heading.

    Parameters
    ----------
    motion : Motion
        Canonical clip (needs ``l_hip`` and ``r_hip``).
    smooth_s : float
        Heading low-pass width in seconds (0: per-frame heading).

    Returns
    -------
    local : ndarray, shape (n_frames, n_joints, 3)
        Positions with the root above the origin (its height kept), facing +Z.
    trajectory : RootTrajectory
    """
    pos = motion.positions
    heading = heading_of(pos, motion.joint_names, smooth_s, motion.fps)
    xz = pos[:, 0, [0, 2]].copy()
    shifted = pos.copy()
    shifted[..., 0] -= xz[:, None, 0]
    shifted[..., 2] -= xz[:, None, 1]
    local = _rotate_yaw(shifted, np.cos(heading), -np.sin(heading))
    return local, RootTrajectory(xz, heading)


def join_root(local: npt.NDArray[np.float64], trajectory: RootTrajectory) -> np.ndarray:
    """Inverse of :func:`split_root`: put root-relative positions (n_frames, n_joints, 3) back on the trajectory."""
    out = _rotate_yaw(np.asarray(local, dtype=float), trajectory.cos, trajectory.sin)
    out[..., 0] += trajectory.xz[:, None, 0]
    out[..., 2] += trajectory.xz[:, None, 1]
    return out


@dataclass(frozen=True)
class Normaliser:
    """Mean pose and one global standard deviation.

    Attributes
    ----------
    mean : ndarray, shape (3 * n_joints,)
    std : float
    """

    mean: np.ndarray
    std: float

    def normalise(self, X: npt.NDArray[np.float64]) -> np.ndarray:
        """``(X - mean) / std`` for ``X`` of shape (n_frames, 3 * n_joints)."""
        return (np.asarray(X) - self.mean) / self.std

    def denormalise(self, Xn: npt.NDArray[np.float64]) -> np.ndarray:
        """``Xn * std + mean``: the exact inverse of :meth:`normalise`."""
        return np.asarray(Xn) * self.std + self.mean


def fit_normaliser(*Xs: npt.NDArray[np.float64]) -> Normaliser:
    """Statistics pooled over one or more clips, each of shape (n_frames_i, 3 * n_joints).

    Raises
    ------
    MotionViewerError
        If the pooled motion does not move at all (zero deviation: nothing to decompose).
    """
    allx = np.concatenate([np.asarray(x, dtype=float) for x in Xs], axis=0)
    mean = allx.mean(axis=0)
    std = float(np.sqrt(np.mean((allx - mean) ** 2)))
    if not np.isfinite(std) or std < 1e-9:
        raise MotionViewerError("the clips do not move (every pose is the same): there is no motion to decompose")
    return Normaliser(mean, std)


def flatten(local: npt.NDArray[np.float64]) -> np.ndarray:
    """(n_frames, n_joints, 3) -> (n_frames, 3 * n_joints), columns ``x1 y1 z1 x2 ...``."""
    return np.ascontiguousarray(local).reshape(local.shape[0], -1)


def unflatten(X: npt.NDArray[np.float64]) -> np.ndarray:
    """(n_frames, 3 * n_joints) -> (n_frames, n_joints, 3)."""
    return np.asarray(X).reshape(X.shape[0], -1, 3)


__all__ += ["heading_of", "flatten", "unflatten", "bone_lengths"]
