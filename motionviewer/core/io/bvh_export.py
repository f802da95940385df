"""Joint positions back to a BVH rotation hierarchy on the canonical skeleton.

:func:`motion_to_bvh` turns any :class:`~motionviewer.core.motion.Motion` on the canonical joints
(a clip after :func:`~motionviewer.core.skeleton.map_to_canonical`, or a synthesised result) into
a :class:`~motionviewer.core.io.bvh.BvhData` that Blender-style readers accept: a standard
``HIERARCHY``/``MOTION`` file, position channels on the root (and, by default, on the few joints
whose bone length drifts in the capture), three rotation channels (ZXY or ZYX) on every joint,
End Sites at the leaves.

Design choices, and why
-----------------------
* **Rest pose.** A T-pose facing +Z with Y up (BVH's usual convention; the figure's left is +X):
  spine, neck and head straight up, arms out sideways, legs straight down, feet forward. Each
  rest offset is the reference bone length (the median over frames by default) along that
  direction.
* **Exact positions at joints with several children.** One rotation can carry only one rest
  bone exactly onto its direction. The hips (spine, both hips) and the neck (head, both
  shoulders) have three children whose angles to each other drift in real capture, so each side
  bone hangs from a zero-length helper joint at its parent (``l_pelvis``/``r_pelvis`` at the
  hips, ``l_collar``/``r_collar`` at the neck), exactly as the CMU skeleton's ``LHipJoint`` does.
  The helpers' names match no canonical slot, so a re-import maps back onto the same 20 slots.
* **Stable twist.** The positions fix each bone's direction, not its roll about itself, which is
  chosen so that nothing flips between frames: the hips roll with the hip line, spine and neck
  with the shoulder line (never parallel to the bone they turn); limbs roll with the plane of the
  bone and the next one (so elbows and knees turn about one hinge axis), blended into the minimal
  swing from the parent's frame where the limb is nearly straight and that plane is undefined
  (for the legs, into the plane of shin and foot, which a straight leg still has); the ankle rolls
  with the shin-foot plane outright; helpers, wrists and the bones whose next bone is absent use
  the minimal swing alone.
* **Euler angles** come from scipy's ``Rotation.as_euler`` computation (its numpy twin in
  :mod:`motionviewer.core.lite`, which spares the command line scipy.spatial); per frame the one
  of the two equivalent Tait-Bryan triples nearer the previous frame is kept and then
  ``np.unwrap`` makes every curve continuous (no 360 degree jumps), so curve editors show smooth
  curves.
* **Units and axes.** BVH has no unit field and no comments. Files are written in metres by default
  (``unit="m"``, as in Blender, glTF and game engines, so Blender's default import shows a 1.7 m
  figure; ``"cm"`` on request), Y up, facing +Z; :func:`motionviewer.core.io.guess_scale`
  recognises the unit on re-import. ``up``/``forward`` turn the whole figure for readers that want
  another frame.
* **Zero-length bones** (CMU's Neck sits on Spine1) cannot be aimed: the rotation aims past them
  at the next joint down the chain; a frame whose joints collapse onto one point (a capture
  dropout) gets the rest orientation rather than an invalid rotation.
* **Bone lengths.** A pure rotation hierarchy has constant bones, but a real clip mapped onto the
  canonical slots has a few that drift by millimetres (a slot that skips a source joint, e.g.
  the Bandai shoulders: up to 3.4 mm from the median). By default (``stretch=False``) the file is
  rotations only, the form every BVH reader takes, with each bone at its median length;
  :func:`fixed_length_error` reports the position error this costs. ``stretch=True`` gives the
  drifting joints position channels with their length per frame, so the re-import is the clip
  itself (some readers, pybvh among them, refuse position channels below the root).

A re-import (``read_bvh`` + ``motion_from_bvh`` + ``map_to_canonical``) gives back
:func:`fixed_length` of the input: every bone direction exactly, the bone lengths made constant;
with ``stretch=True`` the input's joint positions themselves (measured on the Bandai and CMU 142
walks: at most 0.07 mm off). Measured on the same clips, no joint's world rotation turns more than
21 degrees a frame beyond the turn of the bones it carries (30 fps; a knee straightening fast,
where the roll passes from the knee's plane to the foot's), against ~180 for a flip.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
from motionviewer.core.errors import MotionViewerError, ParameterError
from motionviewer.core.io.axes import DEFAULT_FORWARD, DEFAULT_UNIT, DEFAULT_UP, UNIT_SCALE, axes_matrix, check_unit
from motionviewer.core.io.bvh import BvhData
# numpy stand-ins for scipy's Rotation: scipy.spatial.transform costs 75-90 ms of a `synth --out` start
from motionviewer.core.lite import euler_matrices, matrices_euler, rotvec_matrices
from motionviewer.core.motion import Motion, bone_lengths
from motionviewer.core.preprocess import set_bone_lengths
from motionviewer.core.skeleton import CANONICAL_JOINTS, CANONICAL_PARENTS, OPTIONAL_SLOTS

__all__ = ["motion_to_bvh", "fixed_length", "fixed_length_error", "reference_bone_lengths", "lengths_array",
           "export_error", "world_rotations", "transform_bvh", "REST_DIRECTIONS", "UNIT_SCALE"]

log = logging.getLogger(__name__)

_X, _Y, _Z = np.eye(3)
#: rest direction of the bone from each canonical joint's parent to it (T-pose, facing +Z, left +X)
REST_DIRECTIONS = {
    "spine": _Y, "neck": _Y, "head": _Y,
    "l_shoulder": _X, "l_elbow": _X, "l_wrist": _X, "l_hand": _X,
    "r_shoulder": -_X, "r_elbow": -_X, "r_wrist": -_X, "r_hand": -_X,
    "l_hip": _X, "l_knee": -_Y, "l_ankle": -_Y, "l_toe": _Z,
    "r_hip": -_X, "r_knee": -_Y, "r_ankle": -_Y, "r_toe": _Z,
}
# Rest normal of the bend plane (this bone x next bone) for limb joints: elbows bend forward,
# knees backward, ankles with the foot forward; by the right-hand rule for the rest directions.
_REST_BEND_NORMAL = {
    "l_shoulder": -_Y, "l_elbow": -_Y, "r_shoulder": _Y, "r_elbow": _Y,
    "l_wrist": -_Y, "r_wrist": _Y,  # wrists take the minimal swing (see _BEND_NEXT)
    "l_hip": _X, "l_knee": _X, "r_hip": _X, "r_knee": _X,
    "l_ankle": -_X, "r_ankle": -_X,  # (the ankle aims at the foot plane directly, see motion_to_bvh)
}
# (joint, next joint) whose bone with the joint's own bone defines the bend plane of a limb joint.
# Wrists are left out: a hand bends little and its capture is noisy (CMU's index finger swings 10
# degrees a frame at times), so its bend plane would spin; they take the minimal swing.
_BEND_NEXT = {
    "l_shoulder": ("l_elbow", "l_wrist"), "l_elbow": ("l_elbow", "l_wrist"),
    "r_shoulder": ("r_elbow", "r_wrist"), "r_elbow": ("r_elbow", "r_wrist"),
    "l_hip": ("l_knee", "l_ankle"), "l_knee": ("l_knee", "l_ankle"), "l_ankle": ("l_ankle", "l_toe"),
    "r_hip": ("r_knee", "r_ankle"), "r_knee": ("r_knee", "r_ankle"), "r_ankle": ("r_ankle", "r_toe"),
}
# primary child of each joint (the bone its rotation carries)
_PRIMARY = {
    "hips": "spine", "spine": "neck", "neck": "head",
    "l_shoulder": "l_elbow", "l_elbow": "l_wrist", "l_wrist": "l_hand",
    "r_shoulder": "r_elbow", "r_elbow": "r_wrist", "r_wrist": "r_hand",
    "l_hip": "l_knee", "l_knee": "l_ankle", "l_ankle": "l_toe",
    "r_hip": "r_knee", "r_knee": "r_ankle", "r_ankle": "r_toe",
}
# helper joints: name -> (parent slot, the child slot it carries)
_HELPERS = {"l_pelvis": ("hips", "l_hip"), "r_pelvis": ("hips", "r_hip"),
            "l_collar": ("neck", "l_shoulder"), "r_collar": ("neck", "r_shoulder")}
_HELPER_OF = {child: h for h, (_, child) in _HELPERS.items()}
#: sine of the bend angle above which a limb rolls with its bend plane, and below which it takes
#: the minimal swing from its parent (blended smoothly between)
_BEND_SIN = 0.5
_BEND_SIN_LOW = 0.1
_EPS = 1e-9
#: metres below which a reference bone counts as having no length
_MIN_BONE = 1e-6
_ORDERS = ("ZXY", "ZYX", "XYZ", "XZY", "YXZ", "YZX")


def _unit(v):
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, _EPS), n[..., 0]


def reference_bone_lengths(motion: Motion) -> dict:
    """Median length of every bone, in metres, keyed by the child joint's name (root left out)."""
    lengths = np.median(motion.bone_lengths(), axis=0)
    return {n: float(lengths[j]) for j, n in enumerate(motion.joint_names) if motion.parents[j] >= 0}


