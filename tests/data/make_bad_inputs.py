"""Write the corpus of bad (and a few extreme but valid) motion files under ``tests/data/bad/``.

Run ``python tests/data/make_bad_inputs.py``; it rewrites every file and ``manifest.json``, which
lists per file what the readers must say: the message fragment, the 1-based line and a fragment
of what was expected (or ``"ok"`` with the frame count for files that must load). Everything is
small and synthetic; no third-party data is copied.

In the templates a line that starts with ``@@`` is where the error must be reported; the marker
is removed before writing. Cases that cannot live in git (a directory, a FIFO, a broken link, an
unreadable file) and the 5,000-deep hierarchies (to keep the repository small) are made at test
time by the functions :func:`deep_bvh` and :func:`deep_asf` here.
"""

from __future__ import annotations

import json
import os
import random
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
BAD = HERE / "bad"

BVH_HEAD = """HIERARCHY
ROOT hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT spine
\t{
\t\tOFFSET 0 10 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 10 0
\t\t}
\t}
\tJOINT leg
\t{
\t\tOFFSET 5 -5 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 -40 0
\t\t}
\t}
}
"""
ROW = "0 90 0 0 0 0 1 2 3 4 5 6"


def bvh(n_frames=3, frame_time="0.0333333", rows=None, head=BVH_HEAD, frames_line=None):
    rows = [ROW] * n_frames if rows is None else rows
    return (head + "MOTION\n" + (frames_line or f"Frames: {n_frames}") + "\n"
            + f"Frame Time: {frame_time}\n" + "\n".join(rows) + "\n")


ASF = """# a tiny CMU-style skeleton
:version 1.10
:name tiny
:units
  mass 1.0
  length 0.45
  angle deg
:documentation
  synthetic, for the reader tests
:root
  order TX TY TZ RX RY RZ
  axis XYZ
  position 0 0 0
  orientation 0 0 0
:bonedata
  begin
    id 1
    name lfemur
    direction 0 -1 0
    length 7
    axis 0 0 20 XYZ
    dof rx ry rz
    limits (-160.0 20.0)
           (-70.0 70.0)
           (-60.0 70.0)
  end
  begin
    id 2
    name ltibia
    direction 0 -1 0
    length 7
    axis 0 0 20 XYZ
    dof rx
    limits (-10.0 170.0)
  end
  begin
    id 3
    name lowerback
    direction 0 1 0
    length 2
    axis 0 0 0 XYZ
    dof rx ry rz
  end
:hierarchy
  begin
    root lfemur lowerback
    lfemur ltibia
  end
"""
FRAME = """{n}
root 1 17 2 0 0 0
lfemur 10 0 0
ltibia 20
lowerback 1 2 3
"""


def amc(n_frames=3, frame=FRAME):
    return "#!OML:ASF tiny.asf\n# synthetic\n:FULLY-SPECIFIED\n:DEGREES\n" + "".join(
        frame.format(n=i) for i in range(1, n_frames + 1))


def deep_bvh(depth=5000, close=True) -> str:
    """A chain of ``depth`` joints below the root (valid when ``close``; cut off otherwise)."""
    out = ["HIERARCHY", "ROOT root", "{", "OFFSET 0 0 0", "CHANNELS 3 Xposition Yposition Zposition"]
    for i in range(depth):
        out += [f"JOINT j{i}", "{", "OFFSET 0 0.01 0", "CHANNELS 0"]
    if not close:
        return "\n".join(out) + "\n"
    out += ["End Site", "{", "OFFSET 0 0.01 0", "}"]
    out += ["}"] * (depth + 1)
    out += ["MOTION", "Frames: 2", "Frame Time: 0.01", "0 0 0", "1 0 0"]
    return "\n".join(out) + "\n"


