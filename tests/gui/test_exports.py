"""Exports from the viewer: the synthesised motion (BVH/npz/CSV + sidecar) and a video with a
cancellable progress dialog; a failed or cancelled export leaves nothing behind."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest


@pytest.fixture
def demo_window(make_window, wait_result):
    w = make_window("demo:neutral", "demo:limp-left")
    wait_result(w)
    return w


def test_export_motion_bvh_round_trips_and_sidecar_reproduces(demo_window, tmp_path):
    from motionviewer.core.io import load_motion
    from motionviewer.core.skeleton import map_to_canonical

    w = demo_window
    w.set_params(alpha=0.7)
    out = tmp_path / "walk.bvh"
    w.export_motion(out)
    back = map_to_canonical(load_motion(out))
    assert back.joint_names == w.result.motion.joint_names
    assert np.abs(back.positions - w.result.motion.positions).max() < 1e-3  # within 1 mm
    side = json.loads((tmp_path / "walk.bvh.json").read_text())
    assert side["params"]["alpha"] == 0.7 and side["inputs"] == {"a": "demo:neutral", "b": "demo:limp-left"}
    from motionviewer.cli import main

    assert main(["synth", "--params", str(tmp_path / "walk.bvh.json"), "--out", str(tmp_path / "again.npz")]) == 0
    with np.load(tmp_path / "again.npz") as z:
        assert np.allclose(z["positions"], w.result.motion.positions, atol=1e-9)


def test_export_video_writes_and_cancel_leaves_nothing(demo_window, tmp_path, dialogs, monkeypatch):
    import imageio.v3 as iio

    w = demo_window
    out = tmp_path / "walk.gif"
    assert w.export_video(out, size=(360, 120), fps=10, frames=6)
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == 6 and frames.shape[1:3] == (120, 360)
    assert not dialogs
    # cancel at the first progress report: nothing written, the old file untouched
    before = out.read_bytes()
    from qtpy import QtWidgets

    monkeypatch.setattr(QtWidgets.QProgressDialog, "wasCanceled", lambda self: True)
    assert not w.export_video(out, size=(360, 120), fps=10, frames=6)
    assert out.read_bytes() == before
    assert not [p for p in os.listdir(tmp_path) if ".part" in p]
    assert "cancelled" in w.statusBar().currentMessage()
    # the window is still usable
    w.set_params(alpha=0.2)
    assert w.result.params.alpha == 0.2


def test_export_errors_are_dialogs(demo_window, tmp_path, dialogs):
    w = demo_window
    assert not w.export_video(tmp_path / "no-such-dir" / "x.mp4", size=(360, 120), frames=3)
    assert len(dialogs) == 1 and "video" in dialogs[0][0]
    from motionviewer.core.errors import MotionViewerError

    with pytest.raises(MotionViewerError):
        w.export_motion(tmp_path / "x.txt")
    assert w.result is not None


def test_export_options_dialog_and_units(demo_window, tmp_path):
    """The viewer's export takes synth's unit, axes and stretch options; its dialog offers them
    (glTF's frame fixed by its specification) and remembers the last choice."""
    from motionviewer.core.io import load_motion
    from motionviewer.gui.exports import EXPORT_DEFAULTS, ExportOptions

    w = demo_window
    out = tmp_path / "walk_cm.npz"
    w.export_motion(out, unit="cm", up="z", forward="-y")
    back = load_motion(out)  # npz records unit and axes: it reads back in metres, Y up
    np.testing.assert_allclose(back.positions, w.result.motion.positions, atol=1e-9)
    raw = np.load(out)
    assert float(np.abs(raw["positions"]).max()) > 10.0  # centimetres in the file
    d = ExportOptions(w, ".bvh", EXPORT_DEFAULTS)
    assert d.values() == EXPORT_DEFAULTS  # metres, Y up, facing +Z, rotations only
    d.unit.setCurrentText("cm")
    d.stretch.setChecked(True)
    d.up.setCurrentText("z")  # Blender's frame: the forward axis follows to -y
    assert d.values() == {"unit": "cm", "up": "z", "forward": "-y", "stretch": True}
    g = ExportOptions(w, ".glb", {"unit": "cm", "up": "z", "forward": "-x", "stretch": True})
    assert g.values() == {"unit": "m", "up": "y", "forward": "+z", "stretch": False}
    assert not g.unit.isEnabled() and not g.stretch.isEnabled()
    d.close()
    g.close()