def _frame(primary, secondary, rest_primary=None, rest_secondary=None):
    """Orthonormal frames (columns e1 = primary, e2 = secondary made orthogonal, e3), (F, 3, 3).

    Where a frame's primary vector has no length (joints on one point) ``rest_primary`` stands in,
    and where the secondary is parallel to it ``rest_secondary`` (or any orthogonal vector), so a
    degenerate frame of the capture gives the rest orientation instead of an invalid rotation.
    """
    primary = np.array(primary, dtype=float)
    secondary = np.array(secondary, dtype=float)
    e1, n1 = _unit(primary)
    bad = n1 <= _EPS
    if np.any(bad):
        e1[bad] = _Y if rest_primary is None else rest_primary
        if rest_secondary is not None:
            secondary[bad] = rest_secondary
    s = secondary - np.sum(secondary * e1, axis=-1, keepdims=True) * e1
    e2, n2 = _unit(s)
    bad = n2 <= 1e-6 * np.maximum(np.linalg.norm(secondary, axis=-1), _EPS)
    if np.any(bad):
        alt = np.cross(e1[bad], _X)
        weak = np.linalg.norm(alt, axis=-1) < 0.5
        alt[weak] = np.cross(e1[bad][weak], _Z)
        e2[bad], _ = _unit(alt)
    e3 = np.cross(e1, e2)
    return np.stack([e1, e2, e3], axis=-1)


