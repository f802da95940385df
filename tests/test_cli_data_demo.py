"""``motionviewer data ...`` and ``motionviewer demo ...`` on the command line."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from motionviewer.cli import main
from motionviewer.core.gait import STYLES
from motionviewer.demos.presets import load_presets

FOLDERS = {"bandai": "bandai-walks", "cmu142": "cmu-142"}


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_demo_list_shows_every_style_and_preset(capsys):
    code, out, err = run(capsys, "demo", "--list")
    assert code == 0 and err == ""
    for style in STYLES:
        assert f"demo:{style}" in out
    for name, preset in load_presets().items():
        assert name in out and preset.a in out
    assert "seed in [0, 2147483647]" in out


def test_demo_list_from_a_fresh_process():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.run([sys.executable, "-m", "motionviewer", "demo", "--list"], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "demo:limp-left" in proc.stdout and "paper" in proc.stdout


def test_demo_preset_check_opens_both_clips(capsys):
    code, out, err = run(capsys, "demo", "paper", "--check")
    assert code == 0, err
    assert "demo:neutral (240 frames at 30 fps) vs demo:limp-left (240 frames at 30 fps)" in out
    assert "alpha=0.5, k=10, f=0.1" in out


def test_demo_errors_are_one_line(capsys):
    code, out, err = run(capsys, "demo", "nosuch")
    assert code == 2 and err.count("\n") == 1
    assert "unknown preset or demo 'nosuch'" in err and "paper" in err and "sparsity" in err
    code, out, err = run(capsys, "demo")
    assert code == 2 and "name a preset or guided demo" in err


def test_demo_bvh_writes_the_generators_file(capsys, tmp_path):
    from motionviewer.sources import demo_motion
    from motionviewer.core.io import load_motion

    out_path = tmp_path / "limp.bvh"
    code, out, err = run(capsys, "demo", "--bvh", "demo:limp-left?seed=2&duration=3", str(out_path))
    assert code == 0, err
    m = load_motion(out_path)
    assert np.abs(m.positions - demo_motion("demo:limp-left?seed=2&duration=3").positions).max() < 1e-4
    code, out, err = run(capsys, "demo", "--bvh", "demo:limp-left?speed=7", str(tmp_path / "x.bvh"))
    assert code == 2 and "speed must be in [0.5, 2.0]" in err
    assert not (tmp_path / "x.bvh").exists()


def test_data_list_fetch_path_and_open_by_name(capsys, server, cache, monkeypatch):
    code, out, err = run(capsys, "data", "list", "--dir", str(cache), "--clips")
    assert code == 0, err
    assert out.count("not fetched") == 2 and "CC BY-NC 4.0" in out and "bandai:walk_old_001" in out

    code, out, err = run(capsys, "data", "fetch", "bandai", "--dir", str(cache), "--url",
                         server.url + FOLDERS["bandai"] + "/", "--no-progress")
    assert code == 0, err
    assert "licence: CC BY-NC 4.0" in out and "arXiv:2306.08861" in out
    assert f"8 files verified in {cache / 'bandai'}" in out
    assert (cache / "bandai" / "LICENSE.txt").is_file()

    code, out, err = run(capsys, "data", "list", "--dir", str(cache))
    assert "fetched: " + str(cache / "bandai") in out and out.count("not fetched") == 1

    code, out, err = run(capsys, "data", "path", "bandai", "--dir", str(cache))
    assert code == 0 and out.strip() == str(cache / "bandai")
    # a dataset that is not fetched says so, with a non-zero exit (issue 13)
    code, out, err = run(capsys, "data", "path", "cmu142", "--dir", str(cache))
    assert code == 2 and not out and "not fetched" in err and "data fetch cmu142" in err

    # clips open by name in the other commands once the data folder is known
    monkeypatch.setenv("MOTIONVIEWER_DATA_DIR", str(cache))
    code, out, err = run(capsys, "info", "bandai:walk_old_001", "--json")
    assert code == 0, err
    assert '"n_frames": 285' in out
    code, out, err = run(capsys, "demo", "bandai-old", "--check")
    assert code == 0, err
    assert "bandai:walk_normal_001 (195 frames at 30 fps) vs bandai:walk_old_001 (285 frames at 30 fps)" in out


def test_data_fetch_failures_are_one_line(capsys, cache):
    code, out, err = run(capsys, "data", "fetch", "cmu142", "--dir", str(cache), "--url", "http://127.0.0.1:9/",
                         "--no-progress")
    assert code == 2 and err.count("\n") == 1 and "cannot reach http://127.0.0.1:9/" in err
    code, out, err = run(capsys, "data", "fetch", "mocap", "--dir", str(cache))
    assert code == 2 and "unknown dataset 'mocap'; the datasets are bandai, cmu142" in err
    code, out, err = run(capsys, "data", "fetch", "all", "--url", "http://127.0.0.1:9/")
    assert code == 2 and "one dataset at a time" in err


def test_a_preset_on_unfetched_data_says_how_to_fetch_it(capsys, cache, monkeypatch):
    monkeypatch.setenv("MOTIONVIEWER_DATA_DIR", str(cache))
    code, out, err = run(capsys, "demo", "cmu-clumsy", "--check")
    assert code == 2 and "run `motionviewer data fetch cmu142`" in err


def test_demo_preset_opens_the_viewer_with_the_presets_parameters(capsys, monkeypatch):
    """``demo PRESET`` hands both clips and the preset's Params to the GUI's run_viewer."""
    import motionviewer.gui.app as app

    seen = {}

    def fake_run_viewer(a, b, params=None, **kwargs):
        seen.update(a=a, b=b, params=params)
        return 0

    monkeypatch.setattr(app, "run_viewer", fake_run_viewer)
    code, out, err = run(capsys, "demo", "paper-exchange")
    assert code == 0, err
    assert seen["a"].name == "demo:neutral" and seen["b"].name == "demo:limp-left"
    p = seen["params"]
    assert (p.mode, p.k, p.f, p.levels, p.level, p.alpha) == ("exchange", 10, 0.1, 3, 1, 1.0)  # the first basic motion, counted from 1


@pytest.mark.timeout(240)
def test_demo_preset_screenshot_through_the_real_viewer(tmp_path):
    """End to end in a fresh process: the paper preset's clips through the real viewer, rendered
    headless (pytest-xvfb's display is inherited; without one the viewer starts its own Xvfb)."""
    shot = tmp_path / "paper.png"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    proc = subprocess.run([sys.executable, "-m", "motionviewer", "demo", "paper", "--screenshot", str(shot)],
                          capture_output=True, text=True, env=env, timeout=200)
    assert proc.returncode == 0, proc.stderr
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 10_000
