"""Property-based tests of the readers: whatever the bytes, a parse either succeeds or raises the
project's MotionFormatError; valid generated clips survive the BVH write -> read round trip."""

from __future__ import annotations

import os
import string

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motionviewer.core.errors import MotionFormatError, MotionViewerError
from motionviewer.core.io import motion_from_bvh
from motionviewer.core.io.asfamc import forward_kinematics as asf_fk
from motionviewer.core.io.asfamc import parse_amc, parse_asf
from motionviewer.core.io.bvh import BvhData, forward_kinematics, format_bvh, parse_bvh

# modest example counts so the file runs in seconds; MOTIONVIEWER_FUZZ_EXAMPLES=20000 for a soak run
N_EXAMPLES = int(os.environ.get("MOTIONVIEWER_FUZZ_EXAMPLES", "150"))
FUZZ = settings(max_examples=N_EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])

SMALL_BVH = """HIERARCHY
ROOT hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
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
MOTION
Frames: 2
Frame Time: 0.0333333
0 90 0 0 0 0 1 2 3
0 91 0 10 0 0 1 2 3
"""

TINY_ASF = """:units
  length 0.45
  angle deg
:root
  order TX TY TZ RX RY RZ
  axis XYZ
  position 0 0 0
  orientation 0 0 0
:bonedata
  begin
    id 1
    name femur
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
    name tibia
    direction 0 -1 0
    length 7
    axis 0 0 20 XYZ
    dof rx
  end
:hierarchy
  begin
    root femur
    femur tibia
  end
"""
TINY_AMC = ":FULLY-SPECIFIED\n:DEGREES\n1\nroot 1 17 2 0 0 0\nfemur 10 0 0\ntibia 20\n2\nroot 1 17 3 0 5 0\nfemur 11 0 0\ntibia 25\n"
SKELETON = parse_asf(TINY_ASF)

# tokens that appear in the formats, so that mutations reach deep into the parsers
TOKENS = st.sampled_from([
    "HIERARCHY", "ROOT", "JOINT", "End", "Site", "{", "}", "OFFSET", "CHANNELS", "MOTION", "Frames:",
    "Frame", "Time:", "Xposition", "Zrotation", "6", "3", "0", "-1", "1e308", "nan", "inf", "0.0333", "\n",
    ":root", ":bonedata", ":hierarchy", "begin", "end", "name", "dof", "rx", "limits", "(-1 1)", "axis",
    "XYZ", "direction", "length", "root", "femur", "tibia", ":DEGREES", "1", "2", "#", "\r", "\t", "\x00", "\xe9",
])


def _mutate(base: str, data) -> str:
    """Replace, delete or insert a few tokens of ``base``."""
    parts = base.split(" ")
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(parts) - 1))
        op = data.draw(st.sampled_from(["replace", "delete", "insert", "cut"]))
        if op == "replace":
            parts[i] = data.draw(TOKENS)
        elif op == "delete":
            del parts[i]
            if not parts:
                parts = [""]
        elif op == "insert":
            parts.insert(i, data.draw(TOKENS))
        else:
            parts = parts[:i + 1]
    return " ".join(parts)


def _bvh_survives(data_in):
    try:
        b = parse_bvh(data_in, "fuzz.bvh")
    except MotionFormatError:
        return
    # what parses must also go through forward kinematics to a Motion, or be refused clearly
    try:
        motion_from_bvh(b)
    except MotionViewerError:
        pass


@FUZZ
@given(st.binary(max_size=600))
def test_any_bytes_to_parse_bvh(raw):
    _bvh_survives(raw)
    _bvh_survives(b"HIERARCHY\nROOT a\n{\n" + raw)


@FUZZ
@given(st.data())
def test_mutated_bvh(data):
    _bvh_survives(_mutate(SMALL_BVH, data))
    _bvh_survives(_mutate(SMALL_BVH, data).encode("utf-8", "replace"))


@FUZZ
@given(st.text(max_size=300))
def test_any_text_to_parse_bvh(text):
    _bvh_survives(text)


def _asf_survives(text):
    try:
        sk = parse_asf(text, "fuzz.asf")
    except MotionFormatError:
        return
    try:
        pos, _, _ = asf_fk(sk)
    except MotionViewerError:
        return
    assert pos.shape[1] >= 1


