"""Issue 23: the viewer as a teacher needs it (demos that show what they say, undo per edit,
an honest style meter, one frame numbering, readable colours, the layout at 1280 x 720)."""

from __future__ import annotations

import re

import pytest
from qtpy import QtCore, QtWidgets

from motionviewer.demos import DEMOS


def _settle(n=6):
    for _ in range(n):
        QtWidgets.QApplication.processEvents()


@pytest.fixture
def window(make_window, wait_result):
    w = make_window("demo:neutral", "demo:limp-left", size=(1280, 720))
    wait_result(w)
    return w


# -- undo: one step per edit -----------------------------------------------------------------
def test_a_drag_is_one_undo_step_and_a_second_drag_another(window):
    w, slider = window, window.controls.alpha.slider
    start = w.params.alpha
    for drag in ((60, 65, 70), (80, 85)):
        slider.setSliderDown(True)  # what a press on the handle does
        slider.sliderPressed.emit()
        for v in drag:
            slider.setValue(v)
        slider.setSliderDown(False)
    assert w.params.alpha == pytest.approx(0.85)
    assert w.model.undo() and w.params.alpha == pytest.approx(0.70)  # the second drag, whole
    assert w.model.undo() and w.params.alpha == pytest.approx(start)
    assert slider.value() == round(start * 100)


def test_spin_steps_merge_until_a_pause_and_a_typed_value_is_its_own(window, qtbot, monkeypatch):
    from motionviewer.gui import controls

    w = window
    spin = w.controls.alpha.spin
    start = w.params.alpha
    clock = [1000.0]
    monkeypatch.setattr(controls.time, "monotonic", lambda: clock[0])
    for _ in range(3):  # three clicks on the arrow in quick succession: one edit
        spin.stepBy(1)
        clock[0] += 0.1
    after_run = w.params.alpha
    assert after_run == pytest.approx(start + 0.03)
    clock[0] += 2 * controls.PAUSE_S  # a pause
    spin.stepBy(1)  # a step after the pause: an edit of its own
    spin.lineEdit().setText("0.200")  # a typed value: another
    qtbot.keyClick(spin.lineEdit(), QtCore.Qt.Key.Key_Return)
    assert w.params.alpha == pytest.approx(0.2)
    assert w.model.undo() and w.params.alpha == pytest.approx(after_run + 0.01)
    assert w.model.undo() and w.params.alpha == pytest.approx(after_run)
    assert w.model.undo() and w.params.alpha == pytest.approx(start)


def test_integer_spin_box_steps_and_typed_values_are_separate_edits(window, wait_result, monkeypatch):
    from motionviewer.gui import controls

    w = window
    levels = w.controls.levels
    clock = [50.0]
    monkeypatch.setattr(controls.time, "monotonic", lambda: clock[0])
    start = w.params.levels
    levels.stepBy(1)
    clock[0] += 0.2
    levels.stepBy(1)  # the same run
    wait_result(w, levels=start + 2)
    clock[0] += 1.0
    levels.stepBy(-1)  # after a pause
    wait_result(w, levels=start + 1)
    assert w.model.undo() and w.params.levels == start + 2
    assert w.model.undo() and w.params.levels == start


# -- demos: every widget they name in view, every number they quote on screen ----------------
def _decimals(text):
    return len(text.split(".")[1]) if "." in text else 0


def _quoted(demo, numbers):
    """(placeholder, the text it puts in the paragraph, value, unit) of every number quoted; the
    unit is ``mm`` or ``%`` when the paragraph writes one after the number, else ``""``."""
    import string

    parts = list(string.Formatter().parse(demo.text))
    out = []
    for i, (_, name, spec, _) in enumerate(parts):
        if not name:
            continue
        after = parts[i + 1][0] if i + 1 < len(parts) else ""
        value = numbers[name]
        if isinstance(value, str):  # a phrase: the measured shares and lengths in it (not bare counts)
            out += [(name, t, float(t), u.strip()) for t, u in re.findall(r"(-?\d+(?:\.\d+)?)(%| mm)", value)]
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            text = format(value, spec or "")
            unit = "%" if text.endswith("%") else "mm" if after.startswith((" mm", "mm")) else ""
            out.append((name, text.rstrip("%"), float(text.rstrip("%")), unit))
    return out