def _aim(d0, t0, d, t):
    """World rotations carrying rest direction ``d0`` onto ``d`` with ``t0`` rolled toward ``t``."""
    rest = _frame(np.broadcast_to(d0, d.shape), np.broadcast_to(t0, d.shape))
    return _frame(d, t, d0, t0) @ np.swapaxes(rest, -1, -2)


def _swing(r_parent, d0, d):
    """World rotations ``S @ r_parent`` where S is the smallest rotation taking ``r_parent d0`` to ``d``."""
    a = r_parent @ d0
    b, _ = _unit(d)
    axis = np.cross(a, b)
    s = np.linalg.norm(axis, axis=-1)
    c = np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)
    angle = np.arctan2(s, c)
    # anti-parallel: any axis orthogonal to a will do (not met by walking limbs)
    flip = s < 1e-12
    if np.any(flip):
        alt = np.cross(a[flip], _X)
        bad = np.linalg.norm(alt, axis=-1) < 1e-6
        alt[bad] = np.cross(a[flip][bad], _Y)
        axis[flip] = alt
    axis, _ = _unit(axis)
    return rotvec_matrices(axis * angle[:, None]) @ r_parent


def _roll_into_bend_plane(fallback, d, bone1, bone2, signed=False):
    """Rotations about the bone ``d`` that roll the minimal-swing frame into the limb's bend plane.

    A limb passing close to straight has a bend plane that turns fast, which is why the plane only
    takes over from the swing gradually, from a bend of 6 degrees to one of 30.

    ``fallback`` (F, 3) is where the swing frame puts the rest bend normal; the bend plane's normal
    is ``bone1 x bone2`` (both orthogonal to ``d``). The roll angle from the one to the other is
    taken doubled (a plane's normal has no sign, so ``n`` and ``-n`` give the same doubled angle),
    unwrapped over each run of frames where the limb is bent enough for the plane to be defined,
    re-anchored at the start of each run to within 90 degrees of the swing, halved, and faded to
    zero by the bend (sine below 0.1: pure swing; above 0.5: all bend plane). Every step is
    continuous in time, so the roll cannot flip; a straightening limb unrolls back to the swing.

    With ``signed`` the normal's sign counts (the foot plane: a foot points forward, and a leg
    frame turned to face backward would make the ankle's swing nearly 180 degrees, where it is
    undefined): the angle itself is unwrapped, anchored within 180 degrees, and not halved.

    Returns
    -------
    ndarray, shape (F, 3, 3)
    """
    d_hat, _ = _unit(d)
    u1, _ = _unit(bone1)
    u2, _ = _unit(bone2)
    bend = np.cross(u1, u2)
    # the part of the normal across the bone is what sets the roll (all of it for a limb's own
    # bend plane; most of it for the foot plane seen from the thigh)
    bend = bend - np.sum(bend * d_hat, axis=-1, keepdims=True) * d_hat
    sin = np.linalg.norm(bend, axis=-1)
    n_hat, _ = _unit(bend)
    theta = np.arctan2(np.sum(np.cross(fallback, n_hat) * d_hat, axis=-1), np.sum(fallback * n_hat, axis=-1))
    valid = sin > _BEND_SIN_LOW
    phi = theta if signed else 2.0 * theta
    wrap = lambda x: (x + np.pi) % (2 * np.pi) - np.pi  # noqa: E731 - a one-line helper
    cs = np.concatenate([[0.0], np.cumsum(wrap(np.diff(phi)))])
    frames = np.arange(len(phi))
    starts = valid & ~np.concatenate([[False], valid[:-1]])
    start_of = np.maximum.accumulate(np.where(starts, frames, 0))
    phi_c = wrap(phi[start_of]) + cs - cs[start_of]
    w = np.clip((sin - _BEND_SIN_LOW) / (_BEND_SIN - _BEND_SIN_LOW), 0.0, 1.0)
    w = np.where(valid, w * w * (3 - 2 * w), 0.0)
    return rotvec_matrices(d_hat * (w * (phi_c if signed else phi_c / 2.0))[:, None])


