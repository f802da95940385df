"""The canonical 20-joint skeleton and the mapping of any source skeleton onto it.

The canonical layout is the Kinect-style one of the paper: hips (root), spine, neck (shoulder
centre), head; left/right shoulder, elbow, wrist, hand; left/right hip, knee, ankle, toe.

Mapping picks, for each canonical slot, the first source joint whose normalised name (lower case,
letters and digits only, any ``prefix:`` such as ``mixamorig:`` dropped) is in the slot's list of
candidates, never using one source joint twice. The lists cover the CMU, Bandai-Namco,
MotionBuilder (``LeftUpLeg/LeftLeg``), ``LeftHip/LeftKnee/LeftAnkle`` and Mixamo schemes, and CMU's
ASF bone names. A candidate that sits on the joint chosen for the slot's parent (within 1 cm: a
zero-length bone, such as the CMU conversions' ``Neck`` on ``Spine1``) is passed over for a later
one when there is one. A hand
or toe slot with no joint of its own falls back to the End Site of the wrist or ankle; an End Site
with a zero offset (the Bandai-Namco hands) does not count, and the slot is then *absent*: a clip
may lack the four leaf slots (hands, toes) and is compared with others on the slots both have.
A user mapping file (TOML, ``[joints]`` table of ``slot = "source joint"``, ``""`` for absent)
overrides the built-in candidates.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping as Mapping_  # the name Mapping is this module's dataclass
from dataclasses import dataclass
from typing import Any

import numpy as np

from motionviewer.core.errors import MappingError, MotionFormatError, MotionViewerError
from motionviewer.core.motion import Motion

__all__ = [
    "CANONICAL_JOINTS", "CANONICAL_PARENTS", "OPTIONAL_SLOTS", "Mapping",
    "map_to_canonical", "find_mapping", "check_user_mapping", "load_mapping_file", "side_of", "normalise_name",
]

CANONICAL_JOINTS = (
    "hips", "spine", "neck", "head",
    "l_shoulder", "l_elbow", "l_wrist", "l_hand",
    "r_shoulder", "r_elbow", "r_wrist", "r_hand",
    "l_hip", "l_knee", "l_ankle", "l_toe",
    "r_hip", "r_knee", "r_ankle", "r_toe",
)
_PARENT_NAMES = {
    "hips": None, "spine": "hips", "neck": "spine", "head": "neck",
    "l_shoulder": "neck", "l_elbow": "l_shoulder", "l_wrist": "l_elbow", "l_hand": "l_wrist",
    "r_shoulder": "neck", "r_elbow": "r_shoulder", "r_wrist": "r_elbow", "r_hand": "r_wrist",
    "l_hip": "hips", "l_knee": "l_hip", "l_ankle": "l_knee", "l_toe": "l_ankle",
    "r_hip": "hips", "r_knee": "r_hip", "r_ankle": "r_knee", "r_toe": "r_ankle",
}
CANONICAL_PARENTS = tuple(-1 if _PARENT_NAMES[n] is None else CANONICAL_JOINTS.index(_PARENT_NAMES[n])
                          for n in CANONICAL_JOINTS)
#: leaf slots a skeleton may lack; every other slot is required
OPTIONAL_SLOTS = ("l_hand", "r_hand", "l_toe", "r_toe")

# Candidates per slot; {L}/{l} expand to left/l and right/r. Order matters: the first match wins,
# e.g. MotionBuilder's LeftArm (the shoulder joint) before LeftShoulder (its clavicle there, but
# the shoulder joint in the LeftHip/LeftKnee scheme, which has no LeftArm).
_TEMPLATES = {
    "hips": ["hips", "hip", "pelvis", "root"],
    "spine": ["spine1", "chest", "spine", "thorax", "spine2", "torso", "upperback", "back"],
    "neck": ["neck", "lowerneck", "neck1", "neckbase", "shouldercenter"],
    "head": ["head", "headtop"],
    "shoulder": ["{L}arm", "upperarm{l}", "{L}upperarm", "{l}upperarm", "{L}shoulder", "{l}shoulder", "shoulder{l}", "{l}humerus", "{l}arm"],
    "elbow": ["{L}forearm", "lowerarm{l}", "{L}lowerarm", "{l}lowerarm", "{L}elbow", "{l}elbow", "elbow{l}", "{l}forearm", "{l}radius"],
    "wrist": ["{L}wrist", "{l}wrist", "wrist{l}", "{L}hand", "hand{l}", "{l}hand"],
    "hand": ["{L}handmiddle1", "{L}handindex1", "{L}fingerbase", "{l}fingers", "{L}handend", "{L}fingers", "{l}handindex1", "finger{l}"],
    "hip": ["{L}upleg", "upperleg{l}", "{L}upperleg", "{l}upperleg", "{L}thigh", "{l}thigh", "{L}hip", "{l}hip", "hip{l}", "{l}femur"],
    "knee": ["{L}leg", "lowerleg{l}", "{L}lowerleg", "{l}lowerleg", "{L}knee", "{l}knee", "knee{l}", "{L}shin", "{l}shin", "{l}tibia"],
    "ankle": ["{L}foot", "foot{l}", "{L}ankle", "{l}ankle", "ankle{l}", "{l}foot"],
    "toe": ["{L}toebase", "toes{l}", "toe{l}", "{L}toe", "{L}toes", "{l}toes", "{l}toe", "{L}toeend"],
}


def normalise_name(name: str) -> str:
    """Lower case, letters and digits only, after dropping any ``prefix:`` (Mixamo's ``mixamorig:``)."""
    name = name.rsplit(":", 1)[-1]
    return re.sub(r"[^a-z0-9]", "", name.lower())


def _candidates():
    out = {}
    for slot in ("hips", "spine", "neck", "head"):
        out[slot] = _TEMPLATES[slot]
    for side, full in (("l", "left"), ("r", "right")):
        for part in ("shoulder", "elbow", "wrist", "hand", "hip", "knee", "ankle", "toe"):
            out[f"{side}_{part}"] = [t.replace("{L}", full).replace("{l}", side) for t in _TEMPLATES[part]]
    return out


_CANDIDATES = _candidates()


def side_of(name: str) -> str:
    """``"left"``, ``"right"`` or ``"centre"`` for a canonical joint name (used to colour sides)."""
    if name.startswith("l_"):
        return "left"
    if name.startswith("r_"):
        return "right"
    return "centre"


@dataclass(frozen=True)
class Mapping:
    """Which source joint fills each canonical slot.

    Attributes
    ----------
    slots : dict of str to (str or None)
        Canonical slot -> source joint name (``None`` where the slot is absent).
    scheme : str
        ``"built-in"`` or the user mapping file's path.
    """

    slots: dict[str, str | None]
    scheme: str = "built-in"

    @property
    def present(self) -> tuple[str, ...]:
        """Canonical slots filled, in canonical order."""
        return tuple(s for s in CANONICAL_JOINTS if self.slots.get(s))

    @property
    def absent(self) -> tuple[str, ...]:
        return tuple(s for s in CANONICAL_JOINTS if not self.slots.get(s))

    def as_dict(self) -> dict[str, Any]:
        return {"scheme": self.scheme, "slots": dict(self.slots), "present": list(self.present), "absent": list(self.absent)}


def load_mapping_file(path: str | os.PathLike[str]) -> dict[str, str]:
    """Read a user mapping file.

    The file is TOML with a ``[joints]`` table: ``l_knee = "LKnee"``; ``l_hand = ""`` marks a slot
    absent. Unknown slot names are an error.

    Returns
    -------
    dict of str to str
    """
    from motionviewer.core.io.files import load_toml_file

    try:
        data = load_toml_file(path, "mapping (TOML)", limit=2**20)
    except MotionFormatError as exc:
        raise MappingError(f"cannot read mapping file {exc}") from None
    table = data.get("joints")
    if not isinstance(table, dict):
        raise MappingError(f"{path}: needs a [joints] table of slot = \"source joint\"")
    bad = [k for k in table if k not in CANONICAL_JOINTS]
    if bad:
        raise MappingError(f"{path}: unknown slots {', '.join(bad)}; slots are {', '.join(CANONICAL_JOINTS)}")
    for k, v in table.items():
        if not isinstance(v, str):
            raise MappingError(f"{path}: slot {k} must name a joint as a string, got {v!r}")
    return dict(table)


def find_mapping(motion: Motion, user: Mapping_[str, str] | None = None, scheme: str = "built-in") -> Mapping:
    """Decide which joint of ``motion`` fills each canonical slot.

    Parameters
    ----------
    motion : Motion
        A clip as read from its file; End Sites appear as joints listed in
        ``motion.meta["end_sites"]`` (those with a zero offset are left out by the readers).
    user : dict of str to str, optional
        User overrides (see :func:`load_mapping_file`).

    Raises
    ------
    MappingError
        Naming every required slot that could not be filled.
    """
    names = motion.joint_names
    end_sites = set(motion.meta.get("end_sites", ()))
    by_norm: dict[str, int] = {}
    for j, n in enumerate(names):
        if n in end_sites:
            continue
        by_norm.setdefault(normalise_name(n), j)
    user = user or {}
    used: set[int] = set()
    slots: dict[str, str | None] = {}
    for slot in CANONICAL_JOINTS:
        if slot in user:
            src = user[slot]
            if src == "":
                slots[slot] = None
                continue
            if src not in names:
                raise MappingError(f"mapping file names {src!r} for {slot}, but the skeleton has no such joint", [slot])
            slots[slot] = src
            used.add(names.index(src))
            continue
        hit: int | None = None
        # a skeleton already named in canonical slots (the built-in walks, our own exports)
        exact = names.index(slot) if slot in names and slot not in end_sites else None
        if exact is not None and exact not in used:
            hit = exact
        parent_slot = _PARENT_NAMES[slot]
        parent_j = names.index(slots[parent_slot]) if parent_slot and slots.get(parent_slot) else None
        fallback = None
        for cand in ([] if hit is not None else _CANDIDATES[slot]):
            jc = by_norm.get(cand)
            if jc is None or jc in used:
                continue
            j = jc
            if parent_j is not None and _coincide(motion.positions, j, parent_j):
                # e.g. the CMU conversions' Neck sits exactly on Spine1: a zero-length bone has no
                # direction to keep, so prefer a later candidate (Neck1) that is a real bone away
                fallback = j if fallback is None else fallback
                continue
            hit = j
            break
        if hit is None:
            hit = fallback
        if hit is None and slot in OPTIONAL_SLOTS:
            # fall back to the wrist's/ankle's own End Site
            base = slots.get(slot[:2] + ("wrist" if slot.endswith("hand") else "ankle"))
            if base:
                b = names.index(base)
                for j, n in enumerate(names):
                    if n in end_sites and motion.parents[j] == b:
                        hit = j
                        break
        if hit is not None:
            used.add(hit)
            slots[slot] = names[hit]
        else:
            slots[slot] = None
    missing = [s for s in CANONICAL_JOINTS if slots[s] is None and s not in OPTIONAL_SLOTS]
    if missing:
        raise MappingError(
            f"{motion.name}: cannot place the canonical joints {', '.join(missing)} on this skeleton "
            f"(its joints: {', '.join(n for n in names if n not in end_sites)}); give a mapping file "
            f"with a [joints] table for them", missing)
    if user:
        check_user_mapping(motion, slots)
    return Mapping(slots, scheme)


def check_user_mapping(motion: Motion, slots: Mapping_[str, str | None]) -> list[str]:
    """What looks wrong in a mapping that a user's file shaped.

    One source joint in two slots is refused; a leg whose hip, knee and ankle are not one above
    the other (median heights over the clip, Y up) is logged as a warning, since a clip may lie
    down or stand on its hands.

    Parameters
    ----------
    motion : Motion
    slots : dict of str to str or None
        Canonical slot -> source joint.

    Returns
    -------
    list of str
        The warnings logged.

    Raises
    ------
    MappingError
        When one source joint fills two slots.
    """
    import logging

    by_source: dict[str, list[str]] = {}
    for slot, src in slots.items():
        if src:
            by_source.setdefault(src, []).append(slot)
    twice = {src: ss for src, ss in by_source.items() if len(ss) > 1}
    if twice:
        src, ss = next(iter(twice.items()))
        raise MappingError(f"{motion.name}: the mapping puts joint {src!r} in {' and '.join(ss)}; "
                           "each joint can fill one slot", ss)
    idx = {n: j for j, n in enumerate(motion.joint_names)}
    height = np.median(motion.positions[:, :, 1], axis=0)
    warnings = []
    for side in ("l", "r"):
        chain = [f"{side}_hip", f"{side}_knee", f"{side}_ankle"]
        if not all(slots.get(c) in idx for c in chain):
            continue
        h = [height[idx[slots[c]]] for c in chain]
        for upper, lower, hu, hl in zip(chain, chain[1:], h, h[1:]):
            if hl >= hu:
                warnings.append(f"{lower} ({slots[lower]!r}) is not below {upper} ({slots[upper]!r}) in the clip "
                                f"({hl:.3f} m against {hu:.3f} m): are they swapped?")
    for w in warnings:
        logging.getLogger(__name__).warning("%s: mapping: %s", motion.name, w)
    return warnings


def _coincide(positions, i, j, tol=0.01) -> bool:
    """True when joints ``i`` and ``j`` are within ``tol`` metres of each other (median over frames)."""
    sample = positions[:: max(1, positions.shape[0] // 20)]
    return bool(np.median(np.linalg.norm(sample[:, i] - sample[:, j], axis=-1)) < tol)


def map_to_canonical(motion: Motion, mapping: Mapping | None = None,
                     user: Mapping_[str, str] | None = None) -> Motion:
    """The clip on the canonical joints it has, in canonical order, Y up.

    Parameters
    ----------
    motion : Motion
        Source clip (any joint layout).
    mapping : Mapping, optional
        Found with :func:`find_mapping` when not given.
    user : dict, optional
        User overrides for :func:`find_mapping`.

    Returns
    -------
    Motion
        ``joint_names`` are canonical slot names (absent leaf slots left out); ``meta["mapping"]``
        holds the mapping; if the clip is Z-up it is turned to Y-up (``meta["up_axis"]``).
    """
    if mapping is None:
        mapping = find_mapping(motion, user)
    present = mapping.present
    idx = [motion.index(mapping.slots[s] or "") for s in present]  # present slots are filled
    pos = motion.positions[:, idx].copy()
    parents = []
    for s in present:
        p = _PARENT_NAMES[s]
        parents.append(-1 if p is None else present.index(p))
    up = _guess_up_axis(pos, present)
    if up == 2:  # Z up -> Y up: (x, y, z) -> (x, z, -y)
        pos = np.stack([pos[..., 0], pos[..., 2], -pos[..., 1]], axis=-1)
    elif up != 1:
        raise MotionViewerError(f"{motion.name}: the skeleton's up axis is X; only Y-up and Z-up files are supported")
    meta = dict(motion.meta)
    meta["mapping"] = mapping.as_dict()
    meta["up_axis"] = "YZ"[up - 1] if up in (1, 2) else "X"
    meta["source_joints"] = motion.n_joints
    return Motion(pos, motion.fps, present, tuple(parents), motion.name, motion.source, meta)


def _guess_up_axis(pos, present):
    """Axis along which the head sits above the ankles, on average over frames."""
    h = present.index("head")
    feet = [present.index(s) for s in ("l_ankle", "r_ankle")]
    d = (pos[:, h] - pos[:, feet].mean(axis=1)).mean(axis=0)
    axis = int(np.argmax(np.abs(d)))
    return axis if d[axis] > 0 else -1
