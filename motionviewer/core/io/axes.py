"""Units and axes of the files motionviewer writes, and their conversion back on reading.

motionviewer's own frame: metres, Y up, the figure facing +Z with its left on +X (right-handed:
left = up x forward), which is also glTF's and BVH's habit. Targets that want another frame get it
on writing (``--unit``, ``--up``, ``--forward``); npz and CSV record what they were written in, so
the readers turn them back.

Defaults, the same for ``synth``, ``convert``, ``demo --bvh`` and the viewer's export: metres
(Blender, glTF, Unity and three.js all work in metres, so a file imports at 1.7 m tall, not 170),
Y up, facing +Z.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from motionviewer.core.errors import ParameterError

__all__ = ["UNIT_SCALE", "DEFAULT_UNIT", "DEFAULT_UP", "DEFAULT_FORWARD", "axes_matrix", "to_file_frame",
           "from_file_frame", "check_unit"]

#: file units per metre
UNIT_SCALE = {"m": 1.0, "cm": 100.0, "mm": 1000.0}
DEFAULT_UNIT = "m"
DEFAULT_UP = "y"
DEFAULT_FORWARD = "+z"
_AXIS = {"x": 0, "y": 1, "z": 2}


def check_unit(unit: str) -> float:
    """File units per metre of ``unit`` (``"m"``, ``"cm"``, ``"mm"``)."""
    if unit not in UNIT_SCALE:
        raise ParameterError(f"unit must be one of {', '.join(UNIT_SCALE)}, got {unit!r}")
    return UNIT_SCALE[unit]


def _vec(axis: str) -> np.ndarray:
    a = str(axis).lower().strip()
    sign = -1.0 if a.startswith("-") else 1.0
    a = a.lstrip("+-")
    if a not in _AXIS:
        raise ParameterError(f"an axis is x, y or z with an optional sign (+z, -y), got {axis!r}")
    v = np.zeros(3)
    v[_AXIS[a]] = sign
    return v


def axes_matrix(up: str = DEFAULT_UP, forward: str = DEFAULT_FORWARD) -> np.ndarray:
    """Rotation taking motionviewer's frame (Y up, facing +Z) to a file frame.

    Parameters
    ----------
    up : str
        The file's up axis, ``"y"`` or ``"z"`` (a sign is allowed: ``"-y"``).
    forward : str
        The axis the figure faces in the file (``"+z"``, ``"-y"`` for Blender's front view ...);
        it must be orthogonal to ``up``.

    Returns
    -------
    ndarray, shape (3, 3)
        ``R`` with ``p_file = R @ p`` (a proper rotation: the left side stays left).

    Raises
    ------
    ParameterError
        For an unknown axis or a forward axis along the up axis.
    """
    u, f = _vec(up), _vec(forward)
    if abs(np.dot(u, f)) > 0.5:
        raise ParameterError(f"the forward axis ({forward}) must be orthogonal to the up axis ({up})")
    left = np.cross(u, f)
    return np.stack([left, u, f], axis=1)


def to_file_frame(positions: npt.ArrayLike, unit: str = DEFAULT_UNIT, up: str = DEFAULT_UP,
                  forward: str = DEFAULT_FORWARD) -> npt.NDArray[np.float64]:
    """Positions in metres, Y up -> the file's unit and axes.

    Parameters
    ----------
    positions : ndarray, shape (..., 3)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    r = axes_matrix(up, forward) * check_unit(unit)
    return np.asarray(positions, dtype=float) @ r.T


def from_file_frame(positions: npt.ArrayLike, unit: str = DEFAULT_UNIT, up: str = DEFAULT_UP,
                    forward: str = DEFAULT_FORWARD) -> npt.NDArray[np.float64]:
    """The inverse of :func:`to_file_frame`: file unit and axes -> metres, Y up, shape kept."""
    r = axes_matrix(up, forward) / check_unit(unit)
    return np.asarray(positions, dtype=float) @ r  # R is orthogonal: its inverse is its transpose