def _check_canonical(motion: Motion):
    names = motion.joint_names
    unknown = [n for n in names if n not in CANONICAL_JOINTS]
    if unknown or names[0] != "hips":
        raise MotionViewerError(
            f"{motion.name}: BVH export needs a motion on the canonical joints (hips first); "
            f"found {', '.join(unknown[:5]) or names[0]!r}: map it with map_to_canonical (convert --canonical)")
    missing = [n for n in CANONICAL_JOINTS if n not in names and n not in OPTIONAL_SLOTS]
    if missing:
        raise MotionViewerError(f"{motion.name}: BVH export needs every canonical joint but the hands and toes; "
                                f"missing {', '.join(missing)}")
    for j, n in enumerate(names):
        cp = CANONICAL_PARENTS[CANONICAL_JOINTS.index(n)]
        want = CANONICAL_JOINTS[cp] if cp >= 0 else None
        got = names[motion.parents[j]] if motion.parents[j] >= 0 else None
        if want != got:
            raise MotionViewerError(f"{motion.name}: joint {n!r} has parent {got!r}, the canonical skeleton says {want!r}")


def _euler_continuous(local, order: str) -> np.ndarray:
    """Euler angles in degrees of rotation matrices ``local`` (F, J, 3, 3), shape (F, J, 3),
    continuous across frames.

    Each rotation has two Tait-Bryan triples, ``(a, b, c)`` and ``(a + 180, 180 - b, c + 180)``;
    per frame the one nearer the previous frame is kept (which removes the jumps near gimbal lock
    that unwrapping alone cannot), then ``np.unwrap`` removes the 360 degree wraps.
    """
    n_frames, n_joints = local.shape[:2]
    e = matrices_euler(order, local.reshape(-1, 3, 3), degrees=True).reshape(n_frames, n_joints, 3)
    alt = np.stack([e[..., 0] + 180.0, 180.0 - e[..., 1], e[..., 2] + 180.0], axis=-1)
    alt = (alt + 180.0) % 360.0 - 180.0

    def dist(x, y):
        return np.abs((x - y + 180.0) % 360.0 - 180.0).sum(axis=-1)

    out = e.copy()
    for f in range(1, n_frames):  # sequential by nature: each choice depends on the last
        use = dist(alt[f], out[f - 1]) < dist(e[f], out[f - 1]) - 1e-9
        out[f, use] = alt[f, use]
    return np.unwrap(out, period=360.0, axis=0)


