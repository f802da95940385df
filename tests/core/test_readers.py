"""The reader registry and the readers of everything motionviewer writes (npz, CSV, .npy arrays):
round trips in every unit and axis frame, and strictness on bad files."""

from __future__ import annotations

import json
import os
import sys

import numpy as np
import pytest

import motionviewer.core.io as mio
from motionviewer.core.errors import MotionFormatError, MotionViewerError
from motionviewer.sources import demo_motion
from motionviewer.core.io import Reader, find_reader, load_motion, read_suffixes, register_reader
from motionviewer.core.io.export import save_motion, write_sidecar
from motionviewer.core.motion import Motion
from motionviewer.core.skeleton import CANONICAL_JOINTS, map_to_canonical


@pytest.fixture(scope="module")
def walk():
    return demo_motion("demo:neutral?duration=2")


@pytest.mark.parametrize("ext", [".npz", ".csv"])
@pytest.mark.parametrize("unit,up,forward", [("m", "y", "+z"), ("cm", "z", "-y"), ("mm", "y", "-x")])
def test_positions_round_trip_in_every_frame(tmp_path, walk, ext, unit, up, forward):
    out = tmp_path / f"w{ext}"
    save_motion(walk, out, sidecar={"params": {"k": 3}}, unit=unit, up=up, forward=forward)
    back = load_motion(out)
    assert back.joint_names == walk.joint_names and back.parents == walk.parents
    assert back.fps == walk.fps and back.n_frames == walk.n_frames
    tol = 1e-12 if ext == ".npz" else 1e-6 / {"m": 1, "cm": 100, "mm": 1000}[unit] + 1e-9
    assert np.abs(back.positions - walk.positions).max() <= tol * 1.01
    assert back.meta["format"] == ext[1:] and back.meta["unit"] == unit and back.meta["up"] == up
    assert back.meta["sidecar"] == {"params": {"k": 3}}


def test_every_command_reader_is_in_the_registry():
    assert {".bvh", ".amc", ".npz", ".csv", ".npy"} <= set(read_suffixes())
    assert find_reader("x.NPZ").name == "npz"


def test_end_sites_survive_npz_and_csv(tmp_path, bandai_old):
    m = load_motion(bandai_old)
    m = m.with_positions(m.positions, meta={**m.meta, "end_sites": (m.joint_names[-1],)})
    for ext in (".npz", ".csv"):
        save_motion(m, tmp_path / f"b{ext}")
        assert load_motion(tmp_path / f"b{ext}").meta["end_sites"] == (m.joint_names[-1],)


def test_old_csv_without_parents_reads_on_canonical_joints(tmp_path, walk):
    from motionviewer.core.io.positions import format_csv

    text = format_csv(walk).splitlines()
    text[0] = "# fps=30 joints=20 units=m"  # what motionviewer wrote before parents= was added
    p = tmp_path / "old.csv"
    p.write_text("\n".join(text) + "\n")
    back = load_motion(p)
    assert back.parents == walk.parents


def test_sniffing_finds_a_file_with_no_suffix(tmp_path, walk):
    save_motion(walk, tmp_path / "w.npz")
    os.rename(tmp_path / "w.npz", tmp_path / "w_download")
    assert load_motion(tmp_path / "w_download").n_frames == walk.n_frames


# ---------------------------------------------------------------- strict readers

def _npz(path, **arrays):
    base = {"positions": np.zeros((5, 2, 3)) + [[0, 0, 0], [0, 1, 0]], "fps": np.float64(30),
            "joint_names": np.array(["hips", "spine"]), "parents": np.array([-1, 0])}
    base.update(arrays)
    for k in [k for k, v in base.items() if v is None]:
        del base[k]
    np.savez(path, **base)
    return path


@pytest.mark.parametrize("change,match", [
    ({"positions": np.zeros((0, 2, 3))}, "0 frames"),
    ({"positions": np.zeros((5, 2, 2))}, "shape"),
    ({"positions": np.full((5, 2, 3), np.nan)}, "not finite"),
    ({"positions": np.zeros((5, 2, 3), dtype=complex)}, "complex"),
    ({"positions": np.array([[["a"] * 3] * 2] * 5)}, "dtype"),
    ({"fps": np.float64(0)}, "fps"),
    ({"fps": np.array([30.0, 60.0])}, "fps"),
    ({"joint_names": np.array(["hips", "hips"])}, "twice"),
    ({"joint_names": np.array(["hips"])}, "joint names"),
    ({"parents": np.array([-1, 1])}, "parent"),
    ({"parents": np.array([0.5, 1.5])}, "parents"),
    ({"positions": None}, "no positions"),
    ({"unit": np.array("furlong")}, "unit"),
    ({"up": np.array(3)}, "string"),
])
def test_bad_npz_is_a_one_line_error_naming_the_file(tmp_path, change, match):
    p = _npz(tmp_path / "bad.npz", **change)
    with pytest.raises(MotionFormatError, match=match) as exc:
        load_motion(p)
    assert str(p) in str(exc.value) and "\n" not in str(exc.value)


