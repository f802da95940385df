"""Plain joint arrays: a ``.npy`` of shape (n_frames, n_joints, 3) and the joint layout that names it.

Research code (text-to-motion, pose estimation) saves motions as bare position arrays with no
joint names, rate or unit. The layout comes from, in this order: the ``joints=`` option (a built-in
layout name or a TOML file), ``<stem>.toml`` beside the array, or ``joints.toml`` in its folder
(one file for a folder of clips, as datasets are laid out). The layout file::

    layout = "humanml3d"        # a built-in layout, or the joints themselves:
    joints = ["pelvis", "left_hip", ...]
    parents = [-1, 0, ...]      # indices (or parent names), the root first
    fps = 20                    # frames per second (the layout's, or 30)
    unit = "m"                  # m, cm or mm (default m)
    up = "y"                    # the array's up axis (default y) ...
    forward = "+z"              # ... and the way the figure faces (default +z)

Keys given beside ``layout`` override the built-in layout's. Built-in layouts:

* ``humanml3d`` (alias ``t2m``): the 22 SMPL body joints of HumanML3D and the text-to-motion
  models trained on it (``new_joints/*.npy``), 20 fps, metres, Y up, facing +Z. Joint names are
  chosen so the built-in canonical mapping reads them: SMPL's ``spine1..3`` are called
  ``lower_back``, ``spine_mid``, ``chest`` (the chest fills the canonical spine slot, as CMU's
  ``Spine1`` does) and its ``left_foot`` (the ball of the foot) ``left_toe``.
"""

from __future__ import annotations

import os
import tokenize
from typing import TYPE_CHECKING, Any

import numpy as np

from motionviewer.core.errors import MotionFormatError, ParameterError
from motionviewer.core.io.files import check_regular_file, load_toml_file
from motionviewer.core.io.positions import MAX_FRAMES, MAX_JOINTS, MAX_VALUES, _make_motion, check_motion_arrays

if TYPE_CHECKING:  # for annotations only: imported where used, to keep start-up short
    from motionviewer.core.motion import Motion

__all__ = ["read_npy", "LAYOUTS", "load_layout"]

#: built-in layouts: joint names, parent indices, fps, unit, up, forward
LAYOUTS = {
    "humanml3d": {
        "joints": ["pelvis", "left_hip", "right_hip", "lower_back", "left_knee", "right_knee", "spine_mid",
                   "left_ankle", "right_ankle", "chest", "left_toe", "right_toe", "neck", "left_collar",
                   "right_collar", "head", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow",
                   "left_wrist", "right_wrist"],
        "parents": [-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19],
        "fps": 20.0, "unit": "m", "up": "y", "forward": "+z",
    },
}
LAYOUTS["t2m"] = LAYOUTS["humanml3d"]
_KEYS = ("layout", "joints", "parents", "fps", "unit", "up", "forward")


def _layout_file(path):
    """The layout file for the array at ``path``, or ``None``."""
    folder, base = os.path.split(os.path.abspath(path))
    for cand in (os.path.join(folder, os.path.splitext(base)[0] + ".toml"), os.path.join(folder, "joints.toml")):
        if os.path.lexists(cand):  # a FIFO or device there is refused by the reader, not skipped
            return cand
    return None


