"""``demo:`` names (motionviewer.sources) and the parameter presets (motionviewer.demos.presets)."""

from __future__ import annotations

import pytest

from motionviewer.core.errors import MotionViewerError, ParameterError
from motionviewer.core.gait import OPTION_RANGES, generate
from motionviewer.demos.presets import Preset, load_presets, presets_path
from motionviewer.params import Params
from motionviewer.sources import demo_motion, parse_demo_spec


# ---------------------------------------------------------------------------------------------
# demo: names

def test_demo_spec_parsing_and_options():
    assert parse_demo_spec("demo:neutral") == ("neutral", {})
    style, opts = parse_demo_spec("demo:limp-left?seed=3&speed=1.2")
    assert style == "limp-left" and opts == {"seed": 3, "speed": 1.2}
    assert isinstance(opts["seed"], int)
    assert parse_demo_spec("DEMO:Old?step-length=0.8")[1] == {"step_length": 0.8}
    m = demo_motion("demo:sad?duration=4&fps=60&seed=2")
    assert m.n_frames == 240 and m.fps == 60.0
    assert m.name == "demo:sad?duration=4&fps=60&seed=2" and m.source == m.name
    assert m.meta["style"] == "sad" and m.meta["options"] == {"duration": 4.0, "fps": 60.0, "seed": 2}
    assert demo_motion("demo:neutral").name == "demo:neutral"
    # the name is a pure function of the clip: cached
    assert demo_motion("demo:neutral?seed=1") is demo_motion("demo:neutral?seed=1")


@pytest.mark.parametrize("spec, words", [
    ("demo:limp", ["unknown demo clip", "neutral", "limp-left", "angry"]),
    ("demo:", ["unknown demo clip"]),
    ("demo:neutral?colour=red", ["unknown demo option", "seed in [0,", "speed in [0.5, 2.0]"]),
    ("demo:neutral?speed=9", ["speed must be in [0.5, 2.0]"]),
    ("demo:neutral?speed=fast", ["speed must be a number in [0.5, 2.0]", "'fast'"]),
    ("demo:neutral?seed=1.5", ["seed must be an integer"]),
    ("demo:neutral?seed=-1", ["seed must be in [0,"]),
    ("demo:neutral?noise=nan", ["noise must be a finite number"]),
    ("demo:neutral?seed=1&seed=2", ["given twice"]),
    ("demo:neutral?seed", ["cannot read the options"]),
    ("demo:neutral?duration=0.1", ["duration must be in [1.0, 600.0]"]),
])
def test_bad_demo_specs_name_the_allowed_values(spec, words):
    with pytest.raises(MotionViewerError) as info:
        demo_motion(spec)
    assert isinstance(info.value, ParameterError)
    for w in words:
        assert w in str(info.value)


def test_generate_checks_its_arguments():
    with pytest.raises(ParameterError, match="styles are neutral, limp-left"):
        generate("jolly")
    for key, (low, high, integer) in OPTION_RANGES.items():
        with pytest.raises(ParameterError, match=key):
            generate("neutral", **{key: high * 2 + 1})
    with pytest.raises(ParameterError, match="step_length"):
        generate("neutral", step_length="long")
    with pytest.raises(ParameterError, match=r"at most 36000 frames .* got 600 s at 240 fps = 144000 frames"):
        demo_motion("demo:neutral?duration=600&fps=240")


def test_open_motion_reaches_the_demo_clips():
    from motionviewer.sources import open_motion

    m = open_motion("demo:angry?seed=7")
    assert m.name == "demo:angry?seed=7" and m.n_joints == 20
    with pytest.raises(ParameterError, match="unknown demo clip"):
        open_motion("demo:nope")


# ---------------------------------------------------------------------------------------------
# presets

def test_the_presets_file_has_the_papers_experiment_and_valid_entries():
    from motionviewer.datasets import parse_name

    presets = load_presets()
    assert presets_path().is_file()
    paper = presets["paper"]
    assert isinstance(paper, Preset)
    assert (paper.a, paper.b, paper.mode, paper.alpha, paper.k, paper.f) == \
        ("demo:neutral", "demo:limp-left", "blend", 0.5, 10, 0.1)
    assert any(p.mode == "exchange" for p in presets.values())
    assert presets["paper-exchange"].params.level == 1  # the first basic motion, counted from 1
    for p in presets.values():
        assert isinstance(p.params, Params) and Params(**p.params.as_dict()).validate() == p.params
        assert p.description
        for spec in (p.a, p.b):
            if spec.startswith("demo:"):
                parse_demo_spec(spec)
            else:
                parse_name(spec)


@pytest.mark.parametrize("text, words", [
    ("", ["needs [presets.<name>] tables"]),
    ("[presets.x]\na = 'demo:neutral'\n", ["preset 'x'", "b must name a clip"]),
    ("[presets.x]\na = 'demo:neutral'\nb = 'demo:old'\nmode = 'mix'\n", ["mode must be"]),
    ("[presets.x]\na = 'demo:neutral'\nb = 'demo:old'\nalpha = 2\n", ["preset 'x'", "alpha must be in [0.0, 1.0]"]),
    ("[presets.x]\na = 'demo:neutral'\nb = 'demo:old'\nlevels = 2\nlevel = 3\n", ["level (the exchanged basic motion) must be in [1, 2]", "raise --levels"]),
    ("[presets.x]\na = 'demo:neutral'\nb = 'demo:old'\nspeed = 2\n", ["unknown parameters speed", "the parameters are mode, alpha"]),
    ("[presets.x\n", ["not valid TOML"]),
    ("[presets.x]\na = 'demo:neutral'\nb = 'demo:old'\nsynthesis = 'magic'\n", ["synthesis must be one of difference"]),
])
def test_bad_presets_files_are_clear_errors(tmp_path, text, words):
    path = tmp_path / "demos.toml"
    path.write_text(text)
    with pytest.raises(MotionViewerError) as info:
        load_presets(path)
    for w in words:
        assert w in str(info.value)
    with pytest.raises(MotionViewerError, match="not found"):
        load_presets(tmp_path / "missing.toml")
