"""Joint positions out: npz and CSV.

npz arrays: ``positions`` (n_frames, n_joints, 3) metres, ``fps`` (scalar), ``joint_names``
(n_joints,) str, ``parents`` (n_joints,) int. CSV: one row a frame, a ``frame`` and ``time``
column, then ``<joint>_x, <joint>_y, <joint>_z`` per joint in metres; a ``# fps=..`` comment first.
"""

from __future__ import annotations

import io

import numpy as np

from motionviewer.core.errors import MotionFormatError
from motionviewer.core.io.atomic import atomic_path, atomic_write_text
from motionviewer.core.motion import Motion

__all__ = ["write_npz", "write_csv", "read_npz", "format_csv"]


def write_npz(motion: Motion, path, **extra) -> None:
    """Write ``motion`` as npz (atomically); ``extra`` arrays are stored beside the standard ones."""
    with atomic_path(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(
                fh, positions=motion.positions, fps=np.float64(motion.fps),
                joint_names=np.array(motion.joint_names), parents=np.array(motion.parents, dtype=np.int64),
                **extra)


def read_npz(path, name=None) -> Motion:
    """Read an npz written by :func:`write_npz`."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return Motion(data["positions"], float(data["fps"]), tuple(str(n) for n in data["joint_names"]),
                          tuple(int(p) for p in data["parents"]), name or str(path), str(path), {"format": "npz"})
    except (OSError, KeyError, ValueError) as exc:
        raise MotionFormatError(f"not a motionviewer npz: {exc}", path) from None


def format_csv(motion: Motion) -> str:
    """CSV text of ``motion``'s joint positions."""
    buf = io.StringIO()
    buf.write(f"# fps={motion.fps:g} joints={motion.n_joints} units=m\n")
    cols = ["frame", "time"] + [f"{n}_{a}" for n in motion.joint_names for a in "xyz"]
    buf.write(",".join(cols) + "\n")
    t = np.arange(motion.n_frames) / motion.fps
    table = np.column_stack([np.arange(motion.n_frames), t, motion.positions.reshape(motion.n_frames, -1)])
    np.savetxt(buf, table, delimiter=",", fmt=["%d", "%.6f"] + ["%.6f"] * (3 * motion.n_joints))
    return buf.getvalue()


def write_csv(motion: Motion, path) -> None:
    """Write ``motion`` as CSV (atomically)."""
    atomic_write_text(path, format_csv(motion))
