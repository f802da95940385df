"""The viewer end to end under Xvfb (pytest-xvfb + Qt xcb + Mesa): real clips, real Session."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from qtpy import QtCore, QtGui, QtWidgets

from motionviewer.core.errors import MotionViewerError
from motionviewer.core.io import load_motion
from motionviewer.core.pipeline import Params, Session
from motionviewer.render import side_pixel_counts, values_to_rgb

pytestmark = pytest.mark.timeout(240)


def synth_points(window):
    """Joint positions the synthesised viewport currently draws, shape (J, 3)."""
    return np.array(window.views["synth"].stage.skeleton._points)


def expected_positions(a_path, b_path, params):
    """What core computes for these clips and parameters, in a Session of its own."""
    return Session(load_motion(a_path), load_motion(b_path)).synthesize(params).motion.positions


@pytest.fixture
def bandai_window(wait_result, make_window, bandai_normal, bandai_old, qtbot):
    w = make_window(str(bandai_normal), str(bandai_old))
    wait_result(w)
    return w


def test_opens_on_the_demo_pair(wait_result, make_window, qtbot):
    from motionviewer.gui.app import DEMO_PAIR
    from motionviewer.sources import open_motion

    w = make_window(*DEMO_PAIR)
    r = wait_result(w)
    want = Session(open_motion(DEMO_PAIR[0]), open_motion(DEMO_PAIR[1])).synthesize(r.params).motion.positions
    assert np.allclose(r.motion.positions, want)
    assert np.allclose(synth_points(w), want[w.clock.frame])
    assert w.controls.metric_labels["rmse_mm"].text().endswith("mm")
    # the plot draws the alignment core made
    x, _ = w.plot.curve_a.getData()
    assert len(x) == len(r.prepared.alignment.signal_a)


def test_alpha_slider_updates_the_synthesis_at_once(bandai_window, bandai_normal, bandai_old, qtbot):
    w = bandai_window
    w.clock.seek(25)
    slider = w.controls.alpha.slider
    slider.setFocus()
    qtbot.keyClick(slider, QtCore.Qt.Key.Key_PageUp)  # 0.50 -> 0.60, as a user would
    # no waiting: an alpha change is synthesised and drawn in the same event
    assert w.result.params.alpha == pytest.approx(0.6)
    want = expected_positions(bandai_normal, bandai_old, Params(alpha=0.6))
    assert np.allclose(w.result.motion.positions, want)
    assert np.allclose(synth_points(w), want[25])
    before = want[25]
    qtbot.keyClick(slider, QtCore.Qt.Key.Key_End)  # alpha = 1
    assert w.result.params.alpha == 1.0
    after = expected_positions(bandai_normal, bandai_old, Params(alpha=1.0))[25]
    assert np.allclose(synth_points(w), after)
    assert np.abs(after - before).max() > 1e-3  # the skeleton moved


def test_k_change_runs_in_the_worker_and_drops_stale_results(wait_result, bandai_window, bandai_normal, bandai_old, qtbot):
    w = bandai_window
    shown = []
    w.result_shown.connect(lambda r: shown.append(r.params.k))
    old = w.result
    spin = w.controls.k
    spin.setFocus()
    k0 = spin.value()
    qtbot.keyClick(spin, QtCore.Qt.Key.Key_Up)  # k -> k + 1
    assert w.worker.busy and w.controls.busy.isVisible()
    assert w.result is old  # the last result stays on screen until the new one arrives
    for _ in range(3):  # keep "dragging": k + 2, k + 3, k + 4
        qtbot.keyClick(spin, QtCore.Qt.Key.Key_Up)
    r = wait_result(w, k=k0 + 4)
    assert shown == [k0 + 4], "stale results must not reach the screen"
    assert w.worker.n_dropped >= 2
    assert not w.controls.busy.isVisible()
    want = expected_positions(bandai_normal, bandai_old, Params(k=k0 + 4))
    assert np.allclose(r.motion.positions, want)
    assert np.allclose(synth_points(w), want[w.clock.frame])


def test_bad_file_shows_a_dialog_and_keeps_the_clips(bandai_window, dialogs, tmp_path, qtbot):
    w = bandai_window
    bad = tmp_path / "garbage.bvh"
    bad.write_bytes(b"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 zero 0\n\x00\xff")
    result, specs = w.result, dict(w.specs)
    assert not w.open_clip("b", str(bad))
    assert len(dialogs) == 1
    title, text = dialogs[0]
    assert "clip B" in title and "garbage.bvh" in text
    assert w.result is result and w.specs == specs
    # still usable
    w.set_params(alpha=0.25)
    assert w.result.params.alpha == 0.25
    assert not w.open_clip("a", str(tmp_path / "missing.bvh"))
    assert "no such file" in dialogs[-1][1]


def test_impossible_parameter_shows_a_dialog(bandai_window, dialogs):
    w = bandai_window
    params = w.params
    assert not w.set_params(k=0)
    assert not w.set_params(levels=2, level=5)
    assert len(dialogs) == 2 and "k" in dialogs[0][1] and "level" in dialogs[1][1]
    assert w.params == params and w.controls.k.value() == params.k


def test_screenshots_show_a_skeleton_in_every_viewport(bandai_window, tmp_path):
    from PIL import Image

    w = bandai_window
    w.clock.seek(40)
    path = tmp_path / "window.png"
    img = w.save_screenshot(path, "window")
    assert np.array_equal(np.asarray(Image.open(path).convert("RGB")), img)
    ratio = img.shape[1] / w.width()  # device pixel ratio
    for name in w.views:
        rect = w.viewport_rect(name)
        x0, y0 = int(rect.x() * ratio), int(rect.y() * ratio)
        region = img[y0:y0 + int(rect.height() * ratio), x0:x0 + int(rect.width() * ratio)]
        counts = side_pixel_counts(region)
        assert counts["left"] > 200 and counts["right"] > 200, (name, counts)
    one = w.save_screenshot(tmp_path / "synth.png", "synth")
    assert side_pixel_counts(one)["left"] > 200
    assert not list(tmp_path.glob("*.part*"))
    from motionviewer.core.errors import MotionViewerError

    with pytest.raises(MotionViewerError, match="viewport"):
        w.save_screenshot(tmp_path / "x.png", "nowhere")
    with pytest.raises(MotionViewerError, match="folder does not exist"):
        w.save_screenshot(tmp_path / "no" / "x.png")


def test_settings_round_trip(wait_result, make_window, bandai_normal, bandai_old, settings_path, qtbot):
    w = make_window(str(bandai_normal), str(bandai_old))
    wait_result(w)
    w.set_params(alpha=0.3, k=8)
    w.resize(1240, 700)  # above the window's minimum width (about 1170 with the timeline)
    w.act_trails.setChecked(False)
    wait_result(w, k=8)
    size = (w.width(), w.height())  # as the window manager granted it
    w.close()
    assert settings_path.exists()
    w2 = make_window(size=None)
    assert w2.params.alpha == pytest.approx(0.3) and w2.params.k == 8
    assert w2.controls.k.value() == 8
    assert (w2.width(), w2.height()) == size and size[0] == 1240
    assert not w2.act_trails.isChecked()
    assert w2.recent()[:2] == [str(bandai_old), str(bandai_normal)]
    assert json.loads(w2.settings.value("last_pair")) == [str(bandai_normal), str(bandai_old)]


def test_playback_follows_one_clock(bandai_window, qtbot):
    w = bandai_window
    w.activateWindow()
    qtbot.waitUntil(w.isActiveWindow, timeout=5000)  # window shortcuts need the active window
    qtbot.keyClick(w, QtCore.Qt.Key.Key_Right)
    assert w.clock.frame == 1
    qtbot.keyClick(w, QtCore.Qt.Key.Key_Left)
    assert w.clock.frame == 0
    qtbot.keyClick(w, QtCore.Qt.Key.Key_Space)
    assert w.clock.playing
    qtbot.waitUntil(lambda: w.clock.frame >= 10, timeout=5000)
    qtbot.keyClick(w, QtCore.Qt.Key.Key_Space)
    assert not w.clock.playing
    f = w.clock.frame
    assert w.views["a"].stage.frame == f and w.views["synth"].stage.frame == f
    assert w.views["b"].stage.frame == w.plot.matched_frame(f)
    assert w.bar.slider.value() == f
    assert np.allclose(np.array(w.views["a"].stage.skeleton._points), w.prepared.a.positions[f])
    # the B view shows B's own frame that DTW matched to A's frame
    path = np.asarray(w.prepared.alignment.path)
    assert w.plot.matched_frame(f) in set(path[path[:, 0] == f, 1])


def test_inspector_colours_the_joints_a_component_uses(bandai_window):
    from motionviewer.core.decomposition import joint_energy

    w = bandai_window
    w.inspector.enabled.setChecked(True)
    w.inspector.component.setCurrentIndex(w.inspector.component.findData(2))
    C = w.result.basic_motions[0].levels[0].C
    energy = joint_energy(C)[2]
    view = w.views["a"]
    names = w.result.prepared.joint_names
    values = np.array([energy[names.index(n)] if n in names else 0 for n in view.motion.joint_names])
    rgb = np.array(view.stage.skeleton._joints.point_data["rgb"])
    assert np.array_equal(rgb, values_to_rgb(values))
    x, y = w.inspector.curve.getData()
    assert np.allclose(y, w.result.basic_motions[0].levels[0].W[:, 2])
    w.inspector.enabled.setChecked(False)
    rgb = np.array(view.stage.skeleton._joints.point_data["rgb"])
    assert not np.array_equal(rgb, values_to_rgb(values))


@pytest.mark.filterwarnings("ignore::DeprecationWarning")
def test_drop_two_files_opens_them(wait_result, bandai_window, shared_data, qtbot):
    w = bandai_window
    files = [shared_data / "bandai-walks" / "dataset-1_walk_happy_001.bvh",
             shared_data / "bandai-walks" / "dataset-1_walk_sad_001.bvh"]
    mime = QtCore.QMimeData()
    mime.setUrls([QtCore.QUrl.fromLocalFile(str(f)) for f in files])
    pos = QtCore.QPointF(50, 50)
    enter = QtGui.QDragEnterEvent(pos.toPoint(), QtCore.Qt.DropAction.CopyAction, mime,
                                  QtCore.Qt.MouseButton.LeftButton, QtCore.Qt.KeyboardModifier.NoModifier)
    w.dragEnterEvent(enter)
    assert enter.isAccepted()
    drop = QtGui.QDropEvent(pos, QtCore.Qt.DropAction.CopyAction, mime, QtCore.Qt.MouseButton.LeftButton,
                            QtCore.Qt.KeyboardModifier.NoModifier)
    w.dropEvent(drop)
    wait_result(w)
    assert w.specs == {"a": str(files[0]), "b": str(files[1])}
    assert w.result.prepared.a.name == w.motions["a"].name


def test_view_command_writes_a_screenshot(tmp_path, bandai_normal, bandai_old):
    out = tmp_path / "out.png"
    env = dict(os.environ)
    assert env.get("DISPLAY"), "pytest-xvfb sets DISPLAY"
    proc = subprocess.run([sys.executable, "-m", "motionviewer", "view", str(bandai_normal), str(bandai_old),
                           "--screenshot", str(out), "--frame", "30", "--size", "1280x800"],
                          capture_output=True, text=True, env=env, timeout=180)
    assert proc.returncode == 0, proc.stderr
    from PIL import Image

    img = np.asarray(Image.open(out).convert("RGB"))
    assert img.shape[:2] == (800, 1280)
    counts = side_pixel_counts(img)
    assert counts["left"] > 600 and counts["right"] > 600
    bad = subprocess.run([sys.executable, "-m", "motionviewer", "view", str(bandai_normal), str(tmp_path / "no.bvh"),
                          "--screenshot", str(tmp_path / "x.png")], capture_output=True, text=True, env=env,
                         timeout=180)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1 and "no.bvh" in bad.stderr
    assert not (tmp_path / "x.png").exists()


def test_render_package_imports_no_qt():
    code = ("import sys, motionviewer.render, motionviewer.gui; "
            "bad = [m for m in ('qtpy', 'PySide6', 'pyvistaqt') if m in sys.modules]; print(bad); sys.exit(bool(bad))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_help_demos_apply_a_scene(wait_result, make_window, qtbot):
    from motionviewer.demos import DEMOS, HIGHLIGHTS

    w = make_window()
    titles = [a.text() for a in w.demos_menu.actions()]
    assert titles == [d.title for d in DEMOS]
    demo = next(d for d in DEMOS if d.highlight == "component")
    w.demos_menu.findChild(QtGui.QAction, f"demo-{demo.name}").trigger()
    r = wait_result(w)
    assert (w.specs["a"], w.specs["b"]) == (demo.a, demo.b)
    want = demo.make_params()
    assert (r.params.k, r.params.f, r.params.mode) == (want.k, want.f, want.mode)
    text = w.demo_text.toPlainText()
    assert demo.title in text and HIGHLIGHTS["component"] in text and "{" not in text
    assert w.demo_dock.isVisible()
    assert w.inspector.selection() == ("a", 0, demo.options["component"])
    # and another scene changes only the parameters, highlighting the alpha slider
    alpha_demo = next(d for d in DEMOS if d.highlight == "alpha")
    assert w.apply_demo(alpha_demo)
    assert w.controls.alpha.styleSheet() and not w.inspector.styleSheet()


def test_named_clip_and_screenshot_dialogs(wait_result, bandai_window, monkeypatch, tmp_path):
    w = bandai_window
    answers = iter([("demo:old", True), ("demo:happy", True)])
    asked = []

    def get_item(parent, title, label, items, current, editable):
        asked.append(list(items))
        return next(answers)

    monkeypatch.setattr(QtWidgets.QInputDialog, "getItem", staticmethod(get_item))
    w.open_named_dialog()
    r = wait_result(w)
    assert w.specs == {"a": "demo:old", "b": "demo:happy"}
    assert "demo:limp-left" in asked[0] and "bandai:walk_old_001" in asked[0]
    assert r.prepared.a.name == w.motions["a"].name
    target = tmp_path / "shot"
    monkeypatch.setattr(QtWidgets.QFileDialog, "getSaveFileName",
                        staticmethod(lambda *a, **k: (str(target), "PNG image (*.png)")))
    w.screenshot_dialog("plot")
    from PIL import Image

    img = np.asarray(Image.open(str(target) + ".png").convert("RGB"))
    assert img.shape[1] >= w.plot.width() and img.shape[0] >= w.plot.height()
    assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20  # curves, lines, text: not a blank widget


def test_linked_cameras_follow_a_rotation(bandai_window):
    w = bandai_window
    a, synth = w.views["a"], w.views["synth"]
    cam = a.plotter.renderer.camera
    cam.azimuth = 40  # as a mouse drag would
    a.camera_moved.emit("a")
    off_a, _ = a.camera_offset()
    off_s, _ = synth.camera_offset()
    assert np.allclose(off_a, off_s)
    w.act_link.setChecked(False)
    cam.azimuth = -30
    a.camera_moved.emit("a")
    assert not np.allclose(a.camera_offset()[0], synth.camera_offset()[0])
    # following keeps the user's rotation while the focal point moves with the walker
    w.show_frame(100)
    offset, f0 = a.camera_offset()[0], np.array(cam.focal_point)
    w.show_frame(150)
    assert np.allclose(a.camera_offset()[0], offset)
    assert np.linalg.norm(np.array(cam.focal_point) - f0) > 0.5


def test_one_clip_waits_for_the_other(wait_result, make_window, bandai_normal, bandai_old, dialogs, qtbot):
    w = make_window()
    assert w.open_clip("a", str(bandai_normal))
    assert w.result is None and w.views["a"].motion is not None and not dialogs
    assert w.open_clip("b", str(bandai_old))
    r = wait_result(w)
    assert np.allclose(r.motion.positions, expected_positions(bandai_normal, bandai_old, w.params))


def test_interaction_in_a_viewport_names_that_viewport(bandai_window):
    w = bandai_window
    moved = []
    for v in w.views.values():
        v.camera_moved.connect(moved.append)
    iren = w.grid.plotter.iren.interactor
    ratio = w.grid.devicePixelRatioF()
    for name in ("b", "synth"):
        r = w.views[name].rect()
        # VTK's event position: device pixels from the bottom-left corner
        iren.SetEventPosition(int(r.center().x() * ratio), int((w.grid.height() - r.center().y()) * ratio))
        iren.InvokeEvent("EndInteractionEvent")
    assert moved == ["b", "synth"]
    # while dragging, the viewport is the one the drag started in (the style's current renderer)
    iren.GetInteractorStyle().SetCurrentRenderer(w.views["a"].renderer)
    iren.InvokeEvent("InteractionEvent")
    assert moved[-1] == "a"


def test_letter_keys_in_a_viewport_do_not_change_the_view(bandai_window, qtbot):
    w = bandai_window
    w.activateWindow()
    qtbot.waitUntil(w.isActiveWindow, timeout=5000)
    gl = w.grid.plotter.interactor
    gl.setFocus()
    rep = w.views["a"].stage.skeleton.bone_actor.prop.GetRepresentation()
    cam = np.array(w.views["a"].renderer.camera.position)
    # VTK: wireframe, surface, pick, fly-to, reset, exit; pyvista: q closes ("3", VTK's stereo, is
    # the window's side view now: tests/gui/test_issue12.py)
    for key in "wspfreq":
        qtbot.keyClick(gl, key)
    assert not w.grid.plotter._closed and w.isVisible()
    assert not w.grid.plotter.ren_win.GetStereoRender()
    assert w.views["a"].stage.skeleton.bone_actor.prop.GetRepresentation() == rep
    assert np.allclose(w.views["a"].renderer.camera.position, cam)
    qtbot.keyClick(gl, QtCore.Qt.Key.Key_Right)  # the window's keys still work with a viewport focused
    assert w.clock.frame == 1


def test_exchange_mode_through_the_controls(wait_result, bandai_window, bandai_normal, bandai_old, qtbot):
    w = bandai_window
    c = w.controls
    c.mode.setCurrentIndex(c.mode.findData("exchange"))
    assert c.level.isEnabled() and c.alpha.value() == 1.0  # an exchange swaps the motion unless told otherwise
    c.levels.setValue(2)
    r = wait_result(w, levels=2, mode="exchange")
    c.level.setValue(2)  # the second basic motion (counted from 1 everywhere)
    assert w.result.params.level == 2  # decomposition cached: no worker needed
    want = expected_positions(bandai_normal, bandai_old, Params(mode="exchange", alpha=1.0, levels=2, level=2))
    assert np.allclose(w.result.motion.positions, want)
    assert r.params.level == 1 and not np.allclose(r.motion.positions, want)
    assert "exchange 2/2" in w.views["synth"].stage._caption_text
    c.levels.setValue(1)  # the exchanged index follows the number of basic motions down
    r = wait_result(w, levels=1)
    assert r.params.level == 1 and c.level.value() == 1


def test_recent_files_menu_and_free_cameras(wait_result, bandai_window, shared_data):
    w = bandai_window
    happy = str(shared_data / "bandai-walks" / "dataset-1_walk_happy_001.bvh")
    assert w.open_clip("b", happy)
    wait_result(w)
    titles = [a.text() for a in w.recent_menu.actions()]
    assert happy in titles
    sub = next(a.menu() for a in w.recent_menu.actions() if a.text() == w.recent()[1])  # the old walk
    next(a for a in sub.actions() if a.text() == "as clip B").trigger()
    wait_result(w)
    assert w.specs["b"] == w.recent()[0]
    # free cameras stay where they are while the walker moves on
    w.act_follow.setChecked(False)
    cam = w.views["a"].renderer.camera
    before = np.array(cam.focal_point)
    w.clock.seek(120)
    assert w.views["a"].stage.frame == 120 and np.allclose(cam.focal_point, before)
    w.act_follow.setChecked(True)  # following again: the camera catches up with the walker
    assert not np.allclose(cam.focal_point, before)


def test_view_command_refuses_qt_offscreen(tmp_path, bandai_normal, bandai_old):
    env = dict(os.environ, QT_QPA_PLATFORM="offscreen")
    proc = subprocess.run([sys.executable, "-m", "motionviewer", "view", str(bandai_normal), str(bandai_old),
                           "--screenshot", str(tmp_path / "x.png")], capture_output=True, text=True, env=env,
                          timeout=120)
    assert proc.returncode == 2 and "QT_QPA_PLATFORM=offscreen" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


def test_view_screenshot_without_a_display_starts_its_own_xvfb(tmp_path, bandai_normal, bandai_old):
    import shutil

    assert shutil.which("Xvfb"), "the Xvfb package is a test requirement (DESIGN.md, Headless)"
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY", "XAUTHORITY")}
    out = tmp_path / "synth.png"
    proc = subprocess.run([sys.executable, "-m", "motionviewer", "view", str(bandai_normal), str(bandai_old),
                           "--screenshot", str(out), "--viewport", "synth", "--frame", "10", "--alpha", "0.8"],
                          capture_output=True, text=True, env=env, timeout=180)
    assert proc.returncode == 0, proc.stderr
    from PIL import Image

    img = np.asarray(Image.open(out).convert("RGB"))
    counts = side_pixel_counts(img)
    assert counts["left"] > 200 and counts["right"] > 200
    assert img.shape[1] < 800  # one viewport, not the window


def test_mouse_drag_in_one_viewport_turns_the_linked_others(bandai_window, qtbot):
    w = bandai_window
    gl = w.grid.plotter.interactor
    r = w.views["b"].rect()
    start, end = r.center(), r.center() + QtCore.QPoint(60, 10)
    before = {n: v.camera_offset()[0] for n, v in w.views.items()}
    qtbot.mousePress(gl, QtCore.Qt.MouseButton.LeftButton, pos=start)
    for t in np.linspace(0, 1, 6)[1:]:
        p = start + (end - start) * float(t)
        qtbot.mouseMove(gl, QtCore.QPoint(int(p.x()), int(p.y())))
    qtbot.mouseRelease(gl, QtCore.Qt.MouseButton.LeftButton, pos=end)
    after = {n: v.camera_offset()[0] for n, v in w.views.items()}
    assert not np.allclose(after["b"], before["b"])  # the drag rotated B's camera
    assert np.allclose(after["a"], after["b"]) and np.allclose(after["synth"], after["b"])


def test_view_command_options_reach_run_viewer(monkeypatch, tmp_path):
    import motionviewer.gui.app as app
    from motionviewer.cli import main
    from motionviewer.demos.presets import load_presets

    calls = []
    monkeypatch.setattr(app, "run_viewer", lambda a, b, **kw: calls.append((a, b, kw)) or 0)
    assert main(["view", "--preset", "paper-exchange", "-k", "8", "--level", "1", "--screenshot", "x.png"]) == 0
    a, b, kw = calls[-1]
    pr = load_presets()["paper-exchange"]
    assert (a, b) == (pr.a, pr.b)
    p = kw["params"]
    assert (p.mode, p.k, p.level, p.levels, p.f) == ("exchange", 8, 1, pr.levels, pr.f)
    assert kw["screenshot"] == "x.png" and kw["user_mapping"] is None
    assert main(["view", "x.bvh", "y.bvh"]) == 0
    assert calls[-1][2]["params"] is None  # nothing given: the viewer restores the saved parameters
    mapping = tmp_path / "map.toml"
    mapping.write_text('[joints]\nhead = "Head"\n')
    assert main(["view", "x.bvh", "y.bvh", "--mode", "exchange", "--mapping", str(mapping)]) == 0
    kw = calls[-1][2]
    assert kw["params"].alpha == 1.0 and kw["user_mapping"] == {"head": "Head"}
    assert main(["view", "--preset", "nope"]) == 2
    assert main(["view", "-k", "0"]) == 2


def test_solver_combo_reruns_the_decomposition(wait_result, bandai_window, bandai_normal, bandai_old, dialogs):
    w = bandai_window
    c = w.controls
    exact_rmse = w.result.metrics["rmse_mm"]
    c.solver.setCurrentIndex(c.solver.findData("iht"))
    r = wait_result(w, solver="iht")
    want = expected_positions(bandai_normal, bandai_old, Params(solver="iht"))
    assert np.allclose(r.motion.positions, want)
    assert r.metrics["rmse_mm"] >= exact_rmse - 1e-9  # the paper's step is never the more accurate one here
    # the exact solver cannot take k = 20: a dialog, and the window keeps its state
    c.solver.setCurrentIndex(c.solver.findData("exact"))
    r = wait_result(w, solver="exact")
    params = w.params
    assert not w.set_params(k=20)
    assert "k <= 12" in dialogs[-1][1]
    assert w.params == params and c.solver.currentData() == "exact"


def test_inspector_names_and_shows_the_matched_component(bandai_window, qtbot):
    from motionviewer.core.synthesis import match_components

    w = bandai_window
    ins = w.inspector
    ins.enabled.setChecked(True)
    ins.component.setCurrentIndex(ins.component.findData(2))
    C1, C2 = (bm.levels[0].C for bm in w.result.basic_motions)
    order, _, sim = match_components(C1, C2)   # what core matched for the blend
    assert f"clip B's component {order[2] + 1} (|cos|\u00a0{sim[2]:.2f})" in ins.match.text()
    assert ins.goto_match.isEnabled()
    qtbot.mouseClick(ins.goto_match, QtCore.Qt.MouseButton.LeftButton)
    assert ins.view_name == "b" and ins.component.currentData() == order[2]
    assert "clip A's component 3" in ins.match.text()
    # the skeleton coloured is B's now, by B's component
    assert ins.selection() == ("b", 0, int(order[2]))
    ins.component.setCurrentIndex(ins.component.findData(None))   # all components: nothing to match
    assert ins.match.text() == "" and not ins.goto_match.isEnabled()


def test_opening_runs_off_the_gui_thread_and_the_window_keeps_painting(bandai_window, qtbot, dialogs):
    import threading
    import time

    w = bandai_window
    seen = {}

    def slow():
        seen["thread"] = threading.current_thread().name
        time.sleep(1.0)  # long enough for 5 ticks of a 20 ms timer on a loaded machine
        return 42

    ticks = []
    timer = QtCore.QTimer()
    timer.timeout.connect(lambda: ticks.append(w.controls.busy.isVisible()))
    timer.start(20)
    assert w._off_thread("opening...", slow) == 42
    timer.stop()
    assert seen["thread"] != threading.current_thread().name
    assert len(ticks) >= 5 and any(ticks)   # events ran meanwhile, with the busy bar shown
    assert not w.controls.busy.isVisible()

    def broken():
        raise MotionViewerError("no such clip")

    with pytest.raises(MotionViewerError, match="no such clip"):
        w._off_thread("opening...", broken)
    # through the window: a bad file still gives its dialog and keeps the pair
    result = w.result
    assert not w.open_clip("b", "/nonexistent/clip.bvh")
    assert "no such file" in dialogs[-1][1] and w.result is result


def test_new_pair_resets_the_synthesised_camera_too(wait_result, bandai_window, qtbot):
    """Regression: after a new pair the synthesised view kept the old camera (seen from the other side)."""
    w = bandai_window
    w.model.set_options(link=False)
    w.views["synth"].set_camera_offset(np.array([-4.0, 1.0, -4.0]), (0.0, 1.0, 0.0))  # turned round
    w.model.set_options(link=True)
    assert w.open_pair("demo:neutral", "demo:old")
    wait_result(w)
    a, _ = w.views["a"].camera_offset()
    s, _ = w.views["synth"].camera_offset()
    assert np.allclose(a / np.linalg.norm(a), s / np.linalg.norm(s), atol=1e-6)


def test_inspector_cursor_follows_clip_bs_matched_frame(bandai_window, qtbot):
    """Regression: with clip B chosen, the weight-curve cursor sat at A's frame."""
    w = bandai_window
    idx = w.plot._match
    frame = int(np.flatnonzero(idx != np.arange(len(idx)))[len(idx) // 4])
    w.clock.seek(frame)
    w.show_frame(frame)
    assert w.inspector.cursor.value() == frame
    w.inspector.clip.setCurrentIndex(w.inspector.clip.findData("b"))
    w.show_frame(frame)
    assert w.model.inspector.clip == "b" and w.inspector.cursor.value() == idx[frame]
    x, _ = w.inspector.curve.getData()
    assert np.array_equal(x, idx.astype(float))  # B's curves over B's own frames


def test_panel_is_made_from_the_parameter_table(wait_result, bandai_window, qtbot):
    from motionviewer.gui.controls import TOOLTIPS
    from motionviewer.params import TABLE

    w = bandai_window
    c = w.controls
    for spec in TABLE:
        if spec.widget:
            widget = getattr(c, spec.name)
            assert widget.toolTip() == TOOLTIPS.get(spec.name, spec.help)  # k, f, m: in words (issue 23)
            if spec.widget == "spin":
                assert (widget.minimum(), widget.maximum())[0] == spec.low
    assert c.k.maximum() == 100 and c.levels.maximum() == 10
    c.synthesis.setCurrentIndex(c.synthesis.findData("interpolate"))
    r = wait_result(w, synthesis="interpolate")
    assert "(interpolate)" in w.views["synth"].stage._caption_text
    c.feet.setCurrentIndex(c.feet.findData("floor"))
    wait_result(w, feet="floor")
    c.dtw_open.setChecked(not c.dtw_open.isChecked())
    r = wait_result(w, dtw_open=not Params().dtw_open)
    assert r.params.synthesis == "interpolate"
