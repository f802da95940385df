"""Guided demos: every scene's paragraph fills from live numbers, on the built-in and real clips."""

from __future__ import annotations

import math
import string

import pytest

from motionviewer.core.errors import ParameterError
from motionviewer.core.io import load_motion
from motionviewer.core.pipeline import Session
from motionviewer.demos import DEMOS, HIGHLIGHTS, demo_names, explain, get_demo, measure


def placeholders(text):
    return {f for _, f, _, _ in string.Formatter().parse(text) if f}


def test_demos_are_well_formed():
    names = demo_names()
    assert len(names) == len(set(names)) == 6
    for d in DEMOS:
        assert d.highlight in HIGHLIGHTS
        d.make_params()  # valid parameters
        assert len(d.text) > 200 and d.title


def test_demo_names_do_not_collide_with_presets():
    from motionviewer.demos.presets import load_presets

    assert not set(demo_names()) & set(load_presets())


def test_unknown_demo():
    with pytest.raises(ParameterError, match="the demos are dtw, component"):
        get_demo("nope")


@pytest.fixture(scope="module")
def builtin_session():
    from motionviewer.sources import open_motion

    return Session(open_motion("demo:neutral"), open_motion("demo:limp-left"))


@pytest.mark.parametrize("name", [d.name for d in DEMOS])
def test_paragraph_fills_with_live_numbers(name, builtin_session):
    demo, text, numbers = explain(name, builtin_session)
    assert placeholders(demo.text) <= set(numbers)
    assert "{" not in text
    for k, v in numbers.items():
        if isinstance(v, float):
            assert math.isfinite(v), k


def test_numbers_are_the_sessions(builtin_session):
    demo = get_demo("bones")
    numbers = measure(demo, builtin_session)
    m = builtin_session.synthesize(demo.make_params()).metrics
    assert numbers["bone_before"] == m["bone_error_before_mm"] and numbers["skate_after"] == m["foot_skate_mm"]
    assert numbers["bone_before"] > numbers["bone_after"]
    comp = measure(get_demo("component"), builtin_session)
    assert comp["n_lit"] == len(comp["lit_joints"]) >= 1
    sp = measure(get_demo("sparsity"), builtin_session)
    assert sp["rmse_sparse"] > sp["rmse_dense"] >= sp["bound"] * 0.999


@pytest.mark.parametrize("name", [d.name for d in DEMOS])
def test_demos_on_real_clips(name, bandai_normal, bandai_old):
    session = _real_session(bandai_normal, bandai_old)
    _, text, numbers = explain(name, session)
    assert "{" not in text
    if name == "dtw":
        assert numbers["n_a"] == 195 and numbers["path_len"] >= numbers["n_a"]


_SESSIONS = {}


def _real_session(a, b):
    key = (str(a), str(b))
    if key not in _SESSIONS:
        _SESSIONS[key] = Session(load_motion(a), load_motion(b))
    return _SESSIONS[key]
