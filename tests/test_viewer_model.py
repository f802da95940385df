"""The viewer's model without Qt: stages, events, the camera policy, demos and the bugs the
window had when it held these rules (each a regression test here)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from motionviewer import viewer as vm
from motionviewer.core.io import load_motion
from motionviewer.core.pipeline import Session
from motionviewer.demos import DEMOS
from motionviewer.params import Params


class Recorder:
    """Every event the model emits, in order."""

    def __init__(self, model):
        self.events = []
        model.subscribe(self.events.append)

    def of(self, kind):
        return [e for e in self.events if isinstance(e, kind)]

    def clear(self):
        self.events.clear()


@pytest.fixture(scope="module")
def clips(bandai_normal, bandai_old):
    return load_motion(bandai_normal), load_motion(bandai_old)


@pytest.fixture
def model(clips):
    m = vm.ViewerModel()
    ma, mb = clips
    session, prepared = vm.prepare_pair(ma, mb, m.params)
    m.set_pair(ma, mb, session, prepared)
    return m


def test_the_model_needs_no_qt():
    # the model module and what it imports never pull in a GUI toolkit
    import importlib
    import subprocess

    code = ("import sys, motionviewer.viewer; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('qtpy', 'PySide6', 'PyQt5', 'pyvista', 'vtk')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    importlib.import_module("motionviewer.viewer")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_a_new_pair_synthesises_and_resets_every_camera(clips):
    m = vm.ViewerModel()
    rec = Recorder(m)
    ma, mb = clips
    m.set_pair(ma, mb, *vm.prepare_pair(ma, mb, m.params))
    kinds = [type(e) for e in rec.events]
    assert kinds[:3] == [vm.PairOpened, vm.CamerasReset, vm.ParamsChanged]
    assert rec.of(vm.CamerasReset)[0].views == ("a", "b", "synth")
    ready = rec.of(vm.ResultReady)
    assert len(ready) == 1 and ready[0].reset_camera and ready[0].new_decomposition
    want = Session(ma, mb).synthesize(Params()).motion.positions
    assert np.allclose(m.result.motion.positions, want)


def test_bug_camera_kept_after_a_new_pair(model, clips):
    """The synthesised view kept the old pair's camera (seen from the other side) until Reset
    cameras: now every new pair resets all three, the synthesised one on its first result."""
    rec = Recorder(model)
    model.update(alpha=0.3)
    assert not rec.of(vm.ResultReady)[-1].reset_camera  # a parameter change keeps the user's view
    ma, mb = clips
    rec.clear()
    model.set_pair(mb, ma, *vm.prepare_pair(mb, ma, model.params))
    assert "synth" in rec.of(vm.CamerasReset)[0].views
    assert rec.of(vm.ResultReady)[0].reset_camera


def test_bug_camera_kept_after_a_demo(model):
    rec = Recorder(model)
    demo = next(d for d in DEMOS if d.name == "blend")
    scene = vm.scene_of(demo)
    model.specs = {"a": demo.a, "b": demo.b}  # the pair is open: apply_scene works on it
    assert model.apply_scene(scene, measure=False)
    assert rec.of(vm.CamerasReset) and rec.of(vm.CamerasReset)[-1].views == vm.VIEW_NAMES


def test_linked_cameras_follow_and_unlinked_do_not(model):
    assert model.camera_followers("a") == ("b", "synth")
    model.set_options(link=False)
    assert model.camera_followers("a") == ()


def test_only_the_invalidated_stages_rerun(model, monkeypatch):
    rec = Recorder(model)
    calls = []
    session = model.session
    real = session.decompose
    monkeypatch.setattr(session, "decompose", lambda p=None: calls.append(p) or real(p))
    model.update(alpha=0.8)
    assert rec.of(vm.ParamsChanged)[-1].stages == {"alpha"} and not rec.of(vm.DecompositionStarted)
    model.update(mode="exchange")
    assert rec.of(vm.ParamsChanged)[-1].stages == {"blend", "alpha"} and not rec.of(vm.DecompositionStarted)
    model.update(k=6)
    assert rec.of(vm.ParamsChanged)[-1].stages == {"decompose", "blend", "alpha"}
    assert rec.of(vm.DecompositionStarted)[-1].params.k == 6 and calls
    assert model.result.params.k == 6
    n = len(rec.of(vm.AlignmentChanged))
    model.update(dtw_open=not model.params.dtw_open)
    assert len(rec.of(vm.AlignmentChanged)) == n + 1 and model.prepared.alignment is not None


def test_validation_happens_once_per_change(model, monkeypatch):
    from motionviewer.core import params as table

    count = []
    real = table.Spec.check
    monkeypatch.setattr(table.Spec, "check", lambda self, *a, **k: count.append(self.name) or real(self, *a, **k))
    model.update(alpha=0.25)
    assert model.result.params.alpha == 0.25
    assert count.count("alpha") == 1  # not once per stage of the Session


def test_an_impossible_value_changes_nothing_and_says_why(model):
    rec = Recorder(model)
    before = model.params
    assert not model.update(levels=2, level=3, mode="exchange")
    assert model.params == before
    failed = rec.of(vm.Failed)
    assert failed and "raise --levels" in failed[0].text
    assert rec.of(vm.ParamsChanged)[-1].params == before  # widgets go back to the kept values


def test_bug_exchange_forces_alpha_and_loses_the_users(model):
    """Switching to exchange set alpha to 1 and switching back left it at 1: the user's 0.5 was lost."""
    model.update(alpha=0.35)
    model.update(mode="exchange")
    assert model.params.alpha == 1.0  # an exchange swaps the basic motion unless told otherwise
    model.update(alpha=0.7)  # exchange alpha of the user's own: kept while in exchange
    model.update(mode="blend")
    assert model.params.alpha == 0.35
    model.update(mode="exchange", alpha=0.4)  # given with the switch: taken as given
    assert model.params.alpha == 0.4


