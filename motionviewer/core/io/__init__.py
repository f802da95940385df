"""Readers and writers, one module per format; :func:`load_motion` picks by suffix.

Units: BVH does not say its unit. :func:`guess_scale` picks metres per file unit among
metres, centimetres, millimetres, inches and CMU's ASF unit (1/0.45 inch) by which one makes the
figure's standing height closest to 1.6 m; pass ``scale=`` to override it.
"""

from __future__ import annotations

import os

import numpy as np

from motionviewer.core.errors import MotionFormatError
from motionviewer.core.motion import Motion

__all__ = ["load_motion", "motion_from_bvh", "guess_scale", "SUFFIXES"]

#: metres per file unit, by name
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "cmu": 0.0254 / 0.45}
SUFFIXES = (".bvh", ".amc", ".asf")


def guess_scale(positions, parents) -> float:
    """Metres per file unit for a clip whose height in file units is in ``positions``.

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_joints, 3)
    parents : sequence of int

    Returns
    -------
    float
        One of the values of ``UNITS``.
    """
    n = positions.shape[0]
    sample = positions[:: max(1, n // 50)]
    extent = float(np.median(np.ptp(sample, axis=1).max(axis=1)))
    if not np.isfinite(extent) or extent <= 0:
        return 1.0
    return min(UNITS.values(), key=lambda s: abs(np.log(extent * s / 1.6)))


def tidy_fps(fps: float) -> float:
    """Round a rate read from a frame time (``0.0333333`` s -> 30.00003 fps) to the whole number
    it stands for, when it is within 0.1% of one."""
    r = round(fps)
    return float(r) if r > 0 and abs(fps - r) <= 1e-3 * fps else float(fps)


def motion_from_bvh(bvh, name="motion", source=None, scale=None) -> Motion:
    """Forward kinematics of a :class:`~motionviewer.core.io.bvh.BvhData` into a :class:`Motion`.

    End Sites with a non-zero offset become joints named ``<parent>_End`` (listed in
    ``meta["end_sites"]``); zero-offset End Sites coincide with their joint and are dropped.
    """
    from motionviewer.core.io.bvh import forward_kinematics

    pos, _ = forward_kinematics(bvh)
    names = list(bvh.names)
    parents = list(bvh.parents)
    keep = list(range(len(names)))
    end_names = []
    taken = set(names)
    for e, (p, off) in enumerate(bvh.end_sites):
        if np.linalg.norm(off) <= 1e-9:
            continue
        nm = f"{names[p]}_End"
        k = 2
        while nm in taken:
            nm = f"{names[p]}_End{k}"
            k += 1
        taken.add(nm)
        names.append(nm)
        parents.append(p)
        end_names.append(nm)
        keep.append(len(bvh.names) + e)
    pos = pos[:, keep]
    if scale is None:
        scale = guess_scale(pos, parents)
    elif not (np.isfinite(scale) and scale > 0):
        raise MotionFormatError(f"scale must be a positive number of metres per file unit, got {scale!r}", source)
    meta = {"format": "bvh", "end_sites": tuple(end_names), "scale": scale,
            "n_channels": int(bvh.motion.shape[1]), "source_fps": bvh.fps}
    return Motion(pos * scale, tidy_fps(bvh.fps), tuple(names), tuple(parents), name, source, meta)


def load_motion(path, *, scale=None, asf=None) -> Motion:
    """Read a motion file into a :class:`Motion` (joint positions in metres).

    Parameters
    ----------
    path : str or os.PathLike
        ``.bvh``, or ``.amc`` (its skeleton ``.asf`` is ``asf`` or, by default, the ``.asf`` beside
        it whose name is the AMC's subject prefix, e.g. ``01.asf`` for ``01_01.amc``).
    scale : float, optional
        Metres per file unit; guessed by default (see :func:`guess_scale`).
    asf : path, optional
        Skeleton file for an AMC.

    Raises
    ------
    MotionFormatError
        For an unknown suffix, a missing file or any format error.
    """
    path = os.fspath(path)
    stem, ext = os.path.splitext(os.path.basename(path))
    ext = ext.lower()
    if os.path.isdir(path):
        raise MotionFormatError("is a directory, not a motion file", path)
    if ext == ".bvh":
        from motionviewer.core.io.bvh import read_bvh

        return motion_from_bvh(read_bvh(path), stem, path, scale)
    if ext in (".amc", ".asf"):
        from motionviewer.core.io import asfamc

        return asfamc.load_asf_amc(path, asf=asf, scale=scale)
    raise MotionFormatError(f"unknown file type {ext or '(no suffix)'!r}", path, None, "a .bvh or .amc file")