def motion_to_bvh(motion: Motion, *, reference_lengths: Mapping[str, float] | npt.ArrayLike | None = None,
                  order: str = "ZXY", unit: str = DEFAULT_UNIT, stretch: bool = False,
                  stretch_tolerance: float = 1e-4, up: str = DEFAULT_UP, forward: str = DEFAULT_FORWARD) -> BvhData:
    """A BVH hierarchy on the canonical skeleton that reproduces ``motion``'s joint positions.

    Parameters
    ----------
    motion : Motion
        Joint positions in metres on canonical joints (any subset that keeps every joint's parent;
        absent hands and toes are fine), ``hips`` first.
    reference_lengths : dict of str to float, or ndarray shape (n_joints,), optional
        Bone lengths in metres (keyed by the child joint, or per joint in ``motion`` order); the
        median length of each bone over the frames by default (see :func:`reference_bone_lengths`).
    order : str
        Rotation channel order, ``"ZXY"`` (default, the BVH habit) or ``"ZYX"`` (CMU's); any
        Tait-Bryan order is accepted. Intrinsic, as the reader composes them.
    unit : {"m", "cm", "mm"}
        File unit (metres by default: Blender's importer then shows a 1.7 m figure, not 170 m).
    stretch : bool
        ``False`` (default) writes rotations only, every bone at its reference length: the
        interchange form every reader takes (pybvh refuses position channels below the root, and
        most readers ignore them). The re-import is then
        :func:`~motionviewer.core.preprocess.set_bone_lengths` of the motion (each bone's direction,
        the reference length); :func:`fixed_length_error` says how far that is from the motion.
        ``True`` also gives the joints whose bone length strays more than ``stretch_tolerance``
        from the reference ``Xposition Yposition Zposition`` channels holding the bone's length
        per frame along its rest direction, so a re-import gives the motion's own joint positions
        (real capture mapped onto the canonical slots drifts by up to a few millimetres).
    stretch_tolerance : float
        Metres of length drift below which a bone gets no position channels.
    up, forward : str
        The file's axes (see :func:`motionviewer.core.io.axes.axes_matrix`); Y up, facing +Z by
        default, which is what BVH readers expect.

    Returns
    -------
    BvhData
        Joints: the motion's canonical joints plus the zero-length helpers ``l_pelvis``,
        ``r_pelvis``, ``l_collar``, ``r_collar`` (see the module notes); the root carries
        ``Xposition Yposition Zposition`` and every joint three rotation channels.

    Raises
    ------
    MotionViewerError
        If the motion is not on the canonical joints.
    ParameterError
        For an unknown ``order``, ``unit`` or axis, or a non-positive reference length.
    """
    order = str(order).upper()
    if order not in _ORDERS:
        raise ParameterError(f"order must be one of {', '.join(_ORDERS)}, got {order!r}")
    scale = check_unit(unit)
    axes = axes_matrix(up, forward)
    _check_canonical(motion)
    ref = _reference(motion, reference_lengths)
    world = world_rotations(motion, ref)
    names, parents, offsets = _hierarchy(motion, ref)
    channels, cols = _channels(motion, world, names, parents, ref, order, stretch, stretch_tolerance, axes)
    end_sites = _end_sites(names, parents, offsets)
    log.debug("BVH export of %s: %d joints (%d helpers), %d frames, order %s, unit %s",
              motion.name, len(names), len(names) - motion.n_joints, motion.n_frames, order, unit)
    offsets = offsets @ axes.T * scale
    end_sites = [(k, tip @ axes.T * scale) for k, tip in end_sites]
    motion_cols = np.concatenate(cols, axis=1)
    pos_cols = np.array([c.endswith("position") for ch in channels for c in ch])
    motion_cols[:, pos_cols] *= scale
    return BvhData(names, parents, offsets, channels, end_sites, 1.0 / motion.fps, motion_cols)


def _reference(motion: Motion, reference_lengths) -> dict:
    """Reference bone lengths keyed by joint name (metres), validated."""
    names = motion.joint_names
    if reference_lengths is None:
        ref = reference_bone_lengths(motion)
    elif isinstance(reference_lengths, dict):
        ref = {n: float(reference_lengths[n]) for n in names[1:] if n in reference_lengths}
        missing = [n for n in names[1:] if n not in ref]
        if missing:
            raise ParameterError(f"reference_lengths has no length for {', '.join(missing)}")
    else:
        arr = np.asarray(reference_lengths, dtype=float)
        if arr.shape != (len(names),):
            raise ParameterError(f"reference_lengths must have shape ({len(names)},), got {arr.shape}")
        ref = {n: float(arr[j]) for j, n in enumerate(names) if j > 0}
    bad = [n for n, v in ref.items() if not np.isfinite(v) or v < 0]
    if bad:
        raise ParameterError(f"reference bone lengths must be finite and not negative; not so for {', '.join(bad)}")
    return ref


