"""Parameter sweeps: value parsing, one synthesis per value, the error plot and the sweep video."""

from __future__ import annotations

import json

import numpy as np
import pytest

from motionviewer.cli import main
from motionviewer.commands.sweep import parse_values, run_sweep, sweep_records
from motionviewer.core.errors import ParameterError
from motionviewer.core.io import load_motion
from motionviewer.core.pipeline import Params, Session


def test_parse_values():
    assert parse_values("0,0.1,...,1") == [0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
    assert parse_values("0.25, 0.5") == [0.25, 0.5]
    assert parse_values("2,4,...,11", integer=True) == [2, 4, 6, 8, 10, 11]
    assert parse_values("1,0.75,...,0") == [1, 0.75, 0.5, 0.25, 0.0]
    for bad, match in [("", "at least one"), ("a,b", "not a number"), ("0,...,1", "first,second"),
                       ("0,0,...,1", "never reaches"), ("1,2,...,0", "never reaches"), ("nan", "finite"),
                       ("0,0.001,...,1", "at most")]:
        with pytest.raises(ParameterError, match=match):
            parse_values(bad)
    with pytest.raises(ParameterError, match="whole numbers"):
        parse_values("1,2.5", integer=True)


@pytest.fixture(scope="module")
def session(bandai_normal, bandai_old):
    return Session(load_motion(bandai_normal), load_motion(bandai_old))


def test_sweep_f_error_falls_to_the_svd_bound(session):
    results = run_sweep(session, Params(), "f", [0.1, 0.5, 1.0])
    recs = sweep_records(results, "f")
    assert [r["value"] for r in recs] == [0.1, 0.5, 1.0]
    rmse = [r["rmse_mm"] for r in recs]
    assert rmse[0] > rmse[1] > rmse[2]  # more non-zeros, less error
    assert recs[2]["ratio_to_svd_bound"] == pytest.approx(1.0, abs=0.02)  # f = 1 reaches the bound
    assert len({r["svd_bound_mm"] for r in recs}) == 1  # the bound depends on k, not f
    json.dumps(recs)  # JSON-ready


def test_out_of_range_values_fail_before_any_work(session):
    with pytest.raises(ParameterError, match=r"f must be in \[0.0, 1.0\]"):
        run_sweep(session, Params(), "f", [0.5, 1.5])
    with pytest.raises(ParameterError, match="k must be in"):
        run_sweep(session, Params(), "k", [0, 5])
    with pytest.raises(ParameterError, match="needs --mode exchange"):
        run_sweep(session, Params(), "level", [0])
    with pytest.raises(ParameterError, match="cannot sweep"):
        run_sweep(session, Params(), "reading", ["literal"])


def test_sweep_command_plot_and_video(bandai_normal, bandai_old, tmp_path, capsys):
    plot = tmp_path / "errors.png"
    video = tmp_path / "sweep.gif"
    rc = main(["sweep", str(bandai_normal), str(bandai_old), "--param", "k", "--values", "2,6,...,10",
               "--plot", str(plot), "--out", str(video), "--frames", "3", "--size", "240x90", "--no-progress", "--json"])
    assert rc == 0
    rec = json.loads(capsys.readouterr().out)
    assert [v["value"] for v in rec["values"]] == [2, 6, 10]
    bounds = [v["svd_bound_mm"] for v in rec["values"]]
    assert bounds[0] > bounds[1] > bounds[2]  # a higher rank fits better
    from PIL import Image

    img = np.asarray(Image.open(plot).convert("RGB"))
    assert img.shape[0] > 200 and img.std() > 10  # a drawn plot, not an empty canvas
    import imageio.v3 as iio

    frames = iio.imread(video)
    assert frames.shape == (9, 90, 240, 3)  # three values x three frames
    assert rec["written"]["video"]["n_frames"] == 9
    assert [p.name for p in tmp_path.iterdir() if ".part" in p.name] == []


def test_sweep_command_errors(bandai_normal, bandai_old, tmp_path, capsys):
    rc = main(["sweep", str(bandai_normal), str(bandai_old), "--param", "alpha", "--values", "0,0.5,...,1.5"])
    assert rc == 2 and "alpha must be in [0.0, 1.0], got 1.5" in capsys.readouterr().err
    rc = main(["sweep", str(bandai_normal), str(bandai_old), "--param", "f", "--values", "0.1", "--plot", str(tmp_path / "x.jpg")])
    assert rc == 2 and "PNG" in capsys.readouterr().err


def test_table_and_plot_need_no_pyvista(monkeypatch, capsys, tmp_path):
    """Only the video renders in 3D (issue 24: sweep refused to run without pyvista for a table or a plot)."""
    import importlib.util
    import sys

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name.split(".")[0] in
                        ("pyvista", "vtk", "imageio", "imageio_ffmpeg") else real(name, *a))
    for name in ("pyvista", "vtk", "imageio", "imageio_ffmpeg"):
        monkeypatch.setitem(sys.modules, name, None)  # any import of them fails
    plot = tmp_path / "k.png"
    assert main(["sweep", "demo:neutral", "demo:limp-left", "--param", "k", "--values", "4,6", "--plot", str(plot)]) == 0
    out = capsys.readouterr().out
    assert plot.stat().st_size > 1000 and "varying k" in out and len([ln for ln in out.splitlines() if ln.strip().startswith(("4 ", "6 "))]) == 2
    rc = main(["sweep", "demo:neutral", "demo:limp-left", "--param", "k", "--values", "4,6", "--out", str(tmp_path / "v.mp4")])
    err = capsys.readouterr().err
    assert rc == 2 and 'pip install "motionviewer[gui]"' in err and not (tmp_path / "v.mp4").exists()