def wide_bvh(n=100_000) -> str:
    """One root with ``n`` children side by side, each with an End Site (about 11 MB at 100,000)."""
    out = ["HIERARCHY", "ROOT root", "{", "OFFSET 0 0 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    for i in range(n):
        out += [f"JOINT j{i}", "{", f"OFFSET {i % 7} 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation",
                "End Site", "{", "OFFSET 0 1 0", "}", "}"]
    out += ["}", "MOTION", "Frames: 2", "Frame Time: 0.033333"]
    out += [" ".join(["10"] * (3 * n + 3))] * 2
    return "\n".join(out) + "\n"


def deep_asf(depth=5000, cycle=False) -> str:
    """A chain of ``depth`` bones; with ``cycle`` the last bone is also made the parent of the
    first of a detached ring (b_a -> b_b -> b_a) so that the hierarchy is cyclic."""
    bones = "".join(f"  begin\n    name b{i}\n    direction 0 1 0\n    length 0.01\n    dof rx\n  end\n"
                    for i in range(depth))
    hier = "    root b0\n" + "".join(f"    b{i} b{i + 1}\n" for i in range(depth - 1))
    if cycle:
        bones += "  begin\n    name ring_a\n    direction 1 0 0\n    length 1\n  end\n"
        bones += "  begin\n    name ring_b\n    direction 1 0 0\n    length 1\n  end\n"
        hier += "@@    ring_a ring_b\n    ring_b ring_a\n"
    return (":root\n  order TX TY TZ RX RY RZ\n  axis XYZ\n  position 0 0 0\n  orientation 0 0 0\n"
            f":bonedata\n{bones}:hierarchy\n  begin\n{hier}  end\n")


def marked(text: str):
    """(text without the ``@@`` marker, 1-based line of the marker or None)."""
    lines = text.split("\n")
    for i, ln in enumerate(lines):
        if ln.startswith("@@"):
            lines[i] = ln[2:]
            return "\n".join(lines), i + 1
    return text, None


def mark_line(text: str, needle: str, nth=1) -> str:
    """Put the marker on the ``nth`` line containing ``needle``."""
    lines = text.split("\n")
    seen = 0
    for i, ln in enumerate(lines):
        if needle in ln:
            seen += 1
            if seen == nth:
                lines[i] = "@@" + ln
                return "\n".join(lines)
    raise ValueError(needle)


def replace_line(text, needle, new, nth=1):
    """Replace the ``nth`` line containing ``needle`` by ``new`` and mark it."""
    lines = text.split("\n")
    seen = 0
    for i, ln in enumerate(lines):
        if needle in ln:
            seen += 1
            if seen == nth:
                lines[i] = "@@" + new
                return "\n".join(lines)
    raise ValueError(needle)


def cases():
    """Yield (file name, bytes, expectation dict)."""
    def text(name, t, error, expected=None, line="marker"):
        t, ln = marked(t)
        yield name, t.encode("utf-8"), {"error": error, "line": ln if line == "marker" else line, "expected": expected}

    def ok(name, t, n_frames):
        yield name, t.encode("utf-8"), {"ok": True, "n_frames": n_frames}

    good = bvh()
    # --- valid files: extreme but legal -------------------------------------------------
    yield from ok("ok_one_frame.bvh", bvh(1), 1)
    yield from ok("ok_crlf_tabs_scientific.bvh",
                  bvh(2, "3.33333e-02", ["0 9.0E1 0 0 0 0 1e0 2 3 4 5 6", "0\t90\t0 0 0 0 1 2 3 4 5 6"]).replace("\n", "\r\n"), 2)
    yield from ok("tiny.asf", ASF, 1)
    yield from ok("tiny_01.amc", amc(), 3)
    yield from ok("tiny_one_frame.amc", amc(1), 1)
    # --- BVH: empty, binary, encoding ---------------------------------------------------
    yield "empty.bvh", b"", {"error": "is empty", "line": 1, "expected": "HIERARCHY"}
    yield "blank_lines.bvh", b"\n  \n\t\n", {"error": "is empty", "line": 1, "expected": "HIERARCHY"}
    rnd = random.Random(6)
    garbage = bytes(rnd.randrange(256) for _ in range(2048))
    nul = garbage.index(b"\x00")
    yield "binary_garbage.bvh", garbage, {"error": "binary file", "line": garbage[:nul].count(b"\n") + 1,
                                          "expected": "HIERARCHY"}
    latin1 = good.replace("JOINT spine", "JOINT \u00e9paule").encode("latin-1")
    yield "not_utf8.bvh", latin1, {"error": "not UTF-8", "line": 6, "expected": "UTF-8"}
    yield "utf16.bvh", good.encode("utf-16"), {"error": "binary file", "line": 1, "expected": "HIERARCHY"}
    # --- BVH: truncated ---------------------------------------------------------------
    yield from text("header_only.bvh", BVH_HEAD, "has no MOTION section", "MOTION", line=BVH_HEAD.count("\n"))
    cut = BVH_HEAD[: BVH_HEAD.index("\tJOINT leg")]
    yield from text("hierarchy_truncated.bvh", cut, "the hierarchy ends early", "JOINT, End Site or '}'",
                    line=cut.count("\n"))
    yield from text("motion_no_frames_line.bvh", BVH_HEAD + "@@MOTION\n", "ends before 'Frames'", "Frames",
                    line=BVH_HEAD.count("\n") + 1)
    half = bvh(10, rows=[ROW] * 5)
    yield from text("motion_half.bvh", mark_line(half, ROW, 5), "declares 10 frames but has 5", "10 lines")
    yield from text("frame_missing_values.bvh", replace_line(good, ROW, "0 90 0 0 0 0 1 2 3", 2),
                    "a frame has 9 values", "12 values")
    yield from text("frame_short_then_long.bvh",
                    bvh(2, rows=["@@0 90 0 0 0 0 1 2 3 4 5", "0 90 0 0 0 0 1 2 3 4 5 6 7"]),
                    "a frame has 11 values", "12 values")
    yield from text("too_many_rows.bvh", bvh(3, rows=[ROW] * 3 + ["@@" + ROW]),
                    "declares 3 frames but has 4", "3 lines")
    # --- BVH: channels ------------------------------------------------------------------
    yield from text("channel_count_7.bvh", replace_line(good, "CHANNELS 3", "\t\tCHANNELS 7 Zrotation Xrotation Yrotation"),
                    "channel count 7", "0 to 6")
    yield from text("channel_count_word.bvh", replace_line(good, "CHANNELS 3", "\t\tCHANNELS three Zrotation"),
                    "is not a whole number", "0 to 6")
    yield from text("channel_count_exceeds_names.bvh",
                    replace_line(good, "CHANNELS 3", "\t\tCHANNELS 4 Zrotation Xrotation Yrotation").replace(
                        "@@\t\tCHANNELS 4 Zrotation Xrotation Yrotation\n\t\tEnd Site",
                        "\t\tCHANNELS 4 Zrotation Xrotation Yrotation\n@@\t\tEnd Site"),
                    "CHANNELS declares 4 channels but names 3", "4 channel names")
    yield from text("unknown_channel.bvh", replace_line(good, "CHANNELS 3", "\t\tCHANNELS 3 Zrotation Wrotation Yrotation"),
                    "unknown channel 'Wrotation'", "Xposition")
    yield from text("duplicate_channel.bvh", replace_line(good, "CHANNELS 3", "\t\tCHANNELS 3 Zrotation Zrotation Yrotation"),
                    "listed twice", "each channel once")
    # --- BVH: numbers -------------------------------------------------------------------
    yield from text("non_numeric_value.bvh", replace_line(good, ROW, "0 90 0 0 0 0 1 2 abc 4 5 6", 3),
                    "value 'abc' is not a number", "numbers")
    yield from text("non_numeric_offset.bvh", replace_line(good, "OFFSET 5 -5 0", "\t\tOFFSET 5 five 0"),
                    "found 'five'", "an OFFSET value")
    yield from text("nan_value.bvh", replace_line(good, ROW, "0 90 0 0 0 0 1 2 nan 4 5 6", 2),
                    "NaN or infinite", "finite numbers")
    yield from text("inf_value.bvh", replace_line(good, ROW, "0 90 0 0 0 0 1 2 3 -inf 5 6", 1),
                    "NaN or infinite", "finite numbers")
    yield from text("overflow_value.bvh", replace_line(good, ROW, "0 90 0 0 0 0 1 2 3 1e999 5 6", 3),
                    "NaN or infinite", "finite numbers")
    yield from text("huge_offset.bvh", replace_line(good, "OFFSET 5 -5 0", "\t\tOFFSET 1e308 -5 0"),
                    "an OFFSET value is 1e308", "a magnitude of at most 1e+09")
    yield from text("huge_value.bvh", replace_line(good, ROW, "1e300 90 0 0 0 0 1 2 3 4 5 6", 2),
                    "a frame holds the value 1e+300", "a magnitude of at most 1e+09")
    yield from text("nan_offset.bvh", replace_line(good, "OFFSET 0 10 0", "\t\tOFFSET 0 NaN 0"),
                    "an OFFSET value is NaN", "a finite number")
    yield from text("frame_time_zero.bvh", replace_line(good, "Frame Time", "Frame Time: 0"),
                    "frame time is 0", "positive number of seconds")
    yield from text("frame_time_negative.bvh", replace_line(good, "Frame Time", "Frame Time: -0.0333"),
                    "frame time is -0.0333", "positive number of seconds")
    yield from text("frame_time_nan.bvh", replace_line(good, "Frame Time", "Frame Time: nan"),
                    "frame time is nan", "positive number of seconds")
    yield from text("frame_time_missing.bvh", replace_line(good, "Frame Time", ROW),
                    "found '0 90 0", "Frame Time")
    yield from text("frames_zero.bvh", bvh(0, frames_line="@@Frames: 0"), "declares 0 frames", "at least one frame")
    yield from text("frames_negative.bvh", bvh(1, frames_line="@@Frames: -4"), "declares -4 frames", "at least one frame")
    yield from text("frames_word.bvh", bvh(1, frames_line="@@Frames: many"), "frame count 'many' is not a whole number",
                    "Frames: <count>")
    yield from text("frames_huge.bvh", bvh(2, frames_line="@@Frames: 99999999999"), "declares 99999999999 frames",
                    "at most 10000000")
    yield from text("frames_many_little_data.bvh", mark_line(bvh(2, frames_line="Frames: 5000000"), ROW, 2),
                    "declares 5000000 frames but has 2", "5000000 lines")
    # --- BVH: structure -----------------------------------------------------------------
    yield from text("no_hierarchy_word.bvh", "@@" + good[len("HIERARCHY\n"):], "does not start with HIERARCHY",
                    "HIERARCHY")
    yield from text("duplicate_joint_names.bvh", replace_line(good, "JOINT leg", "\tJOINT spine"),
                    "joint name 'spine' appears twice (first on line 6)", "unique joint names")
    second_root = BVH_HEAD + "@@ROOT other\n{\n\tOFFSET 0 0 0\n\tCHANNELS 0\n}\n"
    yield from text("second_root.bvh", bvh(head=second_root), "found 'ROOT' after the hierarchy closed", "MOTION")
    yield from text("joint_in_end_site.bvh",
                    good.replace("\t\t\tOFFSET 0 10 0\n\t\t}", "\t\t\tOFFSET 0 10 0\n@@\t\t\tJOINT x\n\t\t}", 1),
                    "found 'JOINT' inside an End Site", "'}'")
    yield from text("joint_without_name.bvh", replace_line(good, "JOINT leg", "\tJOINT {").replace(
        "@@\tJOINT {", "@@\tJOINT {\n\t{\n\t\tOFFSET 5 -5 0", 0), "the joint has no name", "a joint name")
    yield from text("unbalanced_brace.bvh", bvh(head=BVH_HEAD + "@@}\n"), "found '}' after the hierarchy closed",
                    "MOTION")
    yield from text("missing_offset.bvh", replace_line(good, "OFFSET 5 -5 0", "\t\tCHANNELS 3 Zrotation Xrotation Yrotation").replace(
        "@@\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t\tCHANNELS 3", "@@\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n\t\tEnd", 0),
        "found 'CHANNELS'", "'OFFSET'")
    # --- ASF ----------------------------------------------------------------------------
    yield "asf_empty.asf", b"", {"error": "is empty", "line": 1, "expected": ":bonedata"}
    yield "asf_binary.asf", b"\x7fELF\x02\x01\x01\x00" + garbage[:200], {"error": "binary file", "line": 1,
                                                                        "expected": ":root"}
    yield "asf_not_utf8.asf", ASF.replace("synthetic, for", "synth\u00e8se, for").encode("cp1252"), {
        "error": "not UTF-8", "line": ASF[: ASF.index("synthetic, for")].count("\n") + 1, "expected": "UTF-8"}
    yield from text("asf_no_hierarchy.asf", ASF[: ASF.index(":hierarchy")], "has no :hierarchy section",
                    ":hierarchy section", line=ASF[: ASF.index(":hierarchy")].count("\n"))
    yield from text("asf_cyclic.asf", ASF.replace("    lfemur ltibia\n", "    lfemur ltibia\n@@    lowerback ltibia\n"),
                    "has two parents", "one parent per bone")
    ring = ASF.replace(":hierarchy", "  begin\n    name ring_a\n    direction 1 0 0\n    length 1\n  end\n"
                       "  begin\n    name ring_b\n    direction 1 0 0\n    length 1\n  end\n:hierarchy").replace(
        "    lfemur ltibia\n", "    lfemur ltibia\n@@    ring_a ring_b\n    ring_b ring_a\n")
    yield from text("asf_cyclic_ring.asf", ring, "cycle through ring_a, ring_b", "a tree hanging from root")
    yield from text("asf_self_parent.asf", ASF.replace("    lfemur ltibia\n", "    lfemur ltibia\n@@    ltibia ltibia\n"),
                    "has two parents", "one parent per bone")
    yield from text("asf_hierarchy_unknown_bone.asf", ASF.replace("    lfemur ltibia\n", "@@    lfemur ltibia lfoot\n"),
                    "hierarchy names 'lfoot', which is not a bone", "bones of :bonedata")
    yield from text("asf_hierarchy_not_closed.asf", mark_line(ASF[: ASF.rindex("  end")], "lfemur ltibia"),
                    "the hierarchy is not closed", "'end'")
    yield from text("asf_bad_dof.asf", replace_line(ASF, "dof rx", "    dof rx rw", 2).replace("dof rx rw\n    limits (-10.0 170.0)",
                    "dof rx rw\n    limits (-10.0 170.0)\n           (0 1)"), "dof 'rw' of ltibia", "rx, ry, rz")
    yield from text("asf_limits_count.asf", replace_line(ASF, "limits (-10.0 170.0)", "    limits (-10.0 170.0) (0 1)"),
                    "limits of ltibia give 2 pairs", "1 pair '(low high)'")
    yield from text("asf_limits_word.asf", replace_line(ASF, "limits (-10.0 170.0)", "    limits (-10.0 high)"),
                    "is not a pair of numbers", "'(low high)'")
    yield from text("asf_bone_not_closed.asf",
                    ASF.replace("    limits (-10.0 170.0)\n  end\n  begin\n", "    limits (-10.0 170.0)\n@@  begin\n"),
                    "a bone begins inside another", "'end' of the bone begun on line 27")
    yield from text("asf_direction_word.asf", replace_line(ASF, "direction 0 1 0", "    direction 0 up 0"),
                    "direction of lowerback: 'up' is not a number", "3 numbers")
    yield from text("asf_direction_short.asf", replace_line(ASF, "direction 0 1 0", "    direction 0 1"),
                    "direction of lowerback has 2 values", "3 numbers")
    yield from text("asf_length_nan.asf", replace_line(ASF, "length 2", "    length nan"),
                    "length of lowerback is nan", "finite numbers")
    yield from text("asf_length_huge.asf", replace_line(ASF, "length 2", "    length 1e200"),
                    "length of lowerback is 1e200", "a magnitude of at most 1e+09")
    yield from text("asf_length_negative.asf", replace_line(ASF, "length 2", "    length -2"),
                    "length of lowerback is -2", "at least 0")
    yield from text("asf_zero_direction.asf", replace_line(ASF, "direction 0 1 0", "    direction 0 0 0"),
                    "direction of lowerback is zero", "non-zero direction")
    yield from text("asf_duplicate_bone.asf", replace_line(ASF, "name ltibia", "    name lfemur"),
                    "bone name 'lfemur' is used twice", "unique bone names")
    yield from text("asf_bad_axis_order.asf", replace_line(ASF, "axis 0 0 0 XYZ", "    axis 0 0 0 XYQ"),
                    "axis order 'XYQ'", "'XYZ'")
    yield from text("asf_units_zero.asf", replace_line(ASF, "length 0.45", "  length 0"),
                    "units length is 0", "a positive number")
    yield from text("asf_units_angle.asf", replace_line(ASF, "angle deg", "  angle grad"),
                    "angle unit 'grad'", "'deg' or 'rad'")
    yield from text("asf_root_order.asf", replace_line(ASF, "order TX", "  order TX TY TZ RX RY RW"),
                    "root order entry 'rw'", "TX TY TZ RX RY RZ")
    yield from text("asf_unknown_bone_entry.asf", replace_line(ASF, "id 3", "    colour red"),
                    "unknown bone entry 'colour'", "id, name, direction")
    yield from text("asf_text_outside.asf", "@@hello\n" + ASF, "found 'hello' outside any section", "a keyword")
    # --- AMC (against tiny.asf, found by the subject prefix "tiny") ---------------------
    good_amc = amc()
    yield "tiny_empty.amc", b"", {"error": "has no frames", "line": 1, "expected": "a frame number"}
    yield from text("tiny_header_only.amc", amc(0), "has no frames", "a frame number", line=4)
    yield "tiny_binary.amc", garbage, {"error": "binary file", "line": garbage[:nul].count(b"\n") + 1,
                                       "expected": ":FULLY-SPECIFIED"}
    yield "tiny_not_utf8.amc", good_amc.replace("# synthetic", "# synth\u00e8se").encode("latin-1"), {
        "error": "not UTF-8", "line": 2, "expected": "UTF-8"}
    yield from text("tiny_unknown_bone.amc", replace_line(good_amc, "lowerback", "rhumerus 1 2 3", 2),
                    "bone 'rhumerus' is not in the skeleton", "a bone of the skeleton tiny.asf")
    yield from text("tiny_wrong_dof_count.amc", replace_line(good_amc, "ltibia", "ltibia 20 30", 3),
                    "bone 'ltibia' has 2 values", "1 value (dof rx)")
    yield from text("tiny_root_dof_count.amc", replace_line(good_amc, "root", "root 1 17 2 0 0", 1),
                    "bone 'root' has 5 values", "6 values (dof tx ty tz rx ry rz)")
    missing = good_amc.replace("ltibia 20\nlowerback 1 2 3\n2\n", "lowerback 1 2 3\n@@2\n")
    yield from text("tiny_missing_bone.amc", missing, "frame 1 gives no values for ltibia", "a line for every bone")
    trunc = good_amc[: good_amc.rindex("ltibia")]
    yield from text("tiny_truncated.amc", trunc, "frame 3 gives no values for ltibia, lowerback", "a line for every bone",
                    line=trunc.count("\n") + 1)
    yield from text("tiny_non_numeric.amc", replace_line(good_amc, "lfemur", "lfemur 10 ten 0", 2),
                    "value 'ten' of lfemur is not a number", "numbers")
    yield from text("tiny_nan.amc", replace_line(good_amc, "lowerback", "lowerback 1 nan 3", 3),
                    "lowerback holds NaN or infinite values", "finite numbers")
    yield from text("tiny_huge.amc", replace_line(good_amc, "root", "root 1e300 17 2 0 0 0", 3),
                    "root holds the value 1e+300", "a magnitude of at most 1e+09")
    yield from text("tiny_inf.amc", replace_line(good_amc, "root", "root 1 17 inf 0 0 0", 2),
                    "root holds NaN or infinite values", "finite numbers")
    yield from text("tiny_frame_order.amc", good_amc.replace("\n3\n", "\n@@2\n"), "frame number 2 after frame 2",
                    "a frame number above 2")
    yield from text("tiny_bone_twice.amc", replace_line(good_amc, "lowerback", "ltibia 20", 1),
                    "bone 'ltibia' appears twice in frame 1", "each bone once per frame")
    yield from text("tiny_before_frame.amc", good_amc.replace(":DEGREES\n", ":DEGREES\n@@root 0 0 0 0 0 0\n"),
                    "found 'root' before the first frame number", "a frame number")
    yield from text("tiny_keyword_late.amc", good_amc.replace("\n2\n", "\n@@:RADIANS\n2\n"),
                    "keyword ':RADIANS' after the first frame", "a bone line or a frame number")
    yield from text("tiny_frame_huge.amc", good_amc.replace("\n3\n", "\n@@10000000000000000000\n"),
                    "frame number 10000000000000000000 is too large", "below 10^12")
    yield "orphan_01.amc", good_amc.encode(), {"error": "no skeleton file beside it (tried orphan.asf, orphan_01.asf)",
                                               "line": None, "expected": "the subject's .asf"}


# --- made at test time (binary, or too big for git) -------------------------------------------


def deep_json(depth: int) -> str:
    """A sidecar whose ``params`` is nested ``depth`` lists deep."""
    return '{"params": ' + "[" * depth + "]" * depth + "}"


def deep_toml(depth: int, table: str = "joints") -> str:
    """A TOML file whose ``[table]`` holds an inline array nested ``depth`` deep."""
    return f"[{table}]\nx = " + "[" * depth + "]" * depth + "\n"


#: JSON sidecars with numbers out of range, and the message fragment each must give
JSON_NUMBERS = {
    '{"params": {"k": 1e400}}': "beyond the range of a float",
    '{"params": {"k": -1e400}}': "beyond the range of a float",
    '{"params": {"k": NaN}}': "NaN",
    '{"params": {"k": Infinity}}': "Infinity",
    '{"params": {"k": ' + "9" * 5000 + "}}": "5000-digit integer",
    '{"params": {"k": 1e308}}': "k must be in [1, 100]",
    '{"params": {"f": 5e-324}}': None,  # a legal (tiny) sparsity: runs
    '{"params": {"k": true}}': "k must be an integer",
    '{"params": {}, "inputs": [1, 2]}': "'inputs' must be an object",
    '{"params": {}, "inputs": {"a": 5}}': "'inputs' must be an object",
}

#: preset values that must be refused with the preset's key named
PRESET_NUMBERS = {"k = inf": "k must be an integer", "k = nan": "k must be an integer",
                  "alpha = inf": "alpha must be a finite number", "k = 1e400": "k must be an integer",
                  "levels = " + "9" * 5000: "not valid TOML", "f = -0.5": "f must be in"}  # presets take the CLI's ranges (f = 0 is allowed)


def bad_npz_cases(folder):
    """Write the hostile npz corpus into ``folder``; yields ``(path, message fragment)``.

    Each file is a motionviewer npz with one thing wrong: fps as a vector, 0-d names, 2-D
    parents, 0 frames, a huge header, truncated, empty, complex positions, object arrays, a
    zip bomb (a small file that would decompress to gigabytes), an entry that lies about its size.
    """
    import io
    import zipfile

    import numpy as np

    folder = Path(folder)
    pos = np.zeros((4, 3, 3))
    good = {"positions": pos, "fps": np.float64(30), "joint_names": np.array(["a", "b", "c"]),
            "parents": np.array([-1, 0, 1])}

    def npz(name, **changes):
        arrays = {k: v for k, v in {**good, **changes}.items() if v is not None}
        path = folder / name
        np.savez(path, **arrays)
        return path

    yield npz("fps_vector.npz", fps=np.array([30.0, 60.0])), "fps has dtype float64 and shape (2,)"
    yield npz("names_0d.npz", joint_names=np.array("abc")), "joint_names has dtype <U3 and shape ()"
    yield npz("parents_2d.npz", parents=np.array([[-1, 0, 1]])), "parents has dtype int64 and shape (1, 3)"
    yield npz("zero_frames.npz", positions=np.zeros((0, 3, 3))), "0 frames of 3 joints"
    yield npz("complex.npz", positions=pos + 1j), "complex"
    yield npz("no_fps.npz", fps=None), "no fps array"
    yield npz("fps_nan.npz", fps=np.float64("nan")), "fps is nan"
    yield npz("positions_2d.npz", positions=np.zeros((4, 9))), "positions have shape (4, 9)"
    yield npz("parents_float.npz", parents=np.array([-1.0, 0.0, 1.0])), "parents has dtype float64"
    yield npz("parents_cycle.npz", parents=np.array([-1, 2, 1])), "has parent 2"
    (folder / "empty.npz").write_bytes(b"")
    yield folder / "empty.npz", "not a readable npz"
    whole = npz("whole.npz").read_bytes()
    (folder / "truncated.npz").write_bytes(whole[: len(whole) // 2])
    yield folder / "truncated.npz", "not a readable npz"
    # an object array: numpy would need a pickle to read it (never allowed)
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.array([1, "x"], dtype=object), allow_pickle=True)
    yield _zip(folder / "object.npz", {**_npy(good), "joint_names.npy": buf.getvalue()}), "Object arrays cannot be loaded"
    # a header of 1 MB (numpy refuses headers beyond 10,000 bytes: a slow-parse attack)
    hdr = "{'descr': '<f8', 'fortran_order': False, 'shape': (4, 3, 3), " + " " * 1_000_000 + "}\n"
    huge = b"\x93NUMPY\x02\x00" + len(hdr).to_bytes(4, "little") + hdr.encode() + pos.tobytes()
    yield _zip(folder / "huge_header.npz", {**_npy(good), "positions.npy": huge}), "not a readable npz"
    # a header that declares far more data than the entry holds
    lie = _npy_header((10**6, 3, 3)) + pos.tobytes()
    yield _zip(folder / "shape_lie.npz", {**_npy(good), "positions.npy": lie}), "not a readable npz"
    # a zip bomb (a real one declares gigabytes); refused from the npy header, before decompressing
    yield _bomb(folder / "bomb.npz", good), "frames of 1 joints is beyond the limits"


def _npy(arrays) -> dict:
    import io

    import numpy as np

    out = {}
    for k, v in arrays.items():
        buf = io.BytesIO()
        np.lib.format.write_array(buf, np.asanyarray(v), allow_pickle=False)
        out[k + ".npy"] = buf.getvalue()
    return out


def _npy_header(shape, descr="<f8") -> bytes:
    hdr = f"{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape}, }}"
    hdr += " " * (63 - (len(hdr) + 10) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + len(hdr).to_bytes(2, "little") + hdr.encode()


def _zip(path, members: dict) -> Path:
    import zipfile

    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return path


def _bomb(path, good) -> Path:
    """An npz whose positions entry inflates to 26 MB of zeros (1.1 M frames); a real bomb is larger,
    the check (from the npy header, before any data) is the same."""
    import zipfile

    members = _npy({k: v for k, v in good.items() if k != "positions"})
    n = 3 * 1_100_000  # float64 values (26 MB): more frames than any reader accepts
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
        with zf.open("positions.npy", "w", force_zip64=True) as fh:
            fh.write(_npy_header((n // 3, 1, 3)))
            fh.write(bytes(8 * n))
    return path


def main(argv=None):
    BAD.mkdir(parents=True, exist_ok=True)
    for f in BAD.iterdir():
        if f.is_file():
            f.unlink()
    manifest = {}
    for name, data, expect in cases():
        if name in manifest:
            raise SystemExit(f"duplicate case {name}")
        if "error" in expect and expect.get("line", 0) is None and "orphan" not in name:
            raise SystemExit(f"{name}: no line marker")
        (BAD / name).write_bytes(data)
        manifest[name] = expect
    (BAD / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n")
    print(f"wrote {len(manifest)} files to {os.path.relpath(BAD)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
