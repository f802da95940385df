"""Outputs never replace inputs; a motion and its sidecar are replaced together; killed runs leave
nothing the next write does not clean (issue 15, data loss)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from motionviewer.core.errors import MotionViewerError
from motionviewer.core.io import atomic
from motionviewer.core.io.atomic import atomic_path, atomic_paths, check_outputs


def _mv(*args, cwd):
    return subprocess.run([sys.executable, "-m", "motionviewer", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def clips(tmp_path_factory):
    d = tmp_path_factory.mktemp("clips")
    for name, spec in (("a.bvh", "demo:neutral"), ("b.bvh", "demo:limp-left")):
        assert _mv("demo", "--bvh", spec, name, cwd=d).returncode == 0
    return d


def _digest(path):
    return path.read_bytes()


@pytest.mark.parametrize("out", ["a.bvh", "b.bvh", "./sub/../a.bvh", "sym.bvh", "hard.bvh"])
def test_synth_out_never_replaces_an_input(clips, tmp_path, out):
    for n in ("a.bvh", "b.bvh"):
        (tmp_path / n).write_bytes((clips / n).read_bytes())
    (tmp_path / "sub").mkdir()
    (tmp_path / "sym.bvh").symlink_to("a.bvh")
    os.link(tmp_path / "a.bvh", tmp_path / "hard.bvh")
    before = _digest(tmp_path / "a.bvh"), _digest(tmp_path / "b.bvh")
    r = _mv("synth", "a.bvh", "b.bvh", "--out", out, "-k", "3", cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert "would replace the input" in r.stderr and "Traceback" not in r.stderr
    assert (_digest(tmp_path / "a.bvh"), _digest(tmp_path / "b.bvh")) == before


def test_convert_refuses_a_symlink_to_its_output(clips, tmp_path):
    (tmp_path / "c.bvh").write_bytes((clips / "a.bvh").read_bytes())
    (tmp_path / "sym.bvh").symlink_to("c.bvh")
    before = _digest(tmp_path / "c.bvh")
    r = _mv("convert", "sym.bvh", "c.bvh", "--canonical", cwd=tmp_path)
    assert r.returncode == 2 and "would replace the input" in r.stderr
    assert _digest(tmp_path / "c.bvh") == before


def test_sidecar_that_cannot_be_written_leaves_the_old_motion(clips, tmp_path, monkeypatch):
    from motionviewer.core.io.export import save_motion
    from motionviewer.sources import open_motion

    m = open_motion(str(clips / "a.bvh"))
    out = tmp_path / "o.npz"
    save_motion(m, out, sidecar={"v": 1})
    old = _digest(out), _digest(tmp_path / "o.npz.json")
    real = os.replace

    def failing(src, dst):
        if str(dst).endswith(".json"):
            raise PermissionError(1, "Operation not permitted", str(dst))
        return real(src, dst)

    monkeypatch.setattr(atomic.os, "replace", failing)
    with pytest.raises(PermissionError):
        save_motion(m.with_positions(m.positions + 1.0), out, sidecar={"v": 2})
    monkeypatch.setattr(atomic.os, "replace", real)
    assert (_digest(out), _digest(tmp_path / "o.npz.json")) == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.npz", "o.npz.json"]


def test_sidecar_folder_in_the_way_is_refused_before_writing(clips, tmp_path):
    (tmp_path / "o.bvh.json").mkdir()
    r = _mv("synth", clips / "a.bvh", clips / "b.bvh", "--out", "o.bvh", "-k", "3", cwd=tmp_path)
    assert r.returncode == 2 and "is a directory" in r.stderr
    assert not (tmp_path / "o.bvh").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o.bvh.json"]


def test_atomic_paths_all_or_nothing(tmp_path):
    a, b = tmp_path / "x.txt", tmp_path / "x.txt.json"
    a.write_text("old a")
    with pytest.raises(RuntimeError):
        with atomic_paths([a, b]) as (ta, tb):
            open(ta, "w").write("new a")
            raise RuntimeError("writer failed")
    assert a.read_text() == "old a" and not b.exists()
    with atomic_paths([a, b]) as (ta, tb):
        open(ta, "w").write("new a")
        open(tb, "w").write("new b")
    assert a.read_text() == "new a" and b.read_text() == "new b"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.txt", "x.txt.json"]


def test_stale_temporaries_of_dead_processes_are_removed_by_the_next_write(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".walk.bvh.{dead.pid}-abcd1234.part.bvh"
    stale.write_bytes(b"x" * 1000)
    old_style = tmp_path / ".walk.bvh.k2j3h4g5.part.bvh"
    old_style.write_bytes(b"y")
    os.utime(old_style, (time.time() - 7200, time.time() - 7200))
    alive = tmp_path / f".walk.bvh.{os.getppid()}-abcd1234.part.bvh"  # a live process: kept
    alive.write_bytes(b"z")
    other = tmp_path / f".other.bvh.{dead.pid}-abcd1234.part.bvh"  # another target: kept
    other.write_bytes(b"w")
    atomic.atomic_write_text(tmp_path / "walk.bvh", "new")
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == sorted(["walk.bvh", alive.name, other.name])


def test_sigterm_during_a_write_leaves_nothing(tmp_path):
    code = ("from motionviewer.cli import _exit_on_sigterm; _exit_on_sigterm()\n"
            "import time\nfrom motionviewer.core.io.atomic import atomic_path\n"
            "with atomic_path('x.bvh') as t:\n    open(t, 'w').write('partial')\n"
            "    print('ready', flush=True)\n    time.sleep(60)\n")
    p = subprocess.Popen([sys.executable, "-c", code], cwd=tmp_path, stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "ready"
    p.send_signal(signal.SIGTERM)
    assert p.wait(30) == 128 + signal.SIGTERM
    assert list(tmp_path.iterdir()) == []


def test_check_outputs_directory_and_named_inputs(tmp_path):
    (tmp_path / "d").mkdir()
    with pytest.raises(MotionViewerError, match="is a directory"):
        check_outputs([tmp_path / "d"], [])
    check_outputs([tmp_path / "new.bvh"], ["demo:neutral", None])  # names are not files