def load_layout(spec: str | None, array_path: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """A joint layout as a dict with ``joints``, ``parents``, ``fps``, ``unit``, ``up``, ``forward``.

    Parameters
    ----------
    spec : str or None
        A built-in layout name (see :data:`LAYOUTS`) or a TOML file; ``None`` looks beside
        ``array_path``.
    array_path : str, optional
        The array the layout is for (named in errors).

    Raises
    ------
    MotionFormatError
        When there is no layout, or it is malformed.
    """
    if spec is None:
        if array_path is None:
            raise ParameterError("a joint layout needs a layout name or file, or the array's path to look beside")
        spec = _layout_file(array_path)
        if spec is None:
            raise MotionFormatError(
                "a .npy of joint positions has no joint names: give its layout", array_path, None,
                f"joints=<{'|'.join(sorted(LAYOUTS))}|file.toml>, or a {os.path.splitext(os.path.basename(array_path))[0]}"
                ".toml or joints.toml beside it")
    spec = os.fspath(spec)
    if spec.lower() in LAYOUTS:
        return dict(LAYOUTS[spec.lower()])
    if not os.path.lexists(spec):
        raise MotionFormatError("no such joint layout", spec, None,
                                f"a layout name ({', '.join(sorted(LAYOUTS))}) or a TOML file")
    # the front door of every small file: regular files only (a FIFO blocked open for ever), a size
    # cap, and keys of at most 64 dotted parts (one of 100,000 parts took tomllib minutes)
    data = load_toml_file(spec, "joint layout (TOML)")
    unknown = [k for k in data if k not in _KEYS]
    if unknown:
        raise MotionFormatError(f"unknown keys {', '.join(map(repr, unknown[:5]))}", spec, None, ", ".join(_KEYS))
    base = {"fps": 30.0, "unit": "m", "up": "y", "forward": "+z"}
    if "layout" in data:
        name = str(data["layout"]).lower()
        if name not in LAYOUTS:
            raise MotionFormatError(f"unknown layout {data['layout']!r}", spec, None, ", ".join(sorted(LAYOUTS)))
        base = dict(LAYOUTS[name])
    base.update({k: v for k, v in data.items() if k != "layout"})
    return _checked_layout(base, spec)


def _checked_layout(lay: dict, spec) -> dict:
    joints, parents = lay.get("joints"), lay.get("parents")
    if not isinstance(joints, list) or not all(isinstance(n, str) and n for n in joints):
        raise MotionFormatError("joints must be a list of names", spec)
    if len(joints) > MAX_JOINTS:
        raise MotionFormatError(f"the layout has {len(joints)} joints", spec, None, f"at most {MAX_JOINTS}")
    if not isinstance(parents, list) or len(parents) != len(joints):
        raise MotionFormatError(f"parents must be a list of {len(joints)} entries, one a joint", spec)
    where = {n: i for i, n in reversed(list(enumerate(joints)))}  # a dict: list.index was O(joints^2)
    idx = []
    for p in parents:
        if isinstance(p, str):
            if p not in where:
                raise MotionFormatError(f"parent {p!r} is not a joint", spec)
            idx.append(where[p])
        elif isinstance(p, int) and not isinstance(p, bool):
            idx.append(p)
        else:
            raise MotionFormatError(f"parent {p!r} is neither an index nor a joint name", spec)
    fps = lay.get("fps")
    if isinstance(fps, bool) or not isinstance(fps, (int, float)):
        raise MotionFormatError(f"fps must be a number, got {fps!r}", spec)
    return {**lay, "parents": idx, "fps": float(fps)}


def _read_npy_array(path, check):
    """The array of the ``.npy`` at ``path``, ``check(shape, dtype)`` called on its header before
    the data is read, from one open of a regular file."""
    check_regular_file(path, "npy")  # a FIFO blocked the header reader's open, /dev/zero streamed
    try:
        with open(path, "rb") as fh:
            version = np.lib.format.read_magic(fh)
            reader = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            shape, _, dtype = reader(fh)
            check(shape, dtype)
            fh.seek(0)
            return np.lib.format.read_array(fh, allow_pickle=False)
    except MotionFormatError:
        raise
    except OSError as exc:
        raise MotionFormatError(f"cannot read: {exc.strerror or exc}", path) from None
    except (ValueError, EOFError, SyntaxError, MemoryError, TypeError, tokenize.TokenError) as exc:
        # numpy parses the header with the tokenizer and ast.literal_eval: a malformed one raised
        # tokenize.TokenError (a traceback), others SyntaxError or ValueError
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise MotionFormatError(f"not a .npy array: {first[:200]}", path) from None


def read_npy(path: str | os.PathLike[str], *, joints: str | None = None, scale: float | None = None,
             name: str | None = None) -> Motion:
    """Read a ``.npy`` of joint positions, shape (n_frames, n_joints, 3), with its layout.

    Parameters
    ----------
    path : str or os.PathLike
    joints : str, optional
        Layout name or TOML file (see the module notes); found beside the array by default.
    scale : float, optional
        Metres per array unit, overriding the layout's ``unit``.
    name : str, optional

    Returns
    -------
    Motion
        Metres, Y up; ``meta["layout"]`` names the layout used.

    Raises
    ------
    MotionFormatError
        Naming the file: a bad header, dtype, shape or value, or a layout that does not fit.
    """
    path = os.fspath(path)
    lay: dict[str, Any] = {}

    def check(shape, dtype):
        if dtype.kind not in "fiu":
            raise MotionFormatError(f"array has dtype {dtype}", path, None, "real numbers")
        if int(np.prod(shape, dtype=np.float64)) > MAX_VALUES:
            raise MotionFormatError(f"array of shape {shape} is too large", path, None, f"at most {MAX_VALUES} values")
        if len(shape) != 3 or shape[2] != 3:
            raise MotionFormatError(f"array has shape {shape}", path, None, "(frames, joints, 3)")
        if shape[0] > MAX_FRAMES or shape[1] > MAX_JOINTS:  # npz's limits, before the data is read
            raise MotionFormatError(f"{shape[0]} frames of {shape[1]} joints is beyond the limits", path, None,
                                    f"at most {MAX_FRAMES} frames and {MAX_JOINTS} joints")
        lay.update(load_layout(joints, path))
        if len(lay["joints"]) != shape[1]:
            raise MotionFormatError(f"array has {shape[1]} joints, its layout {len(lay['joints'])}", path, None,
                                    "the layout's joint count")

    pos = _read_npy_array(path, check)
    check_motion_arrays(path, pos, lay["fps"], lay["joints"], lay["parents"])
    frame = {"unit": str(lay.get("unit", "m")), "up": str(lay.get("up", "y")), "forward": str(lay.get("forward", "+z"))}
    if scale is not None:
        if not (np.isfinite(scale) and scale > 0):
            raise MotionFormatError(f"scale must be a positive number of metres per unit, got {scale!r}", path)
        pos = pos * (float(scale))
        frame["unit"] = "m"
    motion = _make_motion(path, pos, lay["fps"], lay["joints"], lay["parents"], name, "npy", frame)
    motion.meta["layout"] = joints if joints is not None and str(joints).lower() in LAYOUTS else (
        _layout_file(path) if joints is None else os.fspath(joints))
    return motion
