"""``motionviewer info FILE``: skeleton, joints, frames, fps, duration and the canonical mapping."""

from __future__ import annotations

import json
import os
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    import argparse
    from motionviewer.core.motion import Motion


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("info", help="describe a motion file or named clip",
                       description="Describe a motion: skeleton, joints, frames, fps, duration and how it maps onto the canonical 20 joints.")
    p.add_argument("file", help="a .bvh/.amc file, demo:<style> or <dataset>:<clip>")
    p.add_argument("--mapping", metavar="TOML", help="user joint mapping file ([joints] slot = \"source joint\")")
    p.add_argument("--json", action="store_true", help="print JSON (a stable interface for scripts)")
    p.set_defaults(func=run)


def describe(motion: Motion, mapping_file: str | os.PathLike[str] | None = None) -> dict[str, Any]:
    """The facts ``info`` prints, as a dict (JSON-ready)."""
    from motionviewer.core.errors import MappingError
    from motionviewer.core.skeleton import find_mapping, load_mapping_file

    user = load_mapping_file(mapping_file) if mapping_file else None
    end_sites = set(motion.meta.get("end_sites", ()))
    joints = [n for n in motion.joint_names if n not in end_sites]
    is_joint = set(joints)  # a set: membership in the list made 100,000 joints side by side take minutes
    out = {
        "name": motion.name, "source": motion.source, "format": motion.meta.get("format"),
        "n_frames": motion.n_frames, "fps": motion.fps, "duration_s": round(motion.duration, 6),
        "n_joints": len(joints), "joints": joints, "end_sites": sorted(end_sites),
        "parents": {n: (motion.joint_names[p] if p >= 0 else None) for n, p in zip(motion.joint_names, motion.parents) if n in is_joint},
        "scale_m_per_unit": motion.meta.get("scale"),
    }
    try:
        m = find_mapping(motion, user, scheme=str(mapping_file) if mapping_file else "built-in")
        out["mapping"] = {"ok": True, **m.as_dict()}
    except MappingError as exc:
        out["mapping"] = {"ok": False, "error": str(exc), "missing": list(exc.missing)}
    return out


def run(args: argparse.Namespace) -> int:
    from motionviewer.commands._output import printable
    from motionviewer.sources import open_motion

    info = describe(open_motion(args.file), args.mapping)
    if args.json:
        print(json.dumps(info, indent=2))
        return 0

    def say(line):  # names come from the file: no raw terminal escapes
        print(printable(line))

    say(f"{info['name']}  ({info['format'] or 'motion'}; {info['source']})")
    say(f"  frames   {info['n_frames']} at {info['fps']:g} fps, {info['duration_s']:.2f} s")
    say(f"  joints   {info['n_joints']} (+{len(info['end_sites'])} end sites): {', '.join(info['joints'])}")
    if info["scale_m_per_unit"]:
        say(f"  units    {info['scale_m_per_unit']:g} m per file unit")
    m = info["mapping"]
    if m["ok"]:
        say(f"  mapping  {len(m['present'])} of 20 canonical joints ({m['scheme']})")
        for slot, src in m["slots"].items():
            say(f"    {slot:<11} {src if src else '(absent)'}")
    else:
        say(f"  mapping  FAILED: {m['error']}")
    return 0
