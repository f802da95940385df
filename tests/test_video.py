"""Video export off-screen: the file, its frame count and size; cancel and errors leave no file."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from motionviewer.core.errors import ParameterError
from motionviewer.core.io import load_motion
from motionviewer.core.pipeline import Params, Session
from motionviewer.export.video import (
    ExportCancelled, parse_size, short_names, synthesis_panels, synthesis_video, video_frame_indices, write_video)


@pytest.fixture(scope="module")
def result(bandai_normal, bandai_old):
    return Session(load_motion(bandai_normal), load_motion(bandai_old)).synthesize(Params())


def read_frames(path):
    import imageio.v3 as iio

    return iio.imread(path)


def leftovers(folder):
    return [n for n in os.listdir(folder) if ".part" in n]


@pytest.mark.parametrize("suffix,size", [(".mp4", (320, 120)), (".gif", (300, 110))])
def test_short_video_has_the_frames_and_size_asked(result, tmp_path, suffix, size):
    out = tmp_path / f"walk{suffix}"
    calls = []
    info = synthesis_video(out, result, size=size, frames=6, progress=lambda d, t: calls.append((d, t)))
    assert out.is_file() and info["n_frames"] == 6
    frames = read_frames(out)
    assert frames.shape[0] == 6
    assert frames.shape[1:3] == (size[1], size[0])
    assert calls[0] == (0, 6) and calls[-1] == (6, 6) and len(calls) == 7
    # something was drawn: the frame is not one flat colour, and it changes over time
    assert frames[0].std() > 5
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 0.1
    assert leftovers(tmp_path) == []
    assert oct(out.stat().st_mode & 0o777) != oct(0o600)  # shared like any file, not private


def test_cancel_leaves_no_file_and_keeps_the_old_one(result, tmp_path):
    out = tmp_path / "walk.mp4"
    out.write_bytes(b"old video")
    with pytest.raises(ExportCancelled, match="cancelled after 3 of"):
        synthesis_video(out, result, size=(160, 64), frames=10, progress=lambda d, t: d < 3)
    assert out.read_bytes() == b"old video"
    assert leftovers(tmp_path) == []
    new = tmp_path / "new.gif"
    with pytest.raises(ExportCancelled):
        synthesis_video(new, result, size=(160, 64), frames=10, progress=lambda d, t: False)
    assert not new.exists() and leftovers(tmp_path) == []


def test_fps_resamples_the_timeline(result):
    a = result.prepared.a  # 30 fps
    idx = video_frame_indices(a, fps=15)
    assert idx[1] == 2 and len(idx) == a.n_frames // 2 + a.n_frames % 2
    assert len(video_frame_indices(a, fps=30, n_frames=5)) == 5
    assert video_frame_indices(a, fps=60)[-1] == a.n_frames - 1


def test_panels_and_captions(result):
    motions, captions = synthesis_panels(result)
    assert [m.n_frames for m in motions] == [result.prepared.n_frames] * 3
    p = result.params
    assert "alpha=0.5" in captions[2] and f"k={p.k}" in captions[2] and f"f={p.f:g}" in captions[2]
    assert short_names("dataset-1_walk_normal_001", "dataset-1_walk_old_001") == ("normal_001", "old_001")
    _, own = synthesis_panels(result, b_timing="own")
    assert "timing" not in own[1]


@pytest.mark.parametrize("kwargs,match", [
    ({"size": (161, 64)}, "even width"),
    ({"fps": 0}, "fps must be"),
    ({"frames": 0}, "frames must be"),
])
def test_bad_options_are_refused_before_rendering(result, tmp_path, kwargs, match):
    opts = {"size": (160, 64), **kwargs}
    with pytest.raises(ParameterError, match=match):
        synthesis_video(tmp_path / "x.mp4", result, **opts)
    assert os.listdir(tmp_path) == []


def test_bad_names(result, tmp_path):
    with pytest.raises(ParameterError, match="mp4 or .gif"):
        write_video(tmp_path / "x.avi", [result.motion])
    with pytest.raises(ParameterError, match="WIDTHxHEIGHT"):
        parse_size("big")
    with pytest.raises(ParameterError, match="16..8192"):
        parse_size("10x10")
    assert parse_size("960x360") == (960, 360)


def test_video_command(bandai_normal, bandai_old, tmp_path, capsys):
    from motionviewer.cli import main

    out = tmp_path / "cli.gif"
    rc = main(["video", str(bandai_normal), str(bandai_old), "--out", str(out), "--frames", "4",
               "--size", "240x90", "--fps", "10", "--alpha", "0.8", "--no-progress"])
    assert rc == 0 and read_frames(out).shape == (4, 90, 240, 3)
    assert "4 frames at 10 fps" in capsys.readouterr().out
    # the sidecar rebuilds the same result through synth --params
    side = json.loads((tmp_path / "cli.gif.json").read_text())
    assert side["params"]["alpha"] == 0.8 and side["video"]["n_frames"] == 4
    assert main(["synth", "--params", str(tmp_path / "cli.gif.json"), "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["rmse_mm"] == side["rmse_mm"] and again["params"] == side["params"]
    rc = main(["video", str(bandai_normal), str(bandai_old), "--out", str(tmp_path / "y.mp4"), "-f", "1.5"])
    assert rc == 2 and "f must be in" in capsys.readouterr().err
    assert not (tmp_path / "y.mp4").exists()


def test_oversized_gif_points_to_mp4(result, tmp_path):
    with pytest.raises(ParameterError, match="write an .mp4"):
        synthesis_video(tmp_path / "huge.gif", result, size=(4000, 2000), fps=120)
    assert os.listdir(tmp_path) == []


def test_caption_names_the_synthesis_and_feet():
    from motionviewer.core.pipeline import Params
    from motionviewer.export.video import params_caption

    assert params_caption(Params()).endswith(" difference")
    assert params_caption(Params(carry="1,2")).endswith(" difference carry=1,2")
    assert params_caption(Params(synthesis="interpolate", feet="floor")).endswith(" interpolate feet=floor")
    assert params_caption(Params(synthesis="paper", feet="off")).endswith(" paper feet=off")


def test_the_exchange_caption_fits_its_panel():
    """Issue 12, item 6: the exchange video's caption line ran past the panel's right edge."""
    from motionviewer.core.pipeline import Session
    from motionviewer.export.video import caption_font_size, synthesis_panels
    from motionviewer.params import Params
    from motionviewer.render.offscreen import Scene
    from motionviewer.sources import open_motion

    a, b = open_motion("demo:neutral"), open_motion("demo:limp-left")
    r = Session(a, b).synthesize(Params(mode="exchange", alpha=0.5))
    motions, captions = synthesis_panels(r)
    assert "exchange" in captions[2]
    size = (1280, 480)
    fs = caption_font_size(size, [(motions, captions)])
    assert 8 <= fs < 20  # the old rule's 20 ran past the edge
    with Scene(motions, captions, size=size, font_size=fs) as scene:
        img = scene.render(0)
    text = img[:70].min(axis=2) > 170  # caption text is light on the dark background
    panel = size[0] // 3
    for i in range(3):  # no caption pixel in the last 8 columns of any panel, text in the first ones
        assert not text[:, (i + 1) * panel - 8:(i + 1) * panel].any()
        assert text[:, i * panel:i * panel + 60].any()


def test_the_progress_bar_ends_at_the_last_frame(capsys):
    """Issue 24: the bar stopped at 239/240 (tqdm draws at most every 0.1 s; the last update was not drawn)."""
    from motionviewer.commands.video import progress_bar

    progress, close = progress_bar(True, "x.mp4")
    assert progress is not None
    for done in range(241):
        assert progress(done, 240)
    close()
    assert "240/240" in capsys.readouterr().err
