"""The :class:`Motion` value: joint positions over time on a named joint tree."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from motionviewer.core.errors import MotionViewerError

__all__ = ["Motion", "bone_lengths"]


@dataclass(frozen=True, eq=False)
class Motion:
    """Joint positions of one clip.

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_joints, 3)
        World positions in metres, Y up.
    fps : float
        Frames per second.
    joint_names : tuple of str, length n_joints
    parents : tuple of int, length n_joints
        Index of each joint's parent, ``-1`` for the root. Parents come before children.
    name : str
        Display name (file stem or demo name).
    source : str or None
        Where the clip came from (a path or a ``demo:``/dataset name).
    meta : dict
        Free-form facts about the source (format, original joint count, mapping ...).
    """

    positions: np.ndarray
    fps: float
    joint_names: tuple
    parents: tuple
    name: str = "motion"
    source: str | None = None
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        pos = np.asarray(self.positions, dtype=np.float64)
        if pos.ndim != 3 or pos.shape[2] != 3:
            raise MotionViewerError(f"positions must have shape (n_frames, n_joints, 3), got {pos.shape}")
        n_joints = pos.shape[1]
        names = tuple(str(n) for n in self.joint_names)
        parents = tuple(int(p) for p in self.parents)
        if len(names) != n_joints or len(parents) != n_joints:
            raise MotionViewerError(
                f"{len(names)} names and {len(parents)} parents for {n_joints} joints"
            )
        for j, p in enumerate(parents):
            if not (-1 <= p < j) or (p == -1 and j != 0):
                raise MotionViewerError(f"joint {names[j]!r} has parent index {p}: parents must come first")
        if not np.isfinite(self.fps) or self.fps <= 0:
            raise MotionViewerError(f"fps must be positive, got {self.fps}")
        if not np.all(np.isfinite(pos)):
            raise MotionViewerError(f"{self.name}: positions contain NaN or infinite values")
        pos.setflags(write=False)
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "joint_names", names)
        object.__setattr__(self, "parents", parents)
        object.__setattr__(self, "fps", float(self.fps))

    @property
    def n_frames(self) -> int:
        return self.positions.shape[0]

    @property
    def n_joints(self) -> int:
        return self.positions.shape[1]

    @property
    def duration(self) -> float:
        """Seconds from the first frame to the last."""
        return (self.n_frames - 1) / self.fps

    def index(self, name: str) -> int:
        """Index of joint ``name``."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise MotionViewerError(f"{self.name} has no joint {name!r}") from None

    def bone_lengths(self) -> np.ndarray:
        """Per-frame bone lengths, shape (n_frames, n_joints); 0 for the root."""
        return bone_lengths(self.positions, self.parents)

    def with_positions(self, positions: npt.NDArray[np.float64], **changes: Any) -> "Motion":
        """A copy with new positions (and any other fields changed)."""
        return replace(self, positions=positions, **changes)

    def subset(self, names: Iterable[str]) -> "Motion":
        """The motion restricted to ``names`` (each joint's parent must be kept too)."""
        idx = [self.index(n) for n in names]
        where = {j: k for k, j in enumerate(idx)}
        parents = []
        for j in idx:
            p = self.parents[j]
            if p != -1 and p not in where:
                raise MotionViewerError(f"cannot keep {self.joint_names[j]!r} without its parent")
            parents.append(-1 if p == -1 else where[p])
        return replace(self, positions=self.positions[:, idx], joint_names=tuple(names), parents=tuple(parents))


def bone_lengths(positions: npt.NDArray[np.float64], parents: Sequence[int]) -> np.ndarray:
    """Bone lengths per frame.

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_joints, 3)
    parents : sequence of int, length n_joints

    Returns
    -------
    ndarray, shape (n_frames, n_joints)
        Distance of each joint to its parent; 0 for the root.
    """
    par = np.asarray(parents)
    par = np.where(par < 0, np.arange(len(par)), par)
    return np.linalg.norm(positions - positions[:, par], axis=-1)