def _amc_survives(text, skeleton=SKELETON):
    try:
        amc = parse_amc(text, skeleton, "fuzz.amc")
    except MotionFormatError:
        return
    asf_fk(skeleton, amc)


@FUZZ
@given(st.binary(max_size=600))
def test_any_bytes_to_asf_and_amc(raw):
    _asf_survives(raw)
    _amc_survives(raw)


@FUZZ
@given(st.data())
def test_mutated_asf_and_amc(data):
    _asf_survives(_mutate(TINY_ASF, data))
    _amc_survives(_mutate(TINY_AMC, data))


# ---- round trip of valid generated clips ------------------------------------------------

NAME = st.text(string.ascii_letters + string.digits + "_", min_size=1, max_size=8)
ROT = ["Xrotation", "Yrotation", "Zrotation"]
POS = ["Xposition", "Yposition", "Zposition"]


@st.composite
def clips(draw):
    n_joints = draw(st.integers(1, 7))
    names = draw(st.lists(NAME, min_size=n_joints, max_size=n_joints, unique=True))
    # a BVH lists joints depth first, so a joint's parent is the previous joint or one of its
    # ancestors (any other order would be rewritten by the writer)
    parents = [-1]
    for j in range(1, n_joints):
        chain = [j - 1]
        while parents[chain[-1]] >= 0:
            chain.append(parents[chain[-1]])
        parents.append(draw(st.sampled_from(chain)))
    coord = st.floats(-50, 50, allow_nan=False, width=32)
    offsets = np.array([[draw(coord) for _ in range(3)] for _ in range(n_joints)])
    channels = []
    for j in range(n_joints):
        rots = draw(st.permutations(ROT))[: draw(st.integers(0 if j else 1, 3))]
        pos = list(draw(st.permutations(POS))[: draw(st.sampled_from([0, 3]) if j else st.just(3))])
        chans = pos + rots
        chans = draw(st.permutations(chans)) if draw(st.booleans()) else chans
        channels.append(tuple(chans))
    n_frames = draw(st.integers(1, 5))
    n_channels = sum(len(c) for c in channels)
    values = np.array(draw(st.lists(st.floats(-180, 180, allow_nan=False, width=32),
                                    min_size=n_frames * n_channels, max_size=n_frames * n_channels)),
                      dtype=float).reshape(n_frames, n_channels)
    end_sites = [(j, np.array([draw(coord) for _ in range(3)])) for j in range(n_joints) if draw(st.booleans())]
    frame_time = draw(st.sampled_from([1 / 24, 1 / 30, 1 / 60, 1 / 120, 0.01]))
    return BvhData(names, parents, offsets, channels, end_sites, frame_time, values)


@settings(max_examples=max(120, N_EXAMPLES // 10), deadline=None)
@given(clips())
def test_round_trip_format_parse_fk(clip):
    again = parse_bvh(format_bvh(clip, precision=6))
    assert again.names == clip.names and again.parents == clip.parents
    assert again.channels == [tuple(c) for c in clip.channels]
    assert again.fps == pytest.approx(clip.fps, rel=1e-6)
    want, _ = forward_kinematics(clip)
    got, _ = forward_kinematics(again)
    # the writer adds a zero End Site to leaves without one: compare joints and the clip's own sites
    n = len(clip.names) + len(clip.end_sites)
    assert got.shape[1] >= n
    # 6 decimals of angles on chains of up to 7 bones of up to ~90 units: 1e-3 is generous
    np.testing.assert_allclose(got[:, : len(clip.names)], want[:, : len(clip.names)], atol=1e-3)
    got_sites = [(p, o) for p, o in again.end_sites]
    for p, off in clip.end_sites:
        assert any(q == p and np.allclose(o, off, atol=1e-5) for q, o in got_sites), (p, off)


def test_mutated_real_cmu_files(shared_data):
    """Mutations of the real CMU skeleton and of the first frames of its take."""
    from motionviewer.core.io.asfamc import read_asf

    d = shared_data / "cmu-asf-amc"
    asf_text = (d / "01.asf").read_text()
    skeleton = read_asf(d / "01.asf")
    lines = (d / "01_01.amc").read_text().split("\n")
    amc_text = "\n".join(lines[: 4 + 3 * 30])  # header and three frames

    @FUZZ
    @given(st.data())
    def check(data):
        _asf_survives(_mutate(asf_text, data))
        _amc_survives(_mutate(amc_text, data), skeleton)

    check()