def world_rotations(motion: Motion, ref: dict) -> dict:
    """World rotation of every canonical joint and helper, per frame, aiming its rest bone.

    Parameters
    ----------
    motion : Motion
        Canonical joints (checked by :func:`motion_to_bvh`).
    ref : dict of str to float
        Reference bone lengths in metres, keyed by joint.

    Returns
    -------
    dict of str to ndarray, shape (n_frames, 3, 3)
        Keyed by joint and helper name (see the module notes for how each is chosen).
    """
    names = motion.joint_names
    idx = {n: j for j, n in enumerate(names)}
    pos = motion.positions

    def vec(a, b):  # world vector from joint a to joint b, (F, 3)
        return pos[:, idx[b]] - pos[:, idx[a]]

    world: dict[str, np.ndarray] = {}  # joint: rotation to world, (F, 3, 3)
    # hips: carry the spine, roll with the hip line
    hip_line = vec("r_hip", "l_hip")
    shoulder_line = vec("r_shoulder", "l_shoulder")
    for j, twist, parent_rot in (("hips", hip_line, None), ("spine", shoulder_line, "hips"), ("neck", shoulder_line, "spine")):
        t = _target(_PRIMARY[j], ref, idx)
        if t is None:  # spine, neck and head all on one point: keep the parent's frame
            world[j] = world[parent_rot] if parent_rot else _aim(_Y, _X, np.broadcast_to(_Y, hip_line.shape), hip_line)
        else:
            world[j] = _aim(_Y, _X, vec(j, t), twist)
    for h, (parent, child) in _HELPERS.items():
        world[h] = _swing(world[parent], REST_DIRECTIONS[child], vec(parent, child))
    for side in "lr":
        for chain in (("shoulder", "elbow", "wrist", "hand"), ("hip", "knee", "ankle", "toe")):
            for part in chain:
                j = f"{side}_{part}"
                if j not in idx:
                    break
                world[j] = _limb_rotation(motion, world, j, ref, vec)
    world["head"] = world["neck"]
    return world


def _target(child, ref, idx):
    """The joint a rotation aims at: ``child``, or past it while its bone has no length (the
    CMU Neck sits on Spine1), so that a zero-length bone cannot leave the rotation undefined."""
    while child is not None and child in idx and ref[child] < _MIN_BONE:
        child = _PRIMARY.get(child)
    return child if child in idx else None


def _limb_rotation(motion: Motion, world: dict, j: str, ref: dict, vec) -> np.ndarray:
    """World rotation (F, 3, 3) of limb joint ``j``: the swing onto its bone, rolled into the
    limb's bend plane (or, for the ankle, the foot plane) where that plane is defined."""
    names = motion.joint_names
    idx = {n: k for k, n in enumerate(names)}
    side, part = j[0], j[2:]
    parent_rot = world[_HELPER_OF.get(j, names[motion.parents[idx[j]]])]
    child = _target(_PRIMARY.get(j), ref, idx)
    if child is None:
        return parent_rot  # a leaf: no bone below to aim
    d0 = REST_DIRECTIONS[child]
    d = vec(j, child)
    if part == "ankle" and child.endswith("toe") and ref[j] >= _MIN_BONE:
        # the foot and the shin are never parallel, so the foot plane fixes the ankle's
        # roll outright, whatever the leg above does
        return _aim(d0, -_X, d, np.cross(vec(f"{side}_knee", j), d))
    base = _swing(parent_rot, d0, d)
    a, b = _BEND_NEXT.get(j, (None, None))
    n0 = _REST_BEND_NORMAL[j]
    if part in ("hip", "knee") and all(ref.get(f"{side}_{q}", 0.0) >= _MIN_BONE for q in ("ankle", "toe")):
        # a straight leg has no bend plane; the foot still says which way the leg faces
        # (foot x shin is the rest bend normal n0, +X, in the T-pose)
        base = _roll_into_bend_plane(base @ n0, d, vec(f"{side}_ankle", f"{side}_toe"),
                                     vec(f"{side}_knee", f"{side}_ankle"), signed=True) @ base
    if b not in idx or ref[a] < _MIN_BONE or ref[b] < _MIN_BONE:
        return base
    return _roll_into_bend_plane(base @ n0, d, vec(names[motion.parents[idx[a]]], a), vec(a, b)) @ base


def _hierarchy(motion: Motion, ref: dict):
    """Joint names, parent indices and rest offsets (metres, Y up) in depth-first file order:
    canonical joints, each side bone's helper just before it."""
    names = motion.joint_names
    bvh_names, bvh_parents, offsets = [], [], []
    children: dict[str, list[str]] = {n: [] for n in names}
    for j, n in enumerate(names):
        if motion.parents[j] >= 0:
            children[names[motion.parents[j]]].append(n)
    stack = [("hips", -1)]
    while stack:
        n, parent = stack.pop()
        if n in _HELPER_OF:
            bvh_names.append(_HELPER_OF[n])
            bvh_parents.append(parent)
            offsets.append(np.zeros(3))
            parent = len(bvh_names) - 1
        bvh_names.append(n)
        bvh_parents.append(parent)
        offsets.append(np.zeros(3) if parent < 0 else REST_DIRECTIONS[n] * ref[n])
        me = len(bvh_names) - 1
        for c in reversed(children[n]):
            stack.append((c, me))
    # root OFFSET: the rest pose stands on the ground (only readers' rest display uses it)
    offsets[0] = np.array([0.0, sum(ref.get(n, 0.0) for n in ("l_knee", "l_ankle")), 0.0])
    return bvh_names, bvh_parents, np.array(offsets, dtype=float)


