"""``motionviewer convert IN OUT``: between every format motionviewer reads and writes.

Reads every format in the reader registry (BVH, ASF/AMC, npz, CSV, glTF binary, ``.npy`` joint
arrays with a layout, plugins), ``demo:<style>`` and ``<dataset>:<clip>``; writes BVH, npz, CSV and
glTF binary (by OUT's suffix). ASF/AMC is read, not written: BVH carries the same rotation
hierarchy and every tool that reads ASF/AMC reads BVH too, so a second rotation writer would add
a format to keep exact for no reader gained. All writes are atomic.

BVH output, decided as follows (and why):

* BVH in, BVH out, no ``--canonical``: the source hierarchy is written back unchanged (same
  joints, offsets, channels and values), so nothing about the file is lost or invented.
* ``--canonical``: the clip is mapped onto the canonical 20 joints first and written as a rotation
  hierarchy on the canonical skeleton (:func:`motionviewer.core.io.bvh_export.motion_to_bvh`):
  rotations only by default, the position error that costs reported; ``--stretch`` for exact
  positions through per-joint position channels.
* Any other input to BVH (an AMC, an npz of a non-canonical skeleton) has only joint positions, and
  a rotation hierarchy can only be rebuilt on a skeleton whose bones we know how to aim, so it
  needs ``--canonical``; the error says so. A clip already on the canonical joints (the built-in
  walks, our own exports) needs no flag.

npz/CSV output keeps the source skeleton's joints unless ``--canonical`` is given. Mapping onto the
canonical skeleton drops the joints no slot takes; convert says which, and how to keep them.
"""

from __future__ import annotations

import logging
import os
import sys
from typing import TYPE_CHECKING, Any

from motionviewer.commands._output import add_output_options, frame_given, output_kwargs, report_fixed_length

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    import argparse
    from motionviewer.core.motion import Motion

log = logging.getLogger(__name__)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "convert", help="convert a motion between BVH, npz, CSV and glTF (reads ASF/AMC and .npy too)",
        description="Convert a motion: IN is any readable file (.bvh, .amc, .npz, .csv, .glb, .npy), demo:<style> "
                    "or <dataset>:<clip>; OUT's suffix (.bvh, .npz, .csv, .glb) picks the format. BVH to BVH keeps "
                    "the source hierarchy; other inputs to BVH need --canonical.")
    p.add_argument("input", metavar="IN", help="motion to read")
    p.add_argument("output", metavar="OUT", help="file to write (.bvh, .npz, .csv or .glb)")
    p.add_argument("--canonical", action="store_true", help="map onto the canonical 20 joints first")
    p.add_argument("--mapping", metavar="TOML", help="user joint mapping file for --canonical")
    p.add_argument("--scale", type=float, metavar="M", help="metres per input file unit (guessed by default)")
    p.add_argument("--joints", metavar="LAYOUT", help="joint layout of a .npy input: humanml3d or a TOML file "
                   "(default: IN's .toml or joints.toml beside it)")
    add_output_options(p)
    p.add_argument("--json", action="store_true", help="print what was written as JSON")
    p.set_defaults(func=run)


def dropped_joints(motion: Motion, mapped: Motion) -> list[str]:
    """Source joints (End Sites aside) that no canonical slot took."""
    used = {v for v in mapped.meta.get("mapping", {}).get("slots", {}).values() if v}
    ends = set(motion.meta.get("end_sites", ()))
    return [n for n in motion.joint_names if n not in used and n not in ends]


def _open(input_spec, scale, joints):
    from motionviewer.sources import is_named, open_motion

    kwargs = {}
    if not is_named(os.fspath(input_spec)):
        kwargs = {k: v for k, v in (("scale", scale), ("joints", joints)) if v is not None}
    return open_motion(input_spec, **kwargs)


