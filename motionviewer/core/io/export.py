"""Write a motion to any supported format, picked by the file's suffix, with an optional JSON sidecar.

Formats: ``.bvh`` (a rotation hierarchy on the canonical skeleton, see
:mod:`motionviewer.core.io.bvh_export`), ``.glb`` (the same hierarchy as a skinned glTF skeleton,
see :mod:`motionviewer.core.io.gltf`), ``.npz`` and ``.csv`` (joint positions, see
:mod:`motionviewer.core.io.positions`). Every write is atomic: a temporary file beside the target,
then a rename, so an existing file is never half overwritten and a failed write leaves nothing.

The sidecar ``<out>.json`` (e.g. ``walk.bvh.json``) holds whatever the caller passes, typically
every parameter and metric that produced a result, so that ``motionviewer synth --params
walk.bvh.json`` reproduces it. The motion and its sidecar replace the old files together or not at all.
"""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Mapping
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from motionviewer.core.errors import MotionFormatError, ParameterError
from motionviewer.core.io.atomic import atomic_write_text
from motionviewer.core.io.axes import DEFAULT_FORWARD, DEFAULT_UNIT, DEFAULT_UP, axes_matrix, check_unit
from motionviewer.core.motion import Motion

__all__ = ["save_motion", "sidecar_path", "write_sidecar", "WRITE_SUFFIXES", "to_jsonable", "result_record"]

log = logging.getLogger(__name__)

#: suffixes :func:`save_motion` writes
WRITE_SUFFIXES = (".bvh", ".npz", ".csv", ".glb")
#: decimals of BVH numbers per unit: 0.01 micrometre in each
BVH_PRECISION = {"m": 8, "cm": 6, "mm": 5}


def sidecar_path(path: str | os.PathLike[str]) -> str:
    """``<path>.json``: the sidecar beside an output file (the full name is kept, so ``walk.bvh``
    and ``walk.npz`` get different sidecars)."""
    return os.fspath(path) + ".json"


def to_jsonable(value: Any) -> Any:
    """``value`` with numpy scalars/arrays, tuples and paths turned into plain JSON types."""
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None  # JSON has no NaN/inf
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    if hasattr(value, "__dataclass_fields__"):
        import dataclasses

        return to_jsonable(dataclasses.asdict(value))
    return str(value)


class _Recordable(Protocol):
    def as_record(self) -> dict: ...


class _Synthesis(Protocol):
    """What :func:`result_record` reads of a :class:`~motionviewer.core.pipeline.Result`: named by
    its shape, because the readers and writers may not import the method (.importlinter)."""

    @property
    def metrics(self) -> Mapping[str, Any]: ...

    @property
    def timings_ms(self) -> Mapping[str, Any]: ...

    @property
    def params(self) -> _Recordable: ...


def result_record(result: _Synthesis, inputs: Mapping[str, Any]) -> dict[str, Any]:
    """The JSON record of a synthesis (what ``synth --json`` prints and the sidecar holds).

    Parameters
    ----------
    result : motionviewer.core.pipeline.Result
    inputs : dict
        ``{"a": spec, "b": spec}``: how to open the two clips again.

    Returns
    -------
    dict
        The metrics at the top level, plus ``params``, ``inputs`` and ``timings_ms``; JSON-ready.
    """
    rec = dict(result.metrics)
    rec["params"] = result.params.as_record()  # marks the level convention (Params.from_record)
    rec["inputs"] = dict(inputs)
    rec["timings_ms"] = dict(result.timings_ms)
    return to_jsonable(rec)


def write_sidecar(path: str | os.PathLike[str], data: Mapping[str, Any]) -> str:
    """Write ``data`` as JSON to :func:`sidecar_path` of ``path`` (atomically); returns its path."""
    out = sidecar_path(path)
    atomic_write_text(out, json.dumps(to_jsonable(data), indent=2, sort_keys=False) + "\n")
    return out