def test_npz_with_a_pickled_array_is_refused(tmp_path):
    p = tmp_path / "pickle.npz"
    np.savez(p, positions=np.array([{"evil": 1}], dtype=object), fps=30.0, joint_names=np.array(["a"]),
             parents=np.array([-1]))
    with pytest.raises(MotionFormatError, match=str(p)):
        load_motion(p)


def test_npz_claiming_an_absurd_size_is_refused_before_reading(tmp_path):
    import zipfile

    header = np.lib.format.header_data_from_array_1_0(np.zeros((1, 1, 3)))
    header["shape"] = (10 ** 9, 1000, 3)
    p = tmp_path / "huge.npz"
    with zipfile.ZipFile(p, "w") as zf:
        with zf.open("positions.npy", "w") as f:
            np.lib.format.write_array_header_1_0(f, header)
            f.write(b"\0" * 24)
    with pytest.raises(MotionFormatError, match="too large"):
        load_motion(p)


@pytest.mark.parametrize("data", [b"", b"PK\x03\x04garbage", b"not a zip at all"])
def test_garbage_npz(tmp_path, data):
    p = tmp_path / "g.npz"
    p.write_bytes(data)
    with pytest.raises(MotionFormatError, match=str(p)):
        load_motion(p)


@pytest.mark.parametrize("mutate,match", [
    (lambda ls: ls[:2], "0 frames"),
    (lambda ls: [ls[0].replace("fps=30", "fps=abc")] + ls[1:], "first line"),
    (lambda ls: ls[:1] + [ls[1].replace("hips_x", "hips_q")] + ls[2:], "columns"),
    (lambda ls: ls[:3] + [ls[3] + ",1"] + ls[4:], "values"),
    (lambda ls: ls[:3] + [ls[3].replace(ls[3].split(",")[4], "nan", 1)] + ls[4:], "not finite"),
    (lambda ls: ls[:3] + [ls[3].replace(ls[3].split(",")[4], "x1", 1)] + ls[4:], "not a number"),
    (lambda ls: ["hello"] + ls[1:], "not a motionviewer CSV"),
])
def test_bad_csv(tmp_path, walk, mutate, match):
    from motionviewer.core.io.positions import format_csv

    p = tmp_path / "bad.csv"
    p.write_text("\n".join(mutate(format_csv(walk).splitlines())) + "\n")
    with pytest.raises(MotionFormatError, match=match) as exc:
        load_motion(p)
    assert str(p) in str(exc.value)


def test_a_bad_sidecar_does_not_stop_the_motion(tmp_path, walk):
    save_motion(walk, tmp_path / "w.npz")
    (tmp_path / "w.npz.json").write_text("{not json")
    assert load_motion(tmp_path / "w.npz").meta["sidecar"] is None
    write_sidecar(tmp_path / "w.npz", {"a": 1})
    assert load_motion(tmp_path / "w.npz").meta["sidecar"] == {"a": 1}


# ---------------------------------------------------------------- plain joint arrays

def humanml3d_like(walk):
    """A (frames, 22, 3) array in HumanML3D's joint order made from a canonical walk."""
    p = {n: walk.positions[:, walk.index(n)] for n in walk.joint_names}
    lerp = lambda a, b, t: p[a] + t * (p[b] - p[a])  # noqa: E731
    cols = [p["hips"], p["l_hip"], p["r_hip"], lerp("hips", "spine", 0.33), p["l_knee"], p["r_knee"],
            lerp("hips", "spine", 0.66), p["l_ankle"], p["r_ankle"], p["spine"], p["l_toe"], p["r_toe"], p["neck"],
            lerp("neck", "l_shoulder", 0.5), lerp("neck", "r_shoulder", 0.5), p["head"], p["l_shoulder"],
            p["r_shoulder"], p["l_elbow"], p["r_elbow"], p["l_wrist"], p["r_wrist"]]
    return np.stack(cols, axis=1)