def test_bug_caption_hides_m_in_blend_mode_and_counts_levels_from_one():
    """m = 3 stayed on in blend mode without the caption saying so; exchange said 1/3 next to level=0."""
    assert "m=3" in vm.caption(Params(levels=3).validate())
    assert "m=" not in vm.caption(Params(levels=1).validate())
    text = vm.caption(Params(mode="exchange", levels=3, level=1).validate())
    assert "exchange 1/3" in text and "level=0" not in text
    assert "(paper)" in vm.caption(Params(synthesis="paper").validate())  # says which synthesis ran


def test_fewer_basic_motions_bring_the_exchanged_one_down(model):
    model.update(mode="exchange", levels=3, level=3)
    assert model.params.level == 3
    model.update(levels=2)
    assert model.params.level == 2 and model.result.params.level == 2


def test_bug_demo_state_leaks_into_the_next_demo(model):
    """Colour joints by energy, turned on by one demo, stayed on through the next four."""
    model.specs = {"a": DEMOS[0].a, "b": DEMOS[0].b}
    component = next(d for d in DEMOS if d.highlight == "component")
    assert model.apply_scene(vm.scene_of(component), measure=False)
    assert model.inspector.enabled and model.inspector.component == component.options["component"]
    model.set_options(trails=False)
    model.update(reading="literal", k=8)  # the user plays with the scene
    exchange = next(d for d in DEMOS if d.name == "exchange")
    assert model.apply_scene(vm.scene_of(exchange), measure=False)
    assert model.inspector == vm.InspectorState()  # off again
    assert model.options == vm.ViewOptions()
    # every parameter the demo does not set is the default again
    assert model.params == Params.from_dict(exchange.params)
    assert model.params.reading == "consistent" and model.params.k == Params().k


def test_bug_inspector_cursor_for_clip_b_sits_at_bs_matched_frame(model):
    """With clip B in the inspector, the weight-curve cursor sat at A's frame."""
    idx = vm.matched_index(model.prepared.alignment.path, model.n_frames)
    frame = 60
    assert idx[frame] != frame  # the pair is not in step: the bug would show here
    assert model.inspector_frame(frame) == frame
    model.set_inspector(enabled=True, clip="b")
    assert model.inspector_frame(frame) == int(idx[frame])
    x = model.weight_frames()
    assert x.shape == (model.n_frames,) and x[frame] == idx[frame]
    assert np.all(np.diff(x) >= 0)  # B's own frames, in order


def test_decomposition_in_a_worker_drops_stale_results(clips):
    jobs = []
    m = vm.ViewerModel(submit=lambda job, params: jobs.append((job, params)))
    ma, mb = clips
    m.set_pair(ma, mb, *vm.prepare_pair(ma, mb, m.params))
    assert m.busy and m.result is None
    job, params = jobs.pop()
    job()
    m.update(k=7)  # the user moved on while it ran
    assert not m.decomposed(params)  # stale: not shown
    job7, p7 = jobs.pop()
    job7()
    assert m.decomposed(p7) and m.result.params.k == 7 and not m.busy


