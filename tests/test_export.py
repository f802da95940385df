"""Export: convert between every format, atomic writes, and the JSON sidecar reproduces a result."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from motionviewer.cli import main
from motionviewer.core.errors import MotionFormatError, MotionViewerError
from motionviewer.core.io import load_motion
from motionviewer.core.io.bvh import read_bvh
from motionviewer.core.io.export import save_motion, sidecar_path, to_jsonable
from motionviewer.core.io.positions import read_npz
from motionviewer.core.skeleton import map_to_canonical


def leftovers(folder):
    return sorted(n for n in os.listdir(folder) if ".part" in n)


def read_csv_positions(path):
    with open(path) as fh:
        first = fh.readline()
        header = fh.readline().strip().split(",")
    table = np.loadtxt(path, delimiter=",", skiprows=2)
    return first, header, table[:, 2:].reshape(len(table), -1, 3)


def test_bvh_to_npz_to_csv_keeps_positions(bandai_normal, tmp_path):
    src = load_motion(bandai_normal)
    assert main(["convert", str(bandai_normal), str(tmp_path / "a.npz")]) == 0
    npz = read_npz(tmp_path / "a.npz")
    assert npz.joint_names == src.joint_names and npz.fps == 30
    assert np.allclose(npz.positions, src.positions)
    assert main(["convert", str(tmp_path / "a.npz"), str(tmp_path / "a.csv")]) == 0
    first, header, pos = read_csv_positions(tmp_path / "a.csv")
    assert first.startswith("# fps=30") and header[:3] == ["frame", "time", f"{src.joint_names[0]}_x"]
    assert np.abs(pos - src.positions).max() < 1e-6


def test_bvh_to_bvh_keeps_the_source_hierarchy(cmu_happy, tmp_path):
    out = tmp_path / "copy.bvh"
    assert main(["convert", str(cmu_happy), str(out)]) == 0
    a, b = read_bvh(cmu_happy), read_bvh(out)
    assert a.names == b.names and a.channels == b.channels
    assert np.allclose(a.motion, b.motion, atol=1e-6) and np.allclose(a.offsets, b.offsets)


@pytest.mark.parametrize("order,stretch", [("ZXY", False), ("ZYX", False), ("ZXY", True)])
def test_canonical_bvh_round_trip_through_convert(bandai_old, tmp_path, order, stretch, capsys):
    from motionviewer.core.io.bvh_export import fixed_length

    out = tmp_path / "canon.bvh"
    assert main(["convert", str(bandai_old), str(out), "--canonical", "--order", order]
                + (["--stretch"] if stretch else [])) == 0
    err = capsys.readouterr().err
    again = map_to_canonical(load_motion(out))
    ref = map_to_canonical(load_motion(bandai_old))
    assert again.joint_names == ref.joint_names
    assert again.meta["scale"] == 1.0  # metres by default
    # by default rotations only: the bones at their median lengths, the cost said on stderr
    want = ref.positions if stretch else fixed_length(ref)
    assert np.linalg.norm(again.positions - want, axis=-1).max() < 1e-6
    text = out.read_text()
    assert f"Zrotation {'Xrotation Yrotation' if order == 'ZXY' else 'Yrotation Xrotation'}" in text
    assert (text.count("position") > 3) == stretch  # position channels below the root only on request
    assert ("rotations only" in err and "--stretch" in err) != stretch
    # and mapping onto the canonical skeleton says which joints it left behind
    assert "keeps 18 of" in err and "Shoulder_L" in err


def test_asf_amc_in(shared_data, tmp_path):
    amc = shared_data / "cmu-asf-amc" / "11_01.amc"
    assert main(["convert", str(amc), str(tmp_path / "11.npz")]) == 0
    m = read_npz(tmp_path / "11.npz")
    assert m.n_frames == load_motion(amc).n_frames and "lfemur" in m.joint_names


def test_positions_to_bvh_need_canonical(shared_data, tmp_path, capsys):
    amc = shared_data / "cmu-asf-amc" / "11_01.amc"
    rc = main(["convert", str(amc), str(tmp_path / "x.bvh")])
    assert rc == 2 and "--canonical" in capsys.readouterr().err
    assert os.listdir(tmp_path) == []


def test_demo_to_bvh_needs_no_flag(tmp_path):
    out = tmp_path / "demo.bvh"
    assert main(["convert", "demo:neutral?seed=1", str(out)]) == 0
    back = map_to_canonical(load_motion(out))
    assert back.n_joints == 20


@pytest.mark.parametrize("args,match", [
    (["in.bvh", "out.txt"], "cannot write '.txt'"),
    (["nope.bvh", "out.npz"], "no such file"),
])
def test_convert_errors_are_one_line(tmp_path, capsys, args, match):
    rc = main(["convert"] + [str(tmp_path / a) for a in args])
    err = capsys.readouterr().err
    assert rc == 2 and match in err and err.count("\n") == 1


def test_failed_write_keeps_the_old_file_and_leaves_no_temp(bandai_normal, tmp_path, monkeypatch):
    motion = map_to_canonical(load_motion(bandai_normal))
    out = tmp_path / "result.npz"
    out.write_bytes(b"precious")
    import motionviewer.core.io.positions as positions

    def boom(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(positions.np, "savez_compressed", boom)
    with pytest.raises(OSError, match="No space"):
        save_motion(motion, out)
    assert out.read_bytes() == b"precious" and leftovers(tmp_path) == []
    monkeypatch.undo()
    # a BVH of a skeleton that is not canonical fails before anything is written
    bvh_out = tmp_path / "result.bvh"
    bvh_out.write_text("old")
    with pytest.raises(MotionViewerError, match="canonical"):
        save_motion(load_motion(bandai_normal), bvh_out)
    assert bvh_out.read_text() == "old" and leftovers(tmp_path) == []
    with pytest.raises(MotionFormatError, match="cannot write"):
        save_motion(motion, tmp_path / "x.fbx")
    # and a success replaces the file whole, keeping its permissions
    os.chmod(out, 0o640)
    save_motion(motion, out, sidecar={"note": np.float32(1.5), "k": np.int64(3), "bad": float("nan")})
    assert np.allclose(read_npz(out).positions, motion.positions)
    assert out.stat().st_mode & 0o777 == 0o640
    side = json.loads(open(sidecar_path(out)).read())
    assert side == {"note": 1.5, "k": 3, "bad": None}
    assert leftovers(tmp_path) == []


def test_to_jsonable():
    assert to_jsonable({"a": np.arange(3), "b": (1, np.float64(2.5)), 3: None}) == {"a": [0, 1, 2], "b": [1, 2.5], "3": None}


def test_sidecar_reproduces_the_result(bandai_normal, bandai_old, tmp_path, capsys):
    first = tmp_path / "result.bvh"
    rc = main(["synth", str(bandai_normal), str(bandai_old), "--alpha", "0.3", "-k", "8", "-f", "0.2",
               "--out", str(first), "--json"])
    assert rc == 0
    rec = json.loads(capsys.readouterr().out)
    side = json.loads(open(sidecar_path(first)).read())
    assert side["params"]["alpha"] == 0.3 and side["params"]["k"] == 8 and side["inputs"]["a"] == str(bandai_normal)
    second = tmp_path / "again.npz"
    assert main(["synth", "--params", sidecar_path(first), "--out", str(second), "--json"]) == 0
    rec2 = json.loads(capsys.readouterr().out)
    assert rec2["rmse_mm"] == rec["rmse_mm"] and rec2["params"] == rec["params"]
    # the BVH of the result re-imports onto the result's joints within a millimetre
    bvh_back = map_to_canonical(load_motion(first))
    npz_back = read_npz(second)
    assert bvh_back.joint_names == npz_back.joint_names
    assert np.linalg.norm(bvh_back.positions - npz_back.positions, axis=-1).max() < 1.0e-3