def _on_screen_number(texts, quoted, value, unit=""):
    """Some number in ``texts``, in the same unit, rounds to what the paragraph says (both
    roundings allowed for)."""
    tol = 0.5 * 10 ** -_decimals(quoted)
    pattern = re.compile(r"-?\d+(?:\.\d+)?" + {"mm": r"(?= ?mm)", "%": r"(?=%)"}.get(unit, ""))
    for t in texts:
        for s in pattern.findall(t):
            if abs(float(s) - value) <= tol + 0.5 * 10 ** -_decimals(s) + 1e-9:
                return True
    return False


@pytest.mark.parametrize("name", [d.name for d in DEMOS])
def test_a_demo_shows_every_widget_it_names_and_every_number_it_quotes(make_window, wait_result, name):
    from motionviewer.demos import measure
    from motionviewer.gui.demo_panel import on_screen, screen_texts

    w = make_window(size=(1280, 720))
    demo = next(d for d in DEMOS if d.name == name)
    assert w.apply_demo(demo)
    wait_result(w)
    _settle()
    assert w.demo_text.highlighted_widgets
    assert w.grid.height() >= 360, "the views are squeezed by the demo's paragraph"
    assert w.demo_text.verticalScrollBar().maximum() == 0, "the paragraph needs scrolling"
    hidden = [type(x).__name__ for x in w.demo_text.highlighted_widgets if not on_screen(x)]
    assert not hidden, f"demo {name}: highlighted but not in view: {hidden}"
    numbers = measure(demo, w.session)
    quoted = _quoted(demo, numbers)
    assert quoted
    texts = screen_texts(w)
    missing = [(n, q) for n, q, v, u in quoted if n not in demo.shown_at and not _on_screen_number(texts, q, v, u)]
    assert not missing, f"demo {name}: quoted but not on screen: {missing}\n{texts}"
    for placeholder, changes in demo.shown_at.items():  # "at f = 1 ...": set it, and it is there
        assert w.model.update(**changes)
        wait_result(w, **changes)
        _settle()
        texts = screen_texts(w)
        for n, q, v, u in quoted:
            if n == placeholder:
                assert _on_screen_number(texts, q, v, u), f"demo {name}: {n} = {q} not on screen at {changes}"
        assert w.model.undo()
        wait_result(w)


def test_the_sparsity_demo_lights_the_joints_its_text_talks_about(make_window, wait_result):
    w = make_window(size=(1280, 720))
    assert w.apply_demo(next(d for d in DEMOS if d.name == "sparsity"))
    wait_result(w)
    assert w.model.inspector.enabled and w.inspector.enabled.isChecked()


def test_on_screen_is_false_behind_another_tab(window):
    from motionviewer.gui.demo_panel import on_screen, screen_texts

    w = window
    w.style_dock.raise_()
    _settle()
    label = w.controls.metric_labels["rmse_mm"]
    assert on_screen(w.style_meter) and not on_screen(label)
    assert label.text() not in screen_texts(w) or label.text() == "-"
    w.metrics_dock.raise_()
    _settle()
    assert on_screen(label) and not on_screen(w.style_meter)


