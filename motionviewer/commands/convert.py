"""``motionviewer convert IN OUT``: between every format motionviewer reads and writes.

Reads BVH, ASF/AMC, ``demo:<style>`` and ``<dataset>:<clip>``; writes BVH, npz and CSV (by OUT's
suffix). All writes are atomic.

BVH output, decided as follows (and why):

* BVH in, BVH out, no ``--canonical``: the source hierarchy is written back unchanged (same
  joints, offsets, channels and values), so nothing about the file is lost or invented.
* ``--canonical``: the clip is mapped onto the canonical 20 joints first and written as a rotation
  hierarchy on the canonical skeleton (:func:`motionviewer.core.io.bvh_export.motion_to_bvh`).
* Any other input to BVH (an AMC, an npz of a non-canonical skeleton) has only joint positions, and
  a rotation hierarchy can only be rebuilt on a skeleton whose bones we know how to aim, so it
  needs ``--canonical``; the error says so. A clip already on the canonical joints (the built-in
  walks, our own exports) needs no flag.

npz/CSV output keeps the source skeleton's joints unless ``--canonical`` is given.
"""

from __future__ import annotations

import logging
import os

log = logging.getLogger(__name__)


def register(sub):
    p = sub.add_parser(
        "convert", help="convert a motion between BVH, ASF/AMC, npz and CSV",
        description="Convert a motion: IN is a .bvh/.amc/.npz file, demo:<style> or <dataset>:<clip>; "
                    "OUT's suffix (.bvh, .npz, .csv) picks the format. BVH to BVH keeps the source "
                    "hierarchy; other inputs to BVH need --canonical.")
    p.add_argument("input", metavar="IN", help="motion to read")
    p.add_argument("output", metavar="OUT", help="file to write (.bvh, .npz or .csv)")
    p.add_argument("--canonical", action="store_true", help="map onto the canonical 20 joints first")
    p.add_argument("--mapping", metavar="TOML", help="user joint mapping file for --canonical")
    p.add_argument("--order", default="ZXY", choices=["ZXY", "ZYX"], help="BVH rotation channel order (default ZXY)")
    p.add_argument("--no-stretch", action="store_true",
                   help="BVH: rotations only, bone lengths fixed at their median (no per-joint position channels)")
    p.add_argument("--scale", type=float, metavar="M", help="metres per input file unit (guessed by default)")
    p.add_argument("--json", action="store_true", help="print what was written as JSON")
    p.set_defaults(func=run)


def convert(input_spec, output, *, canonical=False, mapping=None, order="ZXY", stretch=True, scale=None) -> dict:
    """Convert ``input_spec`` to ``output``; returns a summary dict (JSON-ready).

    Raises
    ------
    MotionViewerError
        For unreadable input, an unwritable format, or a BVH output that needs ``--canonical``.
    """
    from motionviewer.core.errors import MotionFormatError, MotionViewerError
    from motionviewer.core.io.export import WRITE_SUFFIXES, save_motion
    from motionviewer.core.skeleton import CANONICAL_JOINTS, load_mapping_file, map_to_canonical
    from motionviewer.sources import is_named, open_motion

    ext = os.path.splitext(os.fspath(output))[1].lower()
    if ext not in WRITE_SUFFIXES:
        raise MotionFormatError(f"cannot write {ext or '(no suffix)'!r} files", output, None, "a .bvh, .npz or .csv output name")
    from motionviewer.core.io.atomic import check_outputs

    # resolved paths and inodes: a symbolic or hard link to the input is the input
    check_outputs([output], [None if is_named(os.fspath(input_spec)) else input_spec, mapping])
    in_ext = os.path.splitext(os.fspath(input_spec))[1].lower()
    kwargs = {"scale": scale} if scale is not None and not is_named(os.fspath(input_spec)) else {}
    if in_ext == ".npz" and not is_named(os.fspath(input_spec)):
        from motionviewer.core.io.positions import read_npz

        if not os.path.exists(input_spec):
            raise MotionFormatError("no such file", input_spec)
        motion = read_npz(input_spec)
    else:
        motion = open_motion(input_spec, **kwargs)
    summary = {"input": os.fspath(input_spec), "output": os.fspath(output), "n_frames": motion.n_frames,
               "fps": motion.fps, "source_joints": motion.n_joints}
    if ext == ".bvh" and in_ext == ".bvh" and not canonical and not is_named(os.fspath(input_spec)):
        from motionviewer.core.io.bvh import read_bvh, write_bvh

        bvh = read_bvh(input_spec)
        write_bvh(bvh, output)
        summary.update(skeleton="source", n_joints=len(bvh.names))
        return summary
    if canonical:
        user = load_mapping_file(mapping) if mapping else None
        motion = map_to_canonical(motion, user=user)
    elif ext == ".bvh" and not set(motion.joint_names) <= set(CANONICAL_JOINTS):
        raise MotionViewerError(
            f"{input_spec}: a BVH can only be rebuilt from joint positions on the canonical skeleton: "
            f"add --canonical (or convert from the source .bvh to keep its hierarchy)")
    save_motion(motion, output, order=order, stretch=stretch)
    summary.update(skeleton="canonical" if (canonical or ext == ".bvh") else "source", n_joints=motion.n_joints,
                   joints=list(motion.joint_names))
    return summary


def run(args):
    import json

    s = convert(args.input, args.output, canonical=args.canonical, mapping=args.mapping, order=args.order,
                stretch=not args.no_stretch, scale=args.scale)
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        print(f"{s['output']}: {s['n_frames']} frames at {s['fps']:g} fps, {s['n_joints']} joints ({s['skeleton']} skeleton)")
    return 0
