"""Blender itself reads motionviewer's BVH files as motionviewer means them.

Blender's Python module ``bpy`` is about 1 GB, so it is not a test dependency: point
``MOTIONVIEWER_BPY_PYTHON`` at a Python that has it (``python3 -m venv /tmp/bpy && /tmp/bpy/bin/pip
install bpy``) to run these; without it they skip, saying so. scripts/blender_positions.py does
the Blender side: it imports the file with Blender's own BVH importer and reads every bone's
world-space head on every frame.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from motionviewer.cli import main

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "blender_positions.py"
BPY_PYTHON = os.environ.get("MOTIONVIEWER_BPY_PYTHON")

pytestmark = pytest.mark.skipif(not BPY_PYTHON, reason="set MOTIONVIEWER_BPY_PYTHON to a Python with Blender's bpy module")


def blender_positions(bvh):
    out = subprocess.run([BPY_PYTHON, str(SCRIPT), str(bvh)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads([line for line in out.stdout.splitlines() if line.startswith("{")][-1])


@pytest.mark.parametrize("pair", ["demo", "bandai"])
def test_blender_reads_a_synthesised_walk_to_the_micrometre(pair, tmp_path, request, capsys):
    if pair == "demo":
        a, b = "demo:neutral", "demo:limp-left"
    else:
        data = request.getfixturevalue("shared_data") / "bandai-walks"
        a, b = str(data / "dataset-1_walk_normal_001.bvh"), str(data / "dataset-1_walk_old_001.bvh")
    assert main(["synth", a, b, "--out", str(tmp_path / "walk.bvh")]) == 0
    assert main(["synth", a, b, "--out", str(tmp_path / "walk.npz")]) == 0
    capsys.readouterr()
    ours = np.load(tmp_path / "walk.npz")
    got = blender_positions(tmp_path / "walk.bvh")
    P = ours["positions"]  # the BVH is in metres, as the npz
    assert got["n_frames"] == P.shape[0] and got["fps"] == pytest.approx(float(ours["fps"]), rel=1e-5)
    for j, name in enumerate(ours["joint_names"]):
        err = np.linalg.norm(np.array(got["joints"][str(name)]) - P[:, j], axis=1).max()
        assert err < 1e-5, (name, err)  # 10 micrometres: float32 rounding in Blender


def test_blender_reads_a_converted_120fps_capture_with_stretch_channels(tmp_path, shared_data, capsys):
    """``convert --canonical --stretch`` of a CMU take keeps position channels on the joints whose bones
    drift; Blender's importer must read those as motionviewer's reader does."""
    from motionviewer.core.io import load_motion

    out = tmp_path / "take.bvh"
    assert main(["convert", "--canonical", "--stretch", str(shared_data / "cmu-142" / "142_08.bvh"), str(out)]) == 0
    capsys.readouterr()
    assert out.read_text().count("position") > 1   # the stretch channels are there
    ours = load_motion(out)                          # metres
    got = blender_positions(out)                     # the file's metres
    assert got["n_frames"] == ours.n_frames == 3033 and got["fps"] == pytest.approx(120, rel=1e-5)
    for j, name in enumerate(ours.joint_names):
        if name in got["joints"]:
            err = np.linalg.norm(np.array(got["joints"][name]) - ours.positions[:, j], axis=1).max()
            assert err < 1e-5, (name, err)


def test_blender_imports_the_glb_to_the_micrometre(tmp_path, capsys):
    """``synth --out walk.glb``: Blender's own glTF importer gives the joints where motionviewer
    put them on every frame (measured: 0.002 mm at most)."""
    assert main(["synth", "demo:neutral", "demo:limp-left", "--out", str(tmp_path / "walk.glb")]) == 0
    assert main(["synth", "demo:neutral", "demo:limp-left", "--out", str(tmp_path / "walk.npz")]) == 0
    capsys.readouterr()
    ours = np.load(tmp_path / "walk.npz")
    out = subprocess.run([BPY_PYTHON, str(SCRIPT), str(tmp_path / "walk.glb"), str(float(ours["fps"]))],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    got = json.loads([line for line in out.stdout.splitlines() if line.startswith("{")][-1])
    P = ours["positions"]
    assert got["n_frames"] == P.shape[0]
    for j, name in enumerate(ours["joint_names"]):
        err = np.linalg.norm(np.array(got["joints"][str(name)])[:P.shape[0]] - P[:, j], axis=1).max()
        assert err < 1e-5, (name, err)