def test_npy_with_the_humanml3d_layout_maps_onto_the_canonical_skeleton(tmp_path, walk):
    arr = humanml3d_like(walk)
    np.save(tmp_path / "000021.npy", arr)
    with pytest.raises(MotionFormatError, match="joint names"):
        load_motion(tmp_path / "000021.npy")
    (tmp_path / "joints.toml").write_text('layout = "humanml3d"\nfps = 30\n')
    m = load_motion(tmp_path / "000021.npy")
    assert m.n_joints == 22 and m.fps == 30
    mapped = map_to_canonical(m)
    assert set(mapped.joint_names) == set(CANONICAL_JOINTS) - {"l_hand", "r_hand"}
    for n in mapped.joint_names:
        assert np.allclose(mapped.positions[:, mapped.index(n)], walk.positions[:, walk.index(n)], atol=1e-9), n
    # the layout by name, with the layout's own rate (HumanML3D is 20 fps)
    assert load_motion(tmp_path / "000021.npy", joints="humanml3d").fps == 20


def test_npy_with_a_layout_file_of_its_own(tmp_path):
    arr = np.zeros((4, 3, 3))
    arr[:, 1, 2] = 10
    arr[:, 2, 2] = 20
    np.save(tmp_path / "a.npy", arr)
    (tmp_path / "a.toml").write_text('joints = ["root", "mid", "tip"]\nparents = [-1, "root", "mid"]\n'
                                     'fps = 60\nunit = "cm"\nup = "z"\nforward = "-y"\n')
    m = load_motion(tmp_path / "a.npy")
    assert m.parents == (-1, 0, 1) and m.fps == 60
    assert np.allclose(m.positions[0, 2], [0, 0.2, 0])  # 20 cm up Z -> 0.2 m up Y


@pytest.mark.parametrize("arr,layout,match", [
    (np.zeros((4, 21, 3)), "humanml3d", "21 joints, its layout 22"),
    (np.zeros((4, 22)), "humanml3d", "shape"),
    (np.zeros((4, 22, 3), dtype=np.complex64), "humanml3d", "complex"),
    (np.full((4, 22, 3), np.inf), "humanml3d", "not finite"),
    (np.zeros((0, 22, 3)), "humanml3d", "0 frames"),
    (np.zeros((4, 22, 3)), "nope", "layout"),
])
def test_bad_npy(tmp_path, arr, layout, match):
    p = tmp_path / "x.npy"
    np.save(p, arr)
    with pytest.raises(MotionFormatError, match=match):
        load_motion(p, joints=layout)


def test_option_a_reader_does_not_take_is_refused(tmp_path, walk):
    save_motion(walk, tmp_path / "w.npz")
    with pytest.raises(MotionViewerError, match="takes no joints option"):
        load_motion(tmp_path / "w.npz", joints="humanml3d")


# ---------------------------------------------------------------- the registry and plugins

@pytest.fixture
def clean_registry(monkeypatch):
    monkeypatch.setattr(mio, "_READERS", list(mio._READERS))
    monkeypatch.setattr(mio, "_plugins_loaded", False)


def _toy_reader(path):
    return Motion(np.zeros((2, 1, 3)), 10.0, ("root",), (-1,), "toy", os.fspath(path), {"format": "toy"})


TOY = Reader("toy", (".toy",), _toy_reader, lambda head: head.startswith(b"TOY"), "a test format")


def test_a_registered_reader_reads_by_suffix_and_by_sniffing(tmp_path, clean_registry):
    register_reader(TOY)
    (tmp_path / "a.toy").write_text("anything")
    (tmp_path / "b.dat").write_text("TOY file")
    assert load_motion(tmp_path / "a.toy").meta["format"] == "toy"
    assert load_motion(tmp_path / "b.dat").meta["format"] == "toy"
    assert ".toy" in read_suffixes()


_PLUGIN = """
import os

import numpy as np

from motionviewer.core.io import Reader
from motionviewer.core.motion import Motion


class ReplacingReader(Reader):
    replace = True  # how a plugin takes over a built-in suffix


def _read(path):
    return Motion(np.zeros((2, 1, 3)), 10.0, ("root",), (-1,), "toy", os.fspath(path), {"format": "toy"})


def toy():
    return Reader("toy", (".toy",), _read, lambda head: head.startswith(b"TOY"), "a test format")


def bvh():
    return ReplacingReader("toy-bvh", (".bvh",), _read)
"""