def _channels(motion, world, bvh_names, bvh_parents, ref, order, stretch, tolerance, axes):
    """Channel names per joint and the motion columns (metres, degrees), the file's axes applied.

    Turning the whole figure by ``axes`` (R) conjugates each local rotation (R L R^T) and turns
    the root position and every offset: a child then lands at R times where it was.
    """
    idx = {n: j for j, n in enumerate(motion.joint_names)}
    rot_chans = tuple(f"{a}rotation" for a in order)
    pos_chans = ("Xposition", "Yposition", "Zposition")
    actual = motion.bone_lengths()
    local = np.stack([world[n] if p < 0 else np.swapaxes(world[bvh_names[p]], -1, -2) @ world[n]
                      for n, p in zip(bvh_names, bvh_parents)], axis=1)
    local = axes @ local @ axes.T
    eulers = _euler_continuous(local, order)
    channels, cols, stretched = [], [], []
    for k, n in enumerate(bvh_names):
        if bvh_parents[k] < 0:
            channels.append(pos_chans + rot_chans)
            cols.append(motion.positions[:, idx["hips"]] @ axes.T)
        elif stretch and n in idx and np.abs(actual[:, idx[n]] - ref[n]).max() > tolerance:
            # the parent's rotation carries the rest direction onto the bone, so the bone's
            # length per frame along that rest direction puts the joint where it was
            stretched.append(n)
            channels.append(pos_chans + rot_chans)
            cols.append(actual[:, idx[n], None] * (axes @ REST_DIRECTIONS[n]))
        else:
            channels.append(rot_chans)
        cols.append(eulers[:, k])
    if stretched:
        log.info("%s: bone length drifts more than %.2g mm at %s: written as position channels",
                 motion.name, tolerance * 1000, ", ".join(stretched))
    return channels, cols


def bvh_joint_counts(motion: Motion) -> tuple[int, int]:
    """The joints and End Sites :func:`motion_to_bvh` writes for ``motion`` (what ``info`` counts).

    Parameters
    ----------
    motion : Motion
        On the canonical skeleton.

    Returns
    -------
    n_joints : int
        The canonical joints plus the zero-length helpers (see the module notes).
    n_end_sites : int
        The End Sites with a tip (head, hands, toes); a wrist or ankle that is a leaf only because
        its hand or toe is absent gets a zero End Site, which readers (and ``info``) take as none.
    """
    names, parents, offsets = _hierarchy(motion, {n: 1.0 for n in motion.joint_names})
    return len(names), sum(1 for _, tip in _end_sites(names, parents, offsets) if np.any(tip))


def _end_sites(bvh_names, bvh_parents, offsets) -> list:
    """(joint index, tip offset) for every leaf.

    A canonical leaf gets a short tip along its bone (readers draw it); a joint that is a leaf
    only because its hand/toe is absent gets a zero End Site, which re-imports as no joint, so the
    re-import has the same slots.
    """
    out = []
    for k, n in enumerate(bvh_names):
        if k in bvh_parents:
            continue
        tip = offsets[k] * 0.5 if n in ("head", "l_hand", "r_hand", "l_toe", "r_toe") else np.zeros(3)
        out.append((k, tip))
    return out


def lengths_array(motion: Motion, reference_lengths: Mapping[str, float] | npt.ArrayLike | None = None) -> np.ndarray:
    """Reference bone lengths as an array in ``motion``'s joint order, shape (n_joints,) (0 for the root)."""
    ref = reference_bone_lengths(motion) if reference_lengths is None else reference_lengths
    if isinstance(ref, dict):
        return np.array([0.0] + [ref[n] for n in motion.joint_names[1:]])
    return np.asarray(ref, dtype=float)


def fixed_length(motion: Motion, reference_lengths: Mapping[str, float] | npt.ArrayLike | None = None) -> np.ndarray:
    """What a rotations-only export stores: ``motion``'s bone directions at the reference lengths.

    Returns
    -------
    ndarray, shape (n_frames, n_joints, 3)
        :func:`~motionviewer.core.preprocess.set_bone_lengths` of the positions, a bone without
        length in a frame pointed along its rest direction (as the hierarchy poses it).
    """
    rest = np.array([REST_DIRECTIONS.get(n, _Y) for n in motion.joint_names])
    return set_bone_lengths(motion.positions, motion.parents, lengths_array(motion, reference_lengths), rest)


