"""The streamed BVH reader (issues 14 and 15): same values whatever the chunking, bounded
memory, hierarchies that are very deep or very wide, and frame data that cannot fit refused."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from motionviewer.core.errors import MotionFormatError
from motionviewer.core.io import bvh as bvh_mod
from motionviewer.core.io import load_motion
from motionviewer.core.io.bvh import forward_kinematics, joint_positions, parse_bvh, read_bvh

HEAD = """HIERARCHY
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
"""


def clip(n, newline="\n", seed=0):
    rng = np.random.default_rng(seed)
    values = rng.uniform(-90, 90, (n, 9))
    rows = [" ".join(f"{v:.5f}" for v in r) for r in values]
    text = HEAD + f"Frames: {n}\nFrame Time: 0.0333333\n" + "\n".join(rows) + "\n"
    return text.replace("\n", newline), values


@pytest.mark.parametrize("newline", ["\n", "\r\n", "\r"])
@pytest.mark.parametrize("chunk", [7, 64, 4096])
def test_chunking_does_not_change_the_values(monkeypatch, newline, chunk):
    text, values = clip(300, newline)
    monkeypatch.setattr(bvh_mod, "_CHUNK", chunk)
    b = parse_bvh(text.encode())
    np.testing.assert_allclose(b.motion, np.round(values, 5), atol=1e-9)


def test_errors_keep_their_line_across_chunks(monkeypatch):
    text, _ = clip(300)
    lines = text.split("\n")
    first = lines.index("Frame Time: 0.0333333") + 2  # 1-based line of frame 1
    lines[first - 1 + 250] = lines[first - 1 + 250].replace(" ", " abc ", 1)
    monkeypatch.setattr(bvh_mod, "_CHUNK", 100)
    with pytest.raises(MotionFormatError) as info:
        parse_bvh("\n".join(lines).encode())
    assert info.value.line == first + 250


def test_positions_match_the_full_kinematics():
    text, _ = clip(1000)
    b = parse_bvh(text)
    pos, rot = forward_kinematics(b)
    np.testing.assert_allclose(joint_positions(b, [0]), pos, atol=1e-12)
    # world rotations are orthonormal
    np.testing.assert_allclose(rot @ np.swapaxes(rot, -1, -2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-12)


def test_peak_memory_within_three_times_the_frame_data(tmp_path):
    n = 150_000  # large enough that the reader's fixed buffers (a 256 KiB chunk) do not count
    text, _ = clip(n)
    path = tmp_path / "long.bvh"
    path.write_text(text)
    tracemalloc.start()
    try:
        m = load_motion(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    frame_data = n * 9 * 8
    assert m.n_frames == n
    assert peak < 3 * frame_data, peak / frame_data


def test_frame_data_that_cannot_fit_is_refused(monkeypatch):
    monkeypatch.setattr(bvh_mod, "memory_budget", lambda: 10**6)
    text, _ = clip(20_000)
    with pytest.raises(MotionFormatError, match="GiB with their positions") as info:
        parse_bvh(text)
    assert "half the memory available" in str(info.value)


def test_wide_and_deep_hierarchies(tmp_path):
    """20,000 joints side by side and a 20,000-deep chain: no per-joint list search, no recursion
    (the 100,000-joint figures are in docs/reliability.md)."""
    from motionviewer.core.gait import generate  # noqa: F401 - only to keep the import cost out of the timing

    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("mbi", Path(__file__).resolve().parents[1] / "data" / "make_bad_inputs.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    wide = tmp_path / "wide.bvh"
    wide.write_text(gen.wide_bvh(20_000))
    b = read_bvh(wide)
    assert len(b.names) == 20_001
    pos = joint_positions(b, range(len(b.end_sites)))
    assert pos.shape == (2, 40_001, 3) and np.isfinite(pos).all()
    deep = parse_bvh(gen.deep_bvh(20_000))
    assert joint_positions(deep, [0])[0, -1, 1] == pytest.approx(20_001 * 0.01)