def _install_plugin(where, monkeypatch, entry_points):
    """A real distribution ``mvtoyplugin`` on sys.path whose entry_points.txt declares ``entry_points``."""
    (where / "mvtoyplugin.py").write_text(_PLUGIN)
    info = where / "mvtoyplugin-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: mvtoyplugin\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(entry_points)
    monkeypatch.syspath_prepend(str(where))
    monkeypatch.delitem(sys.modules, "mvtoyplugin", raising=False)


def test_plugins_come_from_the_entry_point_group(tmp_path, clean_registry, monkeypatch, caplog):
    _install_plugin(tmp_path, monkeypatch, "[motionviewer.readers]\nbroken = mvtoyplugin_missing:READER\n"
                                           "toy = mvtoyplugin:toy\n")
    (tmp_path / "a.toy").write_text("x")
    assert load_motion(tmp_path / "a.toy").meta["format"] == "toy"
    assert "broken" in caplog.text  # logged, and the other readers still work
    assert find_reader("x.bvh").name == "bvh"


def test_a_plugin_can_take_over_a_built_in_suffix(tmp_path, clean_registry, monkeypatch):
    # why the entry points are looked at even for a suffix a built-in reader claims
    _install_plugin(tmp_path, monkeypatch, "[motionviewer.readers]\nbvh = mvtoyplugin:bvh\n")
    assert find_reader("x.bvh").name == "toy-bvh"


def test_the_quick_look_for_plugins_says_no_only_when_there_are_none(tmp_path, monkeypatch):
    group = mio.ENTRY_POINT_GROUP
    site = tmp_path / "site"
    info = site / "other-1.0.dist-info"
    info.mkdir(parents=True)
    (info / "entry_points.txt").write_text("[console_scripts]\nother = other:main\n")
    (site / "single-1.0.egg-info").write_text("Name: single\n")  # a single-file egg-info: no entry points
    monkeypatch.setattr(sys, "path", [str(tmp_path / "absent"), str(site)])
    assert not mio._group_may_be_declared(group)
    (info / "entry_points.txt").write_text(f"[{group}]\nx = other:reader\n")
    assert mio._group_may_be_declared(group)
    (info / "entry_points.txt").unlink()
    assert not mio._group_may_be_declared(group)
    egg = tmp_path / "old.egg"
    (egg / "EGG-INFO").mkdir(parents=True)
    (egg / "EGG-INFO" / "entry_points.txt").write_text(f"[{group}]\nx = old:reader\n")
    monkeypatch.setattr(sys, "path", [str(site), str(egg)])
    assert mio._group_may_be_declared(group)
    # what it does not read itself (a zip on the path, another finder of distributions) is a "maybe"
    (tmp_path / "lib.zip").write_bytes(b"PK\x05\x06" + bytes(18))
    monkeypatch.setattr(sys, "path", [str(site), str(tmp_path / "lib.zip")])
    assert mio._group_may_be_declared(group)

    class Finder:
        @staticmethod
        def find_distributions(context=None):
            return iter(())

    monkeypatch.setattr(sys, "path", [str(site)])
    monkeypatch.setattr(sys, "meta_path", [Finder()] + sys.meta_path)
    assert mio._group_may_be_declared(group)


@pytest.mark.parametrize("group", [mio.ENTRY_POINT_GROUP, "console_scripts", "pytest11"])
def test_the_quick_look_agrees_with_importlib_metadata(group):
    from importlib.metadata import entry_points

    if not mio._group_may_be_declared(group):
        assert not list(entry_points(group=group))
    if list(entry_points(group=group)):
        assert mio._group_may_be_declared(group)


def test_a_plugin_reader_that_raises_a_plain_error_still_gives_one_line(tmp_path, clean_registry):
    def bad(path):
        raise ValueError("boom")

    register_reader(Reader("bad", (".bad",), bad))
    (tmp_path / "a.bad").write_text("x")
    with pytest.raises(MotionFormatError, match="not a readable bad file: boom"):
        load_motion(tmp_path / "a.bad")


def test_unknown_suffix_lists_what_is_readable(tmp_path):
    (tmp_path / "a.xyz").write_text("hello")
    with pytest.raises(MotionFormatError, match=r"unknown file type '\.xyz'.*\.npz"):
        load_motion(tmp_path / "a.xyz")
