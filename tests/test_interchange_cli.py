"""Every format motionviewer writes, its commands read back; units, axes and BVH defaults."""

from __future__ import annotations

import json

import numpy as np
import pytest

from motionviewer.cli import main
from motionviewer.core.io import load_motion
from motionviewer.core.io.bvh import read_bvh
from motionviewer.core.skeleton import map_to_canonical


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    d = tmp_path_factory.mktemp("out")
    for ext, extra in ((".npz", []), (".csv", ["--unit", "cm", "--up", "z"]), (".bvh", [])):
        assert main(["synth", "demo:neutral?duration=3", "demo:limp-left?duration=3", "--out", str(d / f"w{ext}"),
                     "--json"] + extra) == 0
    return d


@pytest.mark.parametrize("ext", [".npz", ".csv", ".bvh"])
def test_info_synth_decompose_convert_read_what_synth_wrote(written, ext, capsys, tmp_path):
    f = str(written / f"w{ext}")
    capsys.readouterr()
    assert main(["info", f, "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["n_joints"] == (24 if ext == ".bvh" else 20) and info["mapping"]["ok"]  # BVH: + 4 helpers
    assert main(["synth", f, "demo:old?duration=3", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_frames"] > 0
    assert main(["decompose", f, "--json", "-k", "4"]) == 0
    assert main(["convert", f, str(tmp_path / "again.npz")]) == 0


def test_the_three_formats_hold_the_same_motion(written):
    npz, csv, bvh = (load_motion(written / f"w{e}") for e in (".npz", ".csv", ".bvh"))
    assert csv.meta["unit"] == "cm" and csv.meta["up"] == "z"
    assert np.abs(npz.positions - csv.positions).max() < 1e-7
    # a synthesised result has its bone lengths restored: rotations only costs nothing
    assert np.abs(map_to_canonical(bvh).positions - npz.positions).max() < 1e-6
    assert bvh.meta["scale"] == 1.0  # metres, as the npz


def test_synth_bvh_is_rotations_only_in_metres(written):
    bvh = read_bvh(written / "w.bvh")
    assert all(not any(c.endswith("position") for c in ch) for ch in bvh.channels[1:])
    assert 0.5 < bvh.offsets[0][1] < 1.2  # the hip height in metres


@pytest.mark.parametrize("unit,scale", [("m", 1.0), ("cm", 0.01)])
def test_demo_bvh_takes_the_unit(tmp_path, unit, scale):
    out = tmp_path / "d.bvh"
    assert main(["demo", "--bvh", "demo:neutral?duration=2", str(out), "--unit", unit]) == 0
    back = load_motion(out)
    assert back.meta["scale"] == scale
    ref = load_motion(tmp_path / "d.bvh")
    assert ref.positions[:, :, 1].max() == pytest.approx(back.positions[:, :, 1].max())


def test_bvh_copy_turned_to_z_up_in_cm(cmu_happy, tmp_path):
    from motionviewer.core.io.axes import from_file_frame
    from motionviewer.core.io.bvh import forward_kinematics

    out = tmp_path / "z.bvh"
    assert main(["convert", str(cmu_happy), str(out), "--unit", "cm", "--up", "z"]) == 0
    a, b = read_bvh(cmu_happy), read_bvh(out)
    assert a.names == b.names and a.channels == b.channels
    scale = load_motion(cmu_happy).meta["scale"]
    pa = forward_kinematics(a)[0] * scale
    pb = from_file_frame(forward_kinematics(b)[0], "cm", "z", "-y")
    assert np.abs(pa - pb).max() < 1e-5


def test_humanml3d_array_converts_through_its_layout(tmp_path, capsys):
    import importlib.util
    from pathlib import Path

    from motionviewer.sources import demo_motion

    spec = importlib.util.spec_from_file_location("test_readers", Path(__file__).parent / "core" / "test_readers.py")
    readers = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(readers)
    humanml3d_like = readers.humanml3d_like

    np.save(tmp_path / "m.npy", humanml3d_like(demo_motion("demo:happy?duration=2")))
    out = tmp_path / "m.bvh"
    assert main(["convert", str(tmp_path / "m.npy"), str(out), "--joints", "humanml3d", "--canonical"]) == 0
    err = capsys.readouterr().err
    assert "keeps 18 of" in err and "left_collar" in err
    assert load_motion(out).fps == 20
    rc = main(["info", str(tmp_path / "m.npy")])
    assert rc == 2 and "joints=" in capsys.readouterr().err


def test_pybvh_reads_the_default_bvh_and_refuses_stretch_channels(bandai_old, tmp_path, capsys):
    """pybvh, an independent reader, refuses position channels below the root: the default
    (rotations only) is the file it reads, to the same joint positions."""
    pybvh = pytest.importorskip("pybvh")
    rot, stretched = tmp_path / "rot.bvh", tmp_path / "stretch.bvh"
    assert main(["convert", str(bandai_old), str(rot), "--canonical"]) == 0
    assert main(["convert", str(bandai_old), str(stretched), "--canonical", "--stretch"]) == 0
    b = pybvh.read_bvh_file(str(rot))
    names = [n.name for n in b.nodes if not n.name.startswith("EndSite")]
    ours = load_motion(rot).subset(names).positions
    assert np.abs(np.asarray(b.joint_positions()) - ours).max() < 1e-9
    with pytest.raises(ValueError, match="position channels on non-root joints"):
        pybvh.read_bvh_file(str(stretched))


def test_view_video_and_sweep_open_what_synth_wrote(written, tmp_path):
    """The windowed commands read npz, CSV and glTF too (a screenshot of the real window, a short
    GIF, a two-value sweep), through the same registry."""
    import subprocess
    import sys
    from pathlib import Path

    assert main(["convert", str(written / "w.npz"), str(tmp_path / "w.glb")]) == 0
    root = Path(__file__).resolve().parents[1]
    env = {**__import__("os").environ, "PYTHONPATH": str(root)}
    runs = [
        ["view", str(written / "w.npz"), str(tmp_path / "w.glb"), "--screenshot", str(tmp_path / "v.png"),
         "--size", "640x400"],
        ["video", str(written / "w.csv"), str(written / "w.npz"), "--out", str(tmp_path / "v.gif"), "--frames", "4",
         "--size", "320x120", "--no-sidecar"],
        ["sweep", str(written / "w.npz"), str(written / "w.csv"), "--param", "f", "--values", "0.1,0.3",
         "--plot", str(tmp_path / "s.png")],
    ]
    for argv in runs:
        out = subprocess.run([sys.executable, "-m", "motionviewer", *argv], capture_output=True, text=True,
                             timeout=300, env=env)
        assert out.returncode == 0, (argv[0], out.stderr[-1500:])
    assert all((tmp_path / f).stat().st_size > 1000 for f in ("v.png", "v.gif", "s.png"))
