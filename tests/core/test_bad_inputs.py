"""Every file of the bad-input corpus (tests/data/bad, written by tests/data/make_bad_inputs.py)
gives a MotionFormatError naming the file, the line and what was expected; the extreme but valid
ones load. Cases that cannot live in git (a directory, a FIFO, a broken link, an unreadable file,
5,000-deep hierarchies) are made here at test time."""

from __future__ import annotations

import builtins
import importlib.util
import json
import os
from pathlib import Path

import numpy as np
import pytest

from motionviewer.core.errors import MotionFormatError
from motionviewer.core.io import load_motion
from motionviewer.core.io.asfamc import parse_asf, read_asf
from motionviewer.core.io.bvh import parse_bvh, read_bvh

DATA = Path(__file__).resolve().parents[1] / "data"
BAD = DATA / "bad"
MANIFEST = json.loads((BAD / "manifest.json").read_text())
ERRORS = sorted(k for k, v in MANIFEST.items() if "error" in v)
OKS = sorted(k for k, v in MANIFEST.items() if v.get("ok"))


def _generator():
    spec = importlib.util.spec_from_file_location("make_bad_inputs", DATA / "make_bad_inputs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_corpus_is_what_the_generator_writes():
    """The committed corpus is exactly the generator's output (nobody hand-edited a file)."""
    gen = _generator()
    for name, data, expect in gen.cases():
        assert (BAD / name).read_bytes() == data, name
        assert MANIFEST[name] == json.loads(json.dumps(expect)), name
    assert len(MANIFEST) >= 80


@pytest.mark.parametrize("name", ERRORS)
def test_bad_file_gives_a_located_error(name):
    expect = MANIFEST[name]
    path = BAD / name
    with pytest.raises(MotionFormatError) as info:
        load_motion(path)
    err = info.value
    assert expect["error"] in err.message, str(err)
    assert err.path is not None and Path(err.path).name == path.name, str(err)
    assert err.line == expect["line"], str(err)
    if expect["expected"]:
        assert err.expected and expect["expected"] in err.expected, str(err)
    # the one-line message carries all three facts
    text = str(err)
    assert "\n" not in text and path.name in text
    if err.line is not None:
        assert f":{err.line}:" in text


@pytest.mark.parametrize("name", OKS)
def test_extreme_but_valid_file_loads(name):
    m = load_motion(BAD / name)
    assert m.n_frames == MANIFEST[name]["n_frames"]
    assert np.all(np.isfinite(m.positions))


def test_one_frame_bvh_is_valid():
    b = read_bvh(BAD / "ok_one_frame.bvh")
    assert b.n_frames == 1 and b.fps == pytest.approx(30.0, rel=1e-5)


def test_directory(tmp_path):
    d = tmp_path / "walk.bvh"
    d.mkdir()
    for f in (read_bvh, load_motion):
        with pytest.raises(MotionFormatError, match="is a directory"):
            f(d)
    (tmp_path / "s.amc").mkdir()
    with pytest.raises(MotionFormatError, match="is a directory"):
        load_motion(tmp_path / "s.amc")


def test_missing_file_and_broken_link(tmp_path):
    with pytest.raises(MotionFormatError, match="no such file"):
        read_bvh(tmp_path / "nothing.bvh")
    link = tmp_path / "broken.bvh"
    link.symlink_to(tmp_path / "gone.bvh")
    with pytest.raises(MotionFormatError, match="broken symbolic link"):
        load_motion(link)
    with pytest.raises(MotionFormatError, match="no such file"):
        load_motion(tmp_path / "01_01.amc")


def test_fifo_is_refused_without_blocking(tmp_path):
    """A named pipe would block ``open`` forever; the reader refuses it from its stat."""
    fifo = tmp_path / "pipe.bvh"
    os.mkfifo(fifo)
    with pytest.raises(MotionFormatError, match="not a regular file"):
        load_motion(fifo)
    asf = tmp_path / "pipe.asf"
    os.mkfifo(asf)
    with pytest.raises(MotionFormatError, match="not a regular file"):
        read_asf(asf)


def test_unreadable_file(tmp_path, monkeypatch):
    path = tmp_path / "locked.bvh"
    path.write_bytes((BAD / "ok_one_frame.bvh").read_bytes())
    path.chmod(0)
    try:
        if os.access(path, os.R_OK):
            # root reads through chmod 000: make open itself fail the way it does for a user
            real_open = builtins.open

            def denying_open(file, *args, **kwargs):
                if os.fspath(file) == str(path):
                    raise PermissionError(13, "Permission denied", str(path))
                return real_open(file, *args, **kwargs)

            monkeypatch.setattr(builtins, "open", denying_open)
        with pytest.raises(MotionFormatError, match="permission denied") as info:
            load_motion(path)
        assert info.value.path == str(path)
    finally:
        path.chmod(0o644)


def test_deep_bvh_loads_without_recursion_error():
    gen = _generator()
    b = parse_bvh(gen.deep_bvh(5000))
    assert len(b.names) == 5001 and b.n_frames == 2
    from motionviewer.core.io.bvh import forward_kinematics, format_bvh

    pos, _ = forward_kinematics(b)
    assert pos[0, -1, 1] == pytest.approx(5001 * 0.01)
    again = parse_bvh(format_bvh(b))  # the writer is not recursive either
    assert again.names == b.names


def test_deep_bvh_cut_off_is_located():
    gen = _generator()
    text = gen.deep_bvh(5000, close=False)
    with pytest.raises(MotionFormatError, match="the hierarchy ends early") as info:
        parse_bvh(text, "deep.bvh")
    assert info.value.line == text.count("\n")


def test_deep_and_cyclic_asf():
    gen = _generator()
    sk = parse_asf(gen.deep_asf(5000))
    assert len(sk.order) == 5000
    text, line = gen.marked(gen.deep_asf(50, cycle=True))
    with pytest.raises(MotionFormatError, match="cycle through ring_a, ring_b") as info:
        parse_asf(text, "ring.asf")
    assert info.value.line == line