def fixed_length_error(motion: Motion,
                       reference_lengths: Mapping[str, float] | npt.ArrayLike | None = None) -> dict[str, Any]:
    """The position error a rotations-only BVH costs, in millimetres.

    Returns
    -------
    dict
        ``max_mm``, ``rms_mm``: joint distance between ``motion`` and :func:`fixed_length` of it
        (0 for a synthesised result, whose bone lengths are restored; a few millimetres for real
        capture mapped onto the canonical slots); ``joint``: where the largest is.
    """
    d = np.linalg.norm(fixed_length(motion, reference_lengths) - motion.positions, axis=-1) * 1000
    j = int(np.unravel_index(np.argmax(d), d.shape)[1]) if d.size else 0
    return {"max_mm": float(d.max()), "rms_mm": float(np.sqrt((d ** 2).mean())), "joint": motion.joint_names[j]}


def export_error(motion: Motion, reimported: Motion) -> dict:
    """How far a re-imported export is from ``motion``, in millimetres.

    Parameters
    ----------
    motion : Motion
        What was exported (canonical joints).
    reimported : Motion
        The file read back and mapped with :func:`~motionviewer.core.skeleton.map_to_canonical`.

    Returns
    -------
    dict
        ``max_mm``/``rms_mm``: joint distance to ``motion`` as given (what ``stretch=True``
        reproduces); ``max_fixed_mm``: to :func:`fixed_length` of it (what the default
        ``stretch=False`` reproduces); ``bone_drift_mm``: the largest distance of a bone's length
        from its reference length in ``motion`` (the difference between the two).
    """
    lengths = lengths_array(motion)
    fixed = fixed_length(motion)
    sub = reimported.subset(motion.joint_names).positions
    raw = np.linalg.norm(sub - motion.positions, axis=-1) * 1000
    d_fixed = np.linalg.norm(sub - fixed, axis=-1) * 1000
    drift = np.abs(bone_lengths(motion.positions, motion.parents)[:, 1:] - lengths[1:]) * 1000
    return {"max_mm": float(raw.max()), "rms_mm": float(np.sqrt((raw ** 2).mean())),
            "max_fixed_mm": float(d_fixed.max()), "bone_drift_mm": float(drift.max())}


def transform_bvh(bvh: BvhData, factor: float = 1.0, axes: npt.ArrayLike | None = None) -> BvhData:
    """A BVH file's hierarchy scaled by ``factor`` and turned by ``axes``, joints and channels kept.

    Parameters
    ----------
    bvh : BvhData
    factor : float
        New file units per old one (e.g. 100 from metres to centimetres).
    axes : ndarray, shape (3, 3), optional
        Rotation R of the whole figure (see :func:`motionviewer.core.io.axes.axes_matrix`): offsets
        and position channels are turned by R, each joint's rotation conjugated (R L R^T).

    Returns
    -------
    BvhData
        With the same joints, channel lists and frame time; rotation values are recomputed only
        when ``axes`` is not the identity.

    Raises
    ------
    MotionViewerError
        When ``axes`` turns a joint that has only some of the three position channels.
    """
    R = np.eye(3) if axes is None else np.asarray(axes, dtype=float)
    turn = not np.allclose(R, np.eye(3))
    motion = np.array(bvh.motion, dtype=float, copy=True)
    starts = bvh.channel_slices()
    for j, chans in enumerate(bvh.channels):
        s = starts[j]
        pos = [(s + c, "xyz".index(n[0].lower())) for c, n in enumerate(chans) if n.lower().endswith("position")]
        rot = [(s + c, n[0].upper()) for c, n in enumerate(chans) if n.lower().endswith("rotation")]
        if pos:
            if turn and len(pos) != 3:
                raise MotionViewerError(f"{bvh.names[j]}: cannot turn a joint with {len(pos)} position channels")
            if turn:
                cols = [c for c, _ in sorted(pos, key=lambda t: t[1])]
                motion[:, cols] = motion[:, cols] @ R.T
            motion[:, [c for c, _ in pos]] *= factor
        if rot and turn:
            order = "".join(a for _, a in rot)
            cols = [c for c, _ in rot]
            local = euler_matrices(order, motion[:, cols], degrees=True)
            motion[:, cols] = _euler_continuous((R @ local @ R.T)[:, None], order)[:, 0]
    offsets = np.asarray(bvh.offsets, dtype=float) @ R.T * factor
    end_sites = [(p, np.asarray(off, dtype=float) @ R.T * factor) for p, off in bvh.end_sites]
    return BvhData(list(bvh.names), list(bvh.parents), offsets, list(bvh.channels), end_sites, bvh.frame_time, motion)