def _write_motion(motion, path, ext, *, unit, up, forward, **bvh_options):
    if ext == ".bvh":
        from motionviewer.core.io.bvh import write_bvh
        from motionviewer.core.io.bvh_export import motion_to_bvh

        bvh = motion_to_bvh(motion, unit=unit, up=up, forward=forward, **bvh_options)
        write_bvh(bvh, path, precision=BVH_PRECISION[unit])
    elif ext == ".glb":
        from motionviewer.core.io.bvh_export import motion_to_bvh
        from motionviewer.core.io.gltf import write_gltf

        if (unit, up, forward) != (DEFAULT_UNIT, DEFAULT_UP, DEFAULT_FORWARD):
            raise ParameterError("glTF is in metres, Y up, facing +Z by its specification (importers turn it to "
                                 "their own frame): leave out --unit, --up and --forward for .glb")
        write_gltf(motion_to_bvh(motion, unit="m", **bvh_options), path, scale=1.0, name=motion.name)
    elif ext == ".npz":
        from motionviewer.core.io.positions import write_npz

        write_npz(motion, path, unit=unit, up=up, forward=forward)
    else:
        from motionviewer.core.io.positions import write_csv

        write_csv(motion, path, unit=unit, up=up, forward=forward)


def save_motion(motion: Motion, path: str | os.PathLike[str], *, sidecar: Mapping[str, Any] | None = None,
                order: str = "ZXY", reference_lengths: Mapping[str, float] | npt.ArrayLike | None = None,
                stretch: bool = False, unit: str = DEFAULT_UNIT, up: str = DEFAULT_UP,
                forward: str = DEFAULT_FORWARD) -> str:
    """Write ``motion`` to ``path``, the format chosen by its suffix.

    Parameters
    ----------
    motion : Motion
        Joint positions in metres; for ``.bvh`` on the canonical joints (map it first with
        :func:`~motionviewer.core.skeleton.map_to_canonical`).
    path : str or os.PathLike
        ``.bvh``, ``.glb``, ``.npz`` or ``.csv``.
    sidecar : dict, optional
        Written as JSON to ``<path>.json`` after the motion (parameters and metrics).
    order, reference_lengths, stretch
        BVH and glTF only: see :func:`~motionviewer.core.io.bvh_export.motion_to_bvh` (rotations only by
        default).
    unit, up, forward : str
        The file's unit and axes (metres, Y up, facing +Z by default; see
        :mod:`motionviewer.core.io.axes`). npz and CSV record them, so they read back the same.

    Returns
    -------
    str
        The path written.

    Raises
    ------
    MotionFormatError
        For a suffix that cannot be written.
    MotionViewerError
        For a BVH of a non-canonical motion, or an unknown unit or axis.
    OSError
        When the folder does not exist or is not writable (the target is left as it was).
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in WRITE_SUFFIXES:
        raise MotionFormatError(f"cannot write {ext or '(no suffix)'!r} files", path, None,
                                "a " + ", ".join(WRITE_SUFFIXES) + " output name")
    if os.path.isdir(path):
        raise MotionFormatError("is a directory", path, None, "a file name")
    check_unit(unit)
    axes_matrix(up, forward)  # a bad axis fails before anything is written
    from motionviewer.core.io.atomic import atomic_paths

    # the motion and its sidecar are replaced together or not at all: a sidecar that cannot be
    # written must not leave the old sidecar describing a new motion
    targets = [path] if sidecar is None else [path, sidecar_path(path)]
    with atomic_paths(targets) as tmps:
        _write_motion(motion, tmps[0], ext, order=order, reference_lengths=reference_lengths, stretch=stretch,
                      unit=unit, up=up, forward=forward)
        if sidecar is not None:
            with open(tmps[1], "w", encoding="utf-8") as fh:
                fh.write(json.dumps(to_jsonable(sidecar), indent=2, sort_keys=False) + "\n")
    log.info("wrote %s (%d frames, %d joints)", path, motion.n_frames, motion.n_joints)
    return path