def test_failures_are_events_not_exceptions(clips):
    m = vm.ViewerModel()
    rec = Recorder(m)
    assert not m.open_pair("no/such/file.bvh", "demo:neutral")
    assert rec.of(vm.Failed) and "no such file" in rec.of(vm.Failed)[0].text
    assert m.session is None


def test_reset_parameters(model):
    model.update(alpha=0.9, k=6)
    assert model.reset_params() and model.params == Params()


def test_recent_list():
    assert vm.push_recent(["x", "y", "z"], "y", 10) == ["y", "x", "z"]
    assert vm.push_recent([str(i) for i in range(12)], "new", 10)[0] == "new"
    assert len(vm.push_recent([str(i) for i in range(12)], "new", 10)) == 10


def test_undo_and_redo_of_parameter_changes(model):
    rec = Recorder(model)
    start = model.params
    assert not model.can_undo and not model.undo()
    for a in (0.51, 0.55, 0.6, 0.7):  # one drag of the alpha slider
        model.update(alpha=a, edit="drag 1")
    model.update(k=8)
    model.update(mode="exchange")
    assert model.undo() and model.params.mode == "blend" and model.params.k == 8
    assert model.undo() and model.params.k == start.k and model.params.alpha == 0.7
    assert model.undo() and model.params == start  # the whole drag is one step
    assert not model.can_undo and model.can_redo
    assert model.result.params == start  # what is shown follows
    assert model.redo() and model.params.alpha == 0.7
    model.update(f=0.2)  # a new change forgets the redo branch
    assert not model.can_redo
    assert rec.of(vm.HistoryChanged)[-1] == vm.HistoryChanged(True, False)


def test_reset_parameters_is_one_undoable_step(model):
    model.update(alpha=0.9)
    model.update(k=6)
    assert model.reset_params() and model.params == Params()
    assert model.undo() and (model.params.alpha, model.params.k) == (0.9, 6)


def test_ghosts_are_view_options_a_demo_resets(model):
    model.set_options(ghost_a=True)
    assert model.options.ghost_a and not model.options.ghost_b
    model.specs = {"a": DEMOS[0].a, "b": DEMOS[0].b}
    assert model.apply_scene(vm.scene_of(DEMOS[0]), measure=False)
    assert not model.options.ghost_a


def test_camera_presets_are_events_for_every_view(model):
    rec = Recorder(model)
    model.camera_preset("top")
    assert rec.of(vm.CameraPreset) == [vm.CameraPreset("top", vm.VIEW_NAMES)]
    with pytest.raises(ValueError):
        model.camera_preset("diagonal")


def test_joint_distances_from_a_and_b(model):
    d_a = model.joint_distances_mm("a")
    assert d_a.shape == (model.n_frames, len(model.result.prepared.joint_names))
    assert np.isclose(d_a.mean(), model.result.metrics["distance_to_a_mm"], rtol=0.05)
    model.update(alpha=0.0)
    assert model.joint_distances_mm("a").max() < 1.0  # alpha = 0 is A
    assert model.joint_distances_mm("b").mean() > 5.0
    assert model.joint_distances_mm(None) is None


def test_undo_takes_back_one_edit_not_every_change_of_a_field(model):
    start = model.params.alpha
    model.update(alpha=0.2)  # typed
    model.update(alpha=0.8)  # typed again, later: a separate edit (issue 23: 0.2 was lost)
    assert model.undo() and model.params.alpha == 0.2
    assert model.undo() and model.params.alpha == start
    for i in range(5):  # five separate edits, five steps
        model.update(alpha=0.1 * (i + 1))
    for i in reversed(range(4)):
        assert model.undo() and model.params.alpha == pytest.approx(0.1 * (i + 1))
    # two drags of the same slider, one after the other: two steps
    for a in (0.61, 0.62, 0.63):
        model.update(alpha=a, edit=1)
    for a in (0.71, 0.72):
        model.update(alpha=a, edit=2)
    assert model.undo() and model.params.alpha == 0.63
    assert model.undo() and model.params.alpha == pytest.approx(0.1)
    # after an undo, a change with the last gesture's id still starts a step of its own
    model.update(alpha=0.33, edit=2)
    assert model.undo() and model.params.alpha == pytest.approx(0.1)