def convert(input_spec: str, output: str | os.PathLike[str], *, canonical: bool = False,
            mapping: str | os.PathLike[str] | None = None, order: str = "ZXY", stretch: bool = False,
            scale: float | None = None, joints: str | None = None, unit: str = "m", up: str = "y",
            forward: str = "+z", keep_frame: bool = False) -> dict[str, Any]:
    """Convert ``input_spec`` to ``output``; returns a summary dict (JSON-ready).

    ``keep_frame``: a BVH copied to BVH as it is keeps its own unit and axes (no ``--unit``,
    ``--up`` or ``--forward`` given).

    Raises
    ------
    MotionViewerError
        For unreadable input, an unwritable format, or a BVH output that needs ``--canonical``.
    """
    from motionviewer.core.errors import MotionFormatError, MotionViewerError
    from motionviewer.core.io.export import WRITE_SUFFIXES, save_motion
    from motionviewer.core.skeleton import CANONICAL_JOINTS, load_mapping_file, map_to_canonical
    from motionviewer.sources import is_named

    ext = os.path.splitext(os.fspath(output))[1].lower()
    if ext not in WRITE_SUFFIXES:
        raise MotionFormatError(f"cannot write {ext or '(no suffix)'!r} files", output, None,
                                "a " + ", ".join(WRITE_SUFFIXES) + " output name")
    named = is_named(os.fspath(input_spec))
    from motionviewer.core.io.atomic import check_outputs

    # resolved paths and inodes: a symbolic or hard link to the input is the input
    check_outputs([output], [None if named else input_spec, mapping])
    motion = _open(input_spec, scale, joints)
    in_ext = os.path.splitext(os.fspath(input_spec))[1].lower()
    summary = {"input": os.fspath(input_spec), "output": os.fspath(output), "n_frames": motion.n_frames,
               "fps": motion.fps, "source_joints": motion.n_joints, "unit": unit, "up": up, "forward": forward}
    if ext in (".bvh", ".glb") and in_ext == ".bvh" and not canonical and not named:
        return _source_hierarchy(input_spec, output, ext, scale, summary, None if keep_frame else (unit, up, forward))
    if canonical:
        user = load_mapping_file(mapping) if mapping else None
        mapped = map_to_canonical(motion, user=user)
        summary["dropped_joints"] = dropped_joints(motion, mapped)
        motion = mapped
    elif ext in (".bvh", ".glb") and not set(motion.joint_names) <= set(CANONICAL_JOINTS):
        raise MotionViewerError(
            f"{input_spec}: a {ext[1:].upper()} rotation hierarchy can only be rebuilt from joint positions on the "
            f"canonical skeleton: add --canonical (or convert from the source .bvh to keep its hierarchy)")
    save_motion(motion, output, order=order, stretch=stretch, unit=unit, up=up, forward=forward)
    err = report_fixed_length(motion, output, stretch)
    if err is not None:
        summary["fixed_length_error_mm"] = {"max": err["max_mm"], "rms": err["rms_mm"]}
    summary.update(skeleton="canonical" if (canonical or ext in (".bvh", ".glb")) else "source",
                   n_joints=motion.n_joints, joints=list(motion.joint_names))
    if ext == ".bvh":  # the file's own count (info's): the helpers that aim the side bones, and End Sites
        from motionviewer.core.io.bvh_export import bvh_joint_counts

        summary["file_joints"], summary["end_sites"] = bvh_joint_counts(motion)
    return summary


def _source_hierarchy(input_spec, output, ext, scale, summary, frame) -> dict:
    """BVH in, BVH or glTF out, without ``--canonical``: the source hierarchy, its joints and
    channels as they are; turned to ``frame`` (unit, up, forward) when that is given."""
    from motionviewer.core.io import motion_from_bvh
    from motionviewer.core.io.axes import UNIT_SCALE, axes_matrix
    from motionviewer.core.io.bvh import read_bvh, write_bvh
    from motionviewer.core.io.bvh_export import transform_bvh
    from motionviewer.core.io.export import BVH_PRECISION

    bvh = read_bvh(input_spec)
    m_per_unit = motion_from_bvh(bvh, scale=scale).meta["scale"]
    if ext == ".bvh":
        if frame is None:
            write_bvh(bvh, output)
        else:
            unit, up, forward = frame
            write_bvh(transform_bvh(bvh, m_per_unit * UNIT_SCALE[unit], axes_matrix(up, forward)), output,
                      precision=BVH_PRECISION[unit])
    else:
        from motionviewer.core.io.gltf import write_gltf

        write_gltf(bvh, output, scale=m_per_unit)
    summary.update(skeleton="source", n_joints=len(bvh.names))
    return summary


def run(args: argparse.Namespace) -> int:
    import json

    kw = output_kwargs(args)
    s = convert(args.input, args.output, canonical=args.canonical, mapping=args.mapping, scale=args.scale,
                joints=args.joints, keep_frame=not frame_given(args), **kw)
    dropped = s.get("dropped_joints")
    if dropped:
        print(f"note: the canonical skeleton keeps {s['n_joints']} of {s['input']}'s {s['source_joints']} joints "
              f"(dropped: {', '.join(dropped)}); to keep every joint, leave out --canonical and write .npz or .csv "
              "(or BVH to BVH)", file=sys.stderr)
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        as_file = ""
        if "file_joints" in s:
            as_file = (f"; in the file {s['file_joints']} joints (+{s['end_sites']} end sites), with "
                       f"{s['file_joints'] - s['n_joints']} zero-length helpers that aim the collar and hip bones")
        print(f"{s['output']}: {s['n_frames']} frames at {s['fps']:g} fps, {s['n_joints']} joints ({s['skeleton']} "
              f"skeleton{as_file})")
    return 0
