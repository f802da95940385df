"""Hostile inputs, part two (issue 15): readers of the small files (sidecars, mappings, presets,
npz) refuse FIFOs, devices, deep nesting and numbers out of range with one line and exit 2; the
documented parameter ranges never end in a traceback; absurd frame times are refused in seconds."""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import numpy as np
import pytest

from motionviewer.cli import main
from motionviewer.core.errors import MotionFormatError, MotionViewerError

DATA = Path(__file__).resolve().parent / "data"


def _generator():
    spec = importlib.util.spec_from_file_location("make_bad_inputs", DATA / "make_bad_inputs.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


GEN = _generator()


def run_cli(capsys, *args):
    """(exit status, stdout, stderr) of the CLI run in-process."""
    rc = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return rc, out, err


def assert_one_line_error(rc, err, fragment=None):
    assert rc == 2, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    if fragment:
        assert fragment in err, err


PAIR = ("demo:neutral", "demo:limp-left")


@pytest.mark.parametrize("text", sorted(GEN.JSON_NUMBERS))
def test_sidecar_numbers_out_of_range(tmp_path, capsys, text):
    f = tmp_path / "p.json"
    f.write_text(text)
    rc, out, err = run_cli(capsys, "synth", *PAIR, "--params", f, "-k", "2", "--max-iter", "3") if \
        GEN.JSON_NUMBERS[text] is None else run_cli(capsys, "synth", *PAIR, "--params", f)
    if GEN.JSON_NUMBERS[text] is None:
        assert rc == 0, err
    else:
        assert_one_line_error(rc, err, GEN.JSON_NUMBERS[text])


@pytest.mark.parametrize("option", ["--params", "--mapping"])
@pytest.mark.parametrize("kind", ["fifo", "dev_zero", "deep", "not_utf8", "directory", "huge"])
def test_small_file_readers_refuse_hostile_files(tmp_path, capsys, option, kind):
    f = tmp_path / ("x.json" if option == "--params" else "x.toml")
    if kind == "fifo":
        os.mkfifo(f)  # would block open() forever
    elif kind == "dev_zero":
        f = Path("/dev/zero")  # would be read until memory runs out
    elif kind == "deep":
        f.write_text(GEN.deep_json(100_000) if option == "--params" else GEN.deep_toml(100_000))
    elif kind == "not_utf8":
        f.write_bytes(b"\xff\xfe{")
    elif kind == "directory":
        f.mkdir()
    else:
        with open(f, "wb") as fh:
            fh.truncate(64 * 2**20)  # sparse: 64 MiB on paper, nothing on disk
    rc, out, err = run_cli(capsys, "synth", *PAIR, option, f)
    fragment = {"fifo": "not a regular file", "dev_zero": "not a regular file", "deep": "nested more than",
                "not_utf8": "not UTF-8", "directory": "is a directory", "huge": "larger than"}[kind]
    assert_one_line_error(rc, err, fragment)


@pytest.fixture()
def presets(tmp_path, monkeypatch):
    """Point the demo presets at a file of the test's own."""
    from motionviewer.demos import presets as presets_module

    path = tmp_path / "demos.toml"
    monkeypatch.setattr(presets_module, "presets_path", lambda: path)
    return path


GOOD_PRESET = '[presets.good]\na = "demo:neutral"\nb = "demo:limp-left"\ndescription = "fine"\n'


@pytest.mark.parametrize("value", sorted(GEN.PRESET_NUMBERS))
def test_preset_numbers_out_of_range_break_only_that_preset(presets, capsys, value):
    presets.write_text(GOOD_PRESET + f'[presets.bad]\na = "demo:neutral"\nb = "demo:limp-left"\n{value}\n')
    rc, out, err = run_cli(capsys, "demo", "bad", "--check")
    assert_one_line_error(rc, err, GEN.PRESET_NUMBERS[value])
    if "TOML" not in GEN.PRESET_NUMBERS[value]:  # the file parses: the other preset still works
        assert run_cli(capsys, "demo", "good", "--check")[0] == 0
        rc, out, err = run_cli(capsys, "demo", "--list")
        assert rc == 0 and "good" in out and "skipped a preset" in err


def test_a_broken_presets_file_does_not_break_the_guided_demos(presets, capsys):
    presets.write_text(GEN.deep_toml(100_000, "presets"))
    rc, out, err = run_cli(capsys, "demo", "--list")
    assert rc == 0 and "guided demos" in out and "nested more than" in err
    rc, out, err = run_cli(capsys, "demo", "dtw", "--check")
    assert rc == 0, err
    assert_one_line_error(*run_cli(capsys, "demo", "paper", "--check")[::2], "nested more than")


def test_escape_codes_in_presets_are_not_printed_raw(presets, capsys):
    presets.write_text('[presets.good]\na = "demo:neutral"\nb = "demo:limp-left"\n'
                       'description = "x \\u001b[2J\\u001b]0;pwned\\u0007 y"\n'
                       '[presets."evil\\u001b[31m"]\na = "demo:neutral"\nb = "demo:limp-left"\n')
    rc, out, err = run_cli(capsys, "demo", "--list")
    assert rc == 0
    assert "\x1b" not in out + err and "\x07" not in out + err
    assert "\\x1b[2J" in out and "control characters" in err


@pytest.mark.parametrize("seed", ["9" * 5000, "1e400", "-1", "inf", "2147483648"])
def test_huge_demo_seeds(capsys, seed):
    rc, out, err = run_cli(capsys, "info", f"demo:neutral?seed={seed}")
    assert_one_line_error(rc, err, "seed must be")
    assert len(err) < 300


@pytest.mark.parametrize("cmd", [["synth", *PAIR, "-k", "100", "-f", "1"], ["decompose", "demo:neutral", "-k", "100", "-f", "1"],
                                 ["sweep", *PAIR, "--param", "k", "--values", "99,100", "-f", "1"],
                                 ["sweep", *PAIR, "--param", "f", "--values", "0,5e-324,1", "-k", "3"]])
def test_documented_ranges_never_end_in_a_traceback(capsys, cmd):
    rc, out, err = run_cli(capsys, *cmd)
    assert rc == 0, err


def _bvh_with(tmp_path, name, n_frames, frame_time):
    from motionviewer.core.gait import generate
    from motionviewer.core.io.bvh import format_bvh

    bvh = generate("neutral", duration=max(1.0, n_frames / 30))
    bvh.motion = bvh.motion[:n_frames]
    bvh.frame_time = frame_time
    path = tmp_path / name
    path.write_text(format_bvh(bvh).replace(f"Frame Time: {frame_time:.8f}", f"Frame Time: {frame_time!r}"))
    return path


def test_fewer_frames_than_k(tmp_path, capsys):
    short = _bvh_with(tmp_path, "short.bvh", 6, 1 / 30)
    rc, out, err = run_cli(capsys, "synth", short, "demo:limp-left", "-k", "10", "--out", tmp_path / "o.npz")
    assert rc == 0, err
    assert (tmp_path / "o.npz").exists()


@pytest.mark.parametrize("frame_time,fragment", [(1e-9, "a single frame"), (1000.0, "more than the 1,000,000"),
                                                 (1e6, "more than the 1,000,000")])
def test_absurd_frame_times_are_refused_quickly(tmp_path, capsys, frame_time, fragment):
    clip = _bvh_with(tmp_path, "odd.bvh", 195, frame_time)
    rc, out, err = run_cli(capsys, "synth", clip, "demo:limp-left")
    assert_one_line_error(rc, err, fragment)


def test_resampling_a_fast_clip_keeps_the_signal():
    """The box pre-filter for large rate ratios (here 1000 -> 30 fps) keeps a slow signal."""
    from motionviewer.core.motion import Motion
    from motionviewer.core.preprocess import resample

    t = np.arange(5000) / 1000.0
    pos = np.zeros((5000, 1, 3))
    pos[:, 0, 1] = np.sin(2 * np.pi * 0.5 * t)
    out = resample(Motion(pos, 1000.0, ("root",), (-1,), "fast"), 30.0)
    t_new = np.arange(out.n_frames) / 30.0
    assert out.n_frames == 150
    assert np.abs(out.positions[:, 0, 1] - np.sin(2 * np.pi * 0.5 * t_new)).max() < 0.02


def test_npz_corpus(tmp_path):
    from motionviewer.core.io.positions import read_npz

    cases = list(GEN.bad_npz_cases(tmp_path))
    assert len(cases) >= 16
    for path, fragment in cases:
        with pytest.raises(MotionFormatError) as info:
            read_npz(str(path))
        assert fragment in str(info.value) and "\n" not in str(info.value), (path.name, str(info.value))
    m = read_npz(str(tmp_path / "whole.npz"))
    assert m.n_frames == 4 and m.joint_names == ("a", "b", "c")
    os.mkfifo(tmp_path / "fifo.npz")  # would block zipfile's open
    with pytest.raises(MotionFormatError, match="not a regular file"):
        read_npz(str(tmp_path / "fifo.npz"))
    (tmp_path / "whole.npz.json").write_text(GEN.deep_json(100_000))  # a sidecar beside it: ignored
    assert read_npz(str(tmp_path / "whole.npz")).meta["sidecar"] is None


@pytest.mark.parametrize("name", ["complex.npz", "truncated.npz", "fps_vector.npz"])
def test_npz_through_convert(npz_corpus, tmp_path, capsys, name):
    rc, out, err = run_cli(capsys, "convert", npz_corpus / name, tmp_path / "o.csv")
    assert_one_line_error(rc, err)
    assert not (tmp_path / "o.csv").exists()


@pytest.fixture(scope="module")
def npz_corpus(tmp_path_factory):
    d = tmp_path_factory.mktemp("npz")
    list(GEN.bad_npz_cases(d))
    return d


def test_data_dir_of_an_unknown_user(capsys, monkeypatch):
    monkeypatch.setenv("MOTIONVIEWER_DATA_DIR", "~nosuchuser-xyz/x")
    rc, out, err = run_cli(capsys, "data", "list")
    assert_one_line_error(rc, err, "nosuchuser")


def test_check_range_overflow():
    from motionviewer.core.errors import ParameterError, check_range

    for v in (float("inf"), float("nan"), 1e400):
        with pytest.raises(ParameterError):
            check_range("k", v, 1, 100, integer=True)
    with pytest.raises(MotionViewerError):
        check_range("seed", 10**5000, 0, 10)


@pytest.mark.parametrize("kind", ["fifo", "dev_zero"])
def test_settings_file_that_is_not_a_file(tmp_path, kind):
    import subprocess
    import sys

    pytest.importorskip("qtpy")
    path = tmp_path / "s.ini"
    if kind == "fifo":
        os.mkfifo(path)
    else:
        path = "/dev/zero"
    env = dict(os.environ, MOTIONVIEWER_SETTINGS=str(path))
    r = subprocess.run([sys.executable, "-m", "motionviewer", "demo", "paper", "--screenshot", str(tmp_path / "x.png")],
                       env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "not a regular file" in r.stderr and "Traceback" not in r.stderr, r.stderr


_VIEWER = """
import sys
from types import SimpleNamespace
from motionviewer.gui import menus, settings
menus.refresh_recent = lambda w: None  # no window: only the settings logic
w = SimpleNamespace(settings=settings.make_settings())
settings.recent(w.settings)  # the viewer has read its settings at start-up
print("ready", flush=True)
sys.stdin.readline()
settings.add_recent(w, sys.argv[1])
"""


def test_two_viewers_sharing_one_settings_file_keep_each_others_recent_files(tmp_path):
    """Viewer 1 starts, viewer 2 opens b.bvh and quits, then viewer 1 opens a.bvh: both stay in
    the recent files (the second writer used to overwrite the list from its stale cache)."""
    import subprocess
    import sys

    pytest.importorskip("qtpy")
    ini = tmp_path / "settings.ini"
    env = dict(os.environ, MOTIONVIEWER_SETTINGS=str(ini), QT_QPA_PLATFORM="offscreen")
    first = subprocess.Popen([sys.executable, "-c", _VIEWER, "a.bvh"], env=env, stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True)
    assert first.stdout.readline().strip() == "ready"
    subprocess.run([sys.executable, "-c", _VIEWER, "b.bvh"], env=env, input="\n", text=True, check=True,
                   capture_output=True, timeout=120)
    first.communicate("\n", timeout=120)
    assert first.returncode == 0
    from qtpy import QtCore

    s = QtCore.QSettings(str(ini), QtCore.QSettings.Format.IniFormat)
    import json

    assert json.loads(s.value("recent", "[]", type=str))[:2] == ["a.bvh", "b.bvh"]


_BUSY_VIEWER = """
import json, sys, time
from types import SimpleNamespace
from motionviewer.gui import menus, settings
menus.refresh_recent = lambda w: None  # no window: only the settings logic
w = SimpleNamespace(settings=settings.make_settings())
print("ready", flush=True)
sys.stdin.readline()
out = []
for i in range(int(sys.argv[2])):
    t0 = time.time()
    settings.add_recent(w, f"{sys.argv[1]}-{i}")
    out.append((f"{sys.argv[1]}-{i}", t0, time.time(), settings.recent(w.settings)))
print(json.dumps(out), flush=True)
"""


def test_two_busy_viewers_on_one_settings_file_lose_no_recent_file(tmp_path):
    """Two processes add 150 recent files each at full speed: every list read back holds each
    entry that fewer than 10 writes can have pushed out (without a lock around the re-read and
    the write, 8 to 70 entries of such a run were lost)."""
    import json
    import subprocess
    import sys

    pytest.importorskip("qtpy")
    env = dict(os.environ, MOTIONVIEWER_SETTINGS=str(tmp_path / "settings.ini"), QT_QPA_PLATFORM="offscreen")
    procs = [subprocess.Popen([sys.executable, "-c", _BUSY_VIEWER, name, "150"], env=env, stdin=subprocess.PIPE,
                              stdout=subprocess.PIPE, text=True) for name in "AB"]
    for p in procs:
        assert p.stdout.readline().strip() == "ready"
    for p in procs:
        p.stdin.write("\n")
        p.stdin.flush()
    records = [r for p in procs for r in json.loads(p.communicate(timeout=120)[0])]
    t0 = np.array([r[1] for r in records])
    t1 = np.array([r[2] for r in records])
    lost = set()
    for i, (spec, *_) in enumerate(records):
        # writes that may have been put after this one, and for each later write how many began
        # before it ended: with fewer than 10 the entry must still be in that write's list
        later = np.sort(t0[t1 > t0[i]])
        pushes = np.searchsorted(later, t1) - 1
        lost |= {spec for j in np.flatnonzero((t0 > t1[i]) & (pushes < 10)) if spec not in records[j][3]}
    assert not lost, sorted(lost)


def test_a_mapping_that_uses_a_joint_twice_is_refused(tmp_path, capsys):
    f = tmp_path / "m.toml"
    f.write_text('[joints]\nl_knee = "l_ankle"\nl_ankle = "l_ankle"\n')
    rc, out, err = run_cli(capsys, "synth", *PAIR, "--mapping", f)
    assert_one_line_error(rc, err, "puts joint 'l_ankle' in l_knee and l_ankle")


def test_a_mapping_that_swaps_hip_and_knee_is_warned(caplog):
    import logging

    from motionviewer.core.skeleton import find_mapping
    from motionviewer.sources import open_motion

    m = open_motion("demo:neutral")
    with caplog.at_level(logging.WARNING):
        mapping = find_mapping(m, user={"l_hip": "l_knee", "l_knee": "l_hip"})
    assert mapping.slots["l_hip"] == "l_knee"
    text = caplog.text
    assert "l_knee ('l_hip') is not below l_hip ('l_knee')" in text and "swapped" in text
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        find_mapping(m, user={"l_hip": "l_hip"})  # a right mapping says nothing
    assert "mapping:" not in caplog.text
