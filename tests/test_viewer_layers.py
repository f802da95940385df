"""The layer list's and the colour bar's rules in the Qt-free viewer model (no display)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from motionviewer import viewer as vm
from motionviewer.core.errors import MotionViewerError


def test_layers_default_and_ghost_visibility_is_one_flag():
    o = vm.ViewOptions()
    assert [o.layer(n).visible for n in vm.LAYER_NAMES] == [True, False, False, True, True]
    assert o.layer("ghost_a").opacity == 0.3 and o.layer("ghost_a").color == vm.GHOST_COLORS["ghost_a"]
    assert o.layer("synth").color is None  # the side colours
    o2 = o.with_layer("ghost_a", visible=True)
    assert o2.ghost_a and o2.layer("ghost_a").visible and o2.styles == ()  # only a flag changed
    assert not o2.with_layer("ghost_a", visible=False).ghost_a


def test_set_layer_checks_values_and_emits():
    m = vm.ViewerModel()
    seen = []
    m.subscribe(seen.append)
    assert m.set_layer("synth", opacity=0.25, color=(1, 2, 3))
    assert m.options.layer("synth") == vm.Layer(True, 0.25, (1, 2, 3))
    assert isinstance(seen[-1], vm.OptionsChanged)
    for bad in ({"opacity": 1.5}, {"opacity": -0.1}, {"color": (1, 2)}, {"color": (0, 0, 256)}, {"color": "red"}):
        assert not m.set_layer("synth", **bad)
        assert isinstance(seen[-1], vm.Failed)
    assert not m.set_layer("floor", visible=False)
    assert m.options.layer("synth") == vm.Layer(True, 0.25, (1, 2, 3))  # nothing changed
    m.reset_layer("synth")
    assert m.options.layer("synth") == vm.Layer() and m.options.styles == ()


def test_options_record_round_trip_and_damaged_records():
    o = (vm.ViewOptions(trails=False, distance_from="b").with_layer("ghost_b", visible=True, opacity=0.6)
         .with_layer("a", visible=False, color=(9, 9, 9)))
    assert vm.ViewOptions.from_record(json.loads(json.dumps(o.as_record()))) == o
    assert vm.ViewOptions.from_record("nonsense") == vm.ViewOptions()
    damaged = {"follow": "yes", "distance_from": "c", "layers": {"synth": {"opacity": 9}, "x": {}, "b": [1]}}
    assert vm.ViewOptions.from_record(damaged) == vm.ViewOptions()


def test_a_demo_resets_the_layers():
    m = vm.ViewerModel()
    m.set_layer("synth", opacity=0.5)
    scene = vm.DemoScene("d", "d", None, None, m.params)
    m.apply_scene(scene, measure=False)
    assert m.options.layer("synth").opacity == 1.0


@pytest.mark.parametrize("p95, top, step", [(60, 60, 20), (25.7, 30, 10), (0.01, 6, 2), (3, 6, 2),
                                            (999, 1000, 250), (7, 8, 2)])
def test_colour_bar_range_is_round(p95, top, step):
    assert vm.nice_ceiling(np.full(20, p95)) == (pytest.approx(top), pytest.approx(step))


def test_colour_bar_has_a_floor_of_a_few_mm():
    # at alpha = 1 the result is within rounding of B: noise must not fill the bar (issue 23)
    assert vm.nice_ceiling(np.full(20, 0.4))[0] >= vm.DISTANCE_FLOOR_MM >= 3
    assert vm.nice_ceiling(np.full(20, 0.4), floor_mm=1.0)[0] == 1.0


def test_colour_bar_range_ignores_an_odd_frame_and_non_finite_values():
    d = np.concatenate([np.full(99, 20.0), [500.0], [np.nan]])
    top, step = vm.nice_ceiling(d)
    assert top == 20 and step == 5
    assert vm.nice_ceiling(np.array([])) == (6.0, 2.0)


def test_distance_colouring_follows_the_option():
    m = vm.ViewerModel()
    assert m.open_pair("demo:neutral", "demo:limp-left")
    assert m.distance_colouring() is None
    m.set_options(distance_from="a")
    which, d, clim, step = m.distance_colouring()
    assert which == "a" and d.shape == m.result.motion.positions.shape[:2] and clim[0] == 0
    assert clim[1] >= np.percentile(d, 95) and clim[1] / step in (3, 4, 5)
    with pytest.raises(MotionViewerError):
        vm.default_layer("floor")