# -- colours: readable on the background, one map per colouring, a legend for each, ghosts outlined
def _luminance(rgb):
    import numpy as np

    c = np.asarray(rgb, float) / 255.0
    c = np.where(c <= 0.03928, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    return float(c @ [0.2126, 0.7152, 0.0722])


def test_colour_maps_are_matplotlibs_and_their_low_end_stands_out_on_the_background():
    import numpy as np

    from motionviewer.render import BACKGROUND
    from motionviewer.render.skeleton import CMAPS, values_to_rgb

    mpl = pytest.importorskip("matplotlib")
    for key, (name, low, stops) in CMAPS.items():
        cm = mpl.colormaps[name]
        want = [tuple(int(round(255 * c)) for c in cm(x)[:3]) for x in np.linspace(low, 1.0, len(stops))]
        assert [tuple(s) for s in stops] == want, key
        darkest = values_to_rgb([0.0], cmap=key, clim=(0, 1))[0]
        contrast = (_luminance(darkest) + 0.05) / (_luminance(BACKGROUND) + 0.05)
        assert contrast >= 2.0, f"{key}: the low end is {contrast:.2f}x the background's luminance"
    assert CMAPS["energy"][0] != CMAPS["distance"][0]  # the two colourings are not one scale


def test_every_colouring_has_its_legend_and_ghosts_are_outlined(window):
    import numpy as np

    from motionviewer.render.skeleton import values_to_rgb

    w = window
    w.model.set_options(ghost_a=True, distance_from="b")
    w.model.set_inspector(enabled=True, clip="a")
    w.set_params(alpha=0.7)  # a new result must keep both colourings
    _settle()
    synth, a = w.views["synth"].stage, w.views["a"].stage
    assert synth.colour_bar.visible and synth.colour_bar.cmap == "distance" and synth.colour_bar.clim[1] >= 5
    assert a.colour_bar is not None and a.colour_bar.visible and a.colour_bar.cmap == "energy"
    energy_rgb = a.skeleton._joints.point_data["rgb"]
    ramp = values_to_rgb(np.linspace(0, 1, 256), cmap="energy", clim=(0, 1))
    near = np.abs(energy_rgb[:, None, :].astype(int) - ramp[None].astype(int)).max(-1).min(1)
    assert near.max() <= 2, "skeleton A is not coloured on the energy map after an alpha change"
    ghost = synth.ghosts["a"][0]
    assert ghost.outline_actor is not None and ghost.outline_actor.GetVisibility()
    assert ghost.outline_actor.GetProperty().GetOpacity() == 1.0 and ghost.opacity < 1.0
    w.model.set_inspector(enabled=False)
    _settle()
    assert not a.colour_bar.visible


def test_k_f_and_levels_are_explained_in_words(window):
    c = window.controls
    tips = {name: getattr(c, name).toolTip() for name in ("k", "f", "levels", "level")}
    assert "group of joints" in tips["k"] and "basic motion" in tips["k"]
    assert "fraction of the joints" in tips["f"] and "few joints" in tips["f"]
    assert "left over" in tips["levels"] and "basic motions" in tips["levels"]
    assert "exchange" in tips["level"]
    for name, tip in tips.items():
        assert not re.search(r"\bC\b", tip), f"{name}'s tooltip names the method's symbol C"


# -- a fast alpha ------------------------------------------------------------------------------
def test_an_alpha_change_builds_no_floor_and_asks_one_repaint_of_the_meter(window):
    w = window
    stage, meter = w.views["synth"].stage, w.style_meter
    alphas = [0.0, 0.15, 0.3, 0.45, 0.6, 0.75, 0.9, 1.0, 0.5]
    floors = stage.n_floor_builds
    for a in alphas:  # the result's path grows or shrinks with alpha: the floor grows once at most
        assert w.set_params(alpha=a)
    assert stage.n_floor_builds <= floors + 1
    floors, repaints = stage.n_floor_builds, meter.n_repaints_asked
    for a in alphas:
        assert w.set_params(alpha=a)
    assert stage.n_floor_builds == floors  # then it is kept
    assert 1 <= meter.n_repaints_asked - repaints <= len(alphas)
    assert w.style_meter.rows["knee_range_l"].result == pytest.approx(
        w.result.metrics["style"]["result"]["knee_range_l"])


def test_playback_keeps_real_time_and_says_when_it_drops_frames(window, qtbot):
    import time

    w, c = window, window.clock
    slow = lambda f: time.sleep(0.08)  # noqa: E731 - a frame that takes longer than the clip's 33 ms
    c.frame_changed.connect(slow)
    c.seek(0)
    c.play()
    t0 = time.perf_counter()
    qtbot.waitUntil(lambda: c.achieved_fps > 0 and time.perf_counter() - t0 > 1.5, timeout=10000)
    note = w.drop_note()
    frame, elapsed = c.frame, time.perf_counter() - t0
    c.pause()
    c.frame_changed.disconnect(slow)
    assert frame >= 0.6 * elapsed * c.fps  # the motion kept its speed: frames were skipped, not slowed
    assert c.dropped_share > 0.3 and "dropping" in note and f"{c.dropped_share:.0%}" in note


# -- one frame numbering -----------------------------------------------------------------------
def test_frames_are_counted_from_0_in_the_box_the_axis_the_time_and_the_clock(window):
    w = window
    w.clock.seek(40)
    _settle()
    assert w.bar.frame_box.value() == 40 and w.bar.slider.value() == 40
    assert w.plot.cursor_top.value() == 40  # the plot's x axis: frame 40 of A
    assert f"{40 / w.clock.fps:.2f} s" in w.bar.frame_label.text()
    assert w.bar.frame_box.minimum() == 0 and w.bar.frame_box.maximum() == w.clock.n_frames - 1
    w.bar.frame_box.setValue(0)
    assert w.clock.frame == 0 and w.views["a"].stage.frame == 0


# -- layout --------------------------------------------------------------------------------------
def test_layout_at_1280x720_with_advanced_open(window):
    w = window
    w.controls.set_advanced_open(True)
    _settle(10)
    assert w.grid.height() >= 360
    form = w.controls.advanced.layout()
    for row in range(form.rowCount()):
        label = form.itemAt(row, QtWidgets.QFormLayout.ItemRole.LabelRole)
        if label is not None and label.widget() is not None:
            lab = label.widget()
            assert lab.width() >= lab.sizeHint().width(), f"label cut: {lab.text()!r}"
    # the layer list does not scroll away: it is a tab of its own
    assert not w.controls_dock.widget().isAncestorOf(w.layer_list)


def test_the_window_shrinks_to_1024_px(window):
    w = window
    assert w.minimumSizeHint().width() <= 1024
    w.resize(1024, 720)
    _settle()
    assert w.width() == 1024
    bar = w.bar
    for x in (bar.play_button, bar.frame_box, bar.fps_label, bar.loop):
        assert x.mapTo(w, QtCore.QPoint(x.width(), 0)).x() <= w.width(), x


def test_no_blank_gap_under_the_parameters_at_1920x1080(make_window, wait_result):
    w = make_window("demo:neutral", "demo:limp-left", size=(1920, 1080))
    wait_result(w)
    _settle(10)
    want = w.controls.sizeHint().height()
    assert w.controls_dock.widget().viewport().height() <= want + 40, "blank gap under the parameters"


def test_a_preset_is_titled_by_its_description_not_its_id(make_window, wait_result):
    from motionviewer.demos.presets import load_presets

    w = make_window(size=(1280, 720))
    preset = next(iter(load_presets().values()))
    assert w.apply_demo(preset)
    wait_result(w)
    title = w.demo_text.toPlainText().splitlines()[0]
    assert title != preset.name and title.startswith(f"Preset {preset.name}: ")
    assert preset.description.split(":")[0].split(".")[0].strip() in title


def test_help_metrics_gives_the_style_meters_units():
    from motionviewer.core.style import FEATURES
    from motionviewer.gui.controls import metrics_help_html
    from motionviewer.gui.style_meter import LABELS, StyleRow

    text = metrics_help_html()
    for key, info in FEATURES.items():
        assert LABELS[key] in text
        unit = StyleRow(key, LABELS[key], info.unit).title.split()[-1]  # what the meter's row names
        assert {"mm": "mm", "°": "degrees"}[unit] in text
