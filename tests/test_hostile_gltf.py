"""Hostile inputs, part three (issue 22): the glTF reader. Every index, offset, stride, count,
magnitude and the node graph is checked before a byte is decoded; each hostile file gives one
line and exit 2 within seconds (a negative byteStride was a SIGSEGV, a cycle a hang)."""

from __future__ import annotations

import json
import os
import struct
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from motionviewer.cli import main
from motionviewer.core.errors import MotionFormatError
from motionviewer.core.io import load_motion
from motionviewer.core.io.gltf import MAX_JSON_BYTES, parse_glb

ROOT = Path(__file__).resolve().parents[1]


def glb_bytes(doc, binary=b""):
    js = json.dumps(doc).encode() if isinstance(doc, dict) else doc
    js += b" " * (-len(js) % 4)
    binary += b"\0" * (-len(binary) % 4)
    out = struct.pack("<I4s", len(js), b"JSON") + js + struct.pack("<I4s", len(binary), b"BIN\0") + binary
    return struct.pack("<4sII", b"glTF", 2, 12 + len(out)) + out


def chain(n_joints=3, n_frames=4, extra_nodes=()):
    """A skin of ``n_joints`` nodes in a chain, one rotation channel on the root: (doc, binary)."""
    times = np.arange(n_frames, dtype=np.float32) / 30
    quats = np.tile(np.array([0, 0, 0, 1], np.float32), (n_frames, 1))
    binary = times.tobytes() + quats.tobytes()
    nodes = [{"name": f"j{i}", "translation": [0.0, 0.1, 0.0], **({"children": [i + 1]} if i + 1 < n_joints else {})}
             for i in range(n_joints)]
    nodes += list(extra_nodes)
    doc = {"asset": {"version": "2.0"}, "nodes": nodes, "skins": [{"joints": list(range(n_joints))}],
           "accessors": [{"bufferView": 0, "componentType": 5126, "count": n_frames, "type": "SCALAR"},
                         {"bufferView": 1, "componentType": 5126, "count": n_frames, "type": "VEC4"}],
           "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": times.nbytes},
                           {"buffer": 0, "byteOffset": times.nbytes, "byteLength": quats.nbytes}],
           "buffers": [{"byteLength": len(binary)}],
           "animations": [{"samplers": [{"input": 0, "output": 1, "interpolation": "LINEAR"}],
                           "channels": [{"sampler": 0, "target": {"node": 0, "path": "rotation"}}]}]}
    return doc, binary


def write(tmp_path, doc, binary=b"", name="h.glb"):
    p = tmp_path / name
    p.write_bytes(glb_bytes(doc, binary))
    return p


def refused(path, fragment):
    with pytest.raises(MotionFormatError) as exc:
        load_motion(path)
    text = str(exc.value)
    assert "\n" not in text and str(path) in text and fragment in text, text
    return text


def refused_cheaply(path, fragment):
    """:func:`refused`, with under 50 MiB allocated on the way (the file is not read whole)."""
    tracemalloc.start()
    try:
        text = refused(path, fragment)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 50 * 2**20, f"{peak / 2**20:.0f} MiB allocated to refuse it"
    return text


def test_the_builder_makes_a_readable_file(tmp_path):
    m = load_motion(write(tmp_path, *chain()))
    assert m.joint_names == ("j0", "j1", "j2") and m.parents == (-1, 0, 1) and m.n_frames == 4 and m.fps == 30
    assert np.allclose(m.positions[0, 2], [0, 0.3, 0])


def test_negative_byte_stride_is_one_line_not_a_segfault(tmp_path):
    """The case that crashed `info` with SIGSEGV: a view of stride -4096 and 10^6 elements."""
    doc, binary = chain()
    doc["bufferViews"][0]["byteStride"] = -4096
    doc["accessors"][0]["count"] = 10 ** 6
    p = write(tmp_path, doc, binary)
    r = subprocess.run([sys.executable, "-m", "motionviewer", "info", str(p)], capture_output=True, text=True,
                       timeout=120, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "byteStride is -4096" in r.stderr


@pytest.mark.parametrize("view,acc,fragment", [
    ({"byteStride": 1}, {}, "byteStride is 1"),       # overlapping elements: 50 MB decoded as 1.7 GB
    ({"byteStride": 2.5}, {}, "byteStride is 2.5"),
    ({"byteStride": 4096}, {}, "byteStride is 4096"),
    ({}, {"byteOffset": -4}, "byteOffset is -4"),      # read the neighbouring view
    ({"byteOffset": -8}, {}, "byteOffset is -8"),
    ({}, {"count": 0}, "count is 0"),
    ({}, {"count": 5_000_000}, "count is 5000000"),    # beyond npz's frame limit
    ({}, {"count": 5}, "outside its buffer view"),
    ({"byteLength": 10 ** 9}, {}, "outside the binary chunk"),
    ({"buffer": 1}, {}, "in buffer 1"),
    ({}, {"bufferView": 9}, "bufferView is 9"),
    ({}, {"bufferView": True}, "bufferView is True"),
    ({}, {"componentType": [5126]}, "componentType is [5126]"),
    ({}, {"type": "VEC3"}, "accessor 0 is 'VEC3'"),
    ({}, {"sparse": {}}, "sparse"),
])
def test_every_accessor_field_is_checked_before_use(tmp_path, view, acc, fragment):
    doc, binary = chain()
    doc["bufferViews"][0].update(view)
    doc["accessors"][0].update(acc)
    refused(write(tmp_path, doc, binary), fragment)


def test_a_cycle_of_non_joint_ancestors_is_refused_not_a_hang(tmp_path):
    doc, binary = chain(extra_nodes=[{"name": "x", "children": [4]}, {"name": "y", "children": [3]}])
    refused(write(tmp_path, doc, binary), "cycle of nodes")
    doc, binary = chain()
    doc["nodes"][2]["children"] = [0]  # the joints themselves
    refused(write(tmp_path, doc, binary), "cycle of nodes")


def test_node_graph_faults(tmp_path):
    doc, binary = chain(extra_nodes=[{"name": "x", "children": [2]}])
    refused(write(tmp_path, doc, binary), "node 2 is a child of node 3 and of node 1")
    doc, binary = chain()
    doc["nodes"][1]["children"] = [1]
    refused(write(tmp_path, doc, binary), "node 1 is a child of node 1")
    doc["nodes"][1]["children"] = [7]
    refused(write(tmp_path, doc, binary), "a child of node 1 is 7")
    doc, binary = chain()
    doc["skins"][0]["joints"] = [0, 1, 2, 1]
    refused(write(tmp_path, doc, binary), "lists node 1 twice")
    doc["skins"][0]["joints"] = [0, "1"]
    refused(write(tmp_path, doc, binary), "a skin joint is '1'")


def test_a_deep_chain_listed_children_first_reads_in_linear_time(tmp_path):
    """100,000 nodes in a chain, the last 1,000 (npz's joint limit) the skin's, listed children
    first: the old depth sort walked every chain to the root (O(n^2), hours)."""
    n_nodes, n_joints = 100_000, 1_000
    doc, binary = chain(n_joints=1, n_frames=2)
    doc["nodes"] = [{"name": f"n{i}", **({"children": [i + 1]} if i + 1 < n_nodes else {})} for i in range(n_nodes)]
    first = n_nodes - n_joints
    doc["skins"][0]["joints"] = list(range(n_nodes - 1, first - 1, -1))
    doc["animations"][0]["channels"][0]["target"]["node"] = first
    m = load_motion(write(tmp_path, doc, binary))
    assert m.n_joints == n_joints and m.joint_names[0] == f"n{first}" and m.parents[1:4] == (0, 1, 2)


def test_joint_limits_are_npz_s(tmp_path):
    doc, binary = chain()
    doc["skins"][0]["joints"] = list(range(100_000))
    refused(write(tmp_path, doc, binary), "the skin has 100000 joints")


@pytest.mark.parametrize("key,value,fragment", [
    ("translation", [1e308, 0, 0], "translation is [1e+308, 0, 0]"),
    ("translation", [0, 0], "translation is [0, 0]"),
    ("translation", "up", "translation is 'up'"),
    ("rotation", [0, 0, 0, True], "rotation is [0, 0, 0, True]"),
    ("name", 7, "name is 7"),
])
def test_node_values_are_checked(tmp_path, key, value, fragment):
    doc, binary = chain()
    doc["nodes"][1][key] = value
    refused(write(tmp_path, doc, binary), fragment)


def test_accessor_values_beyond_the_magnitude_cap(tmp_path):
    doc, binary = chain()
    times = np.arange(4, dtype=np.float32) / 30
    quats = np.tile(np.array([0, 0, 3e38, 1], np.float32), (4, 1))
    refused(write(tmp_path, doc, times.tobytes() + quats.tobytes()), "magnitude of 3e+38")


def test_duplicate_joint_names_are_refused_where_npz_would_refuse_them(tmp_path):
    doc, binary = chain()
    doc["nodes"][2]["name"] = "j0"
    refused(write(tmp_path, doc, binary), "joint name 'j0' appears twice")


@pytest.mark.parametrize("where", ["animations", "bufferViews", "accessors", "nodes", "skins", "channels",
                                   "samplers", "target", "children"])
def test_parts_that_are_not_objects_are_one_line(tmp_path, where):
    doc, binary = chain()
    if where in ("channels", "samplers"):
        doc["animations"][0][where] = [1, 2]
    elif where == "target":
        doc["animations"][0]["channels"][0]["target"] = 5
    elif where == "children":
        doc["nodes"][0]["children"] = {"a": 1}
    else:
        doc[where] = [1, "x"]
    p = write(tmp_path, doc, binary)
    refused(p, "")


def test_channel_faults(tmp_path):
    doc, binary = chain()
    doc["animations"][0]["channels"].append(dict(doc["animations"][0]["channels"][0]))
    refused(write(tmp_path, doc, binary), "two channels animate node 0's rotation")
    doc, binary = chain()
    doc["animations"][0]["samplers"][0]["interpolation"] = "CUBICSPLINE"
    refused(write(tmp_path, doc, binary), "interpolation is 'CUBICSPLINE'")
    doc["animations"][0]["samplers"][0]["interpolation"] = "LINEAR"
    doc["animations"][0]["channels"][0]["sampler"] = 3
    refused(write(tmp_path, doc, binary), "sampler is 3")
    doc["animations"][0]["channels"][0]["target"]["node"] = 2.0
    refused(write(tmp_path, doc, binary), "target node is 2.0")


def test_deeply_nested_json_chunk_is_one_line(tmp_path):
    deep = b'{"asset": ' + b"[" * 100_000 + b"]" * 100_000 + b"}"
    refused(write(tmp_path, deep), "nested more than 64 levels")
    refused(write(tmp_path, b'{"a": 1e400}'), "beyond the range of a float")
    refused(write(tmp_path, b'{"a": "\xff"}'), "not UTF-8")
    big = tmp_path / "big.glb"
    big.write_bytes(struct.pack("<4sII", b"glTF", 2, 20 + MAX_JSON_BYTES + 4) + struct.pack("<I4s", MAX_JSON_BYTES + 4, b"JSON")
                    + b" " * (MAX_JSON_BYTES + 4))
    refused(big, "JSON chunk of")


def special(path, kind):
    """``path`` made a FIFO or a link to /dev/zero."""
    if kind == "fifo":
        os.mkfifo(path)
    else:
        path.symlink_to("/dev/zero")
    return path


@pytest.mark.parametrize("kind", ["fifo", "dev_zero"])
def test_a_fifo_or_device_as_glb_is_refused_before_opening(tmp_path, kind):
    refused(special(tmp_path / "x.glb", kind), "not a regular file")


def test_a_large_file_that_is_not_glb_is_refused_from_its_first_bytes(tmp_path):
    p = tmp_path / "big.glb"
    with open(p, "wb") as fh:  # sparse: 900 MB on paper, nothing on disk
        fh.write(b"PK\x03\x04")
        fh.truncate(900 * 2**20)
    refused_cheaply(p, "not a glTF binary")


def test_hostile_glb_through_the_cli_is_exit_2(tmp_path, capsys):
    doc, binary = chain(extra_nodes=[{"name": "x", "children": [4]}, {"name": "y", "children": [3]}])
    p = write(tmp_path, doc, binary)
    for cmd in (["info", p], ["convert", p, tmp_path / "o.npz"]):
        rc = main([str(a) for a in cmd])
        err = capsys.readouterr().err
        assert rc == 2 and len(err.strip().splitlines()) == 1 and "cycle" in err, err
    assert not (tmp_path / "o.npz").exists()


def test_parse_glb_keeps_its_interface(tmp_path):
    doc, binary = chain()
    d, b = parse_glb(glb_bytes(doc, binary))
    assert d["nodes"][0]["name"] == "j0" and b[:len(binary)] == binary


# ---- the other readers of the same round: .npy, joint layouts, plugins --------------------

def npy(tmp_path, shape=(4, 22, 3), name="a.npy"):
    p = tmp_path / name
    np.save(p, np.random.default_rng(0).normal(size=shape))
    return p


@pytest.mark.parametrize("kind", ["fifo", "dev_zero"])
def test_a_fifo_or_device_as_npy_is_refused(tmp_path, kind):
    p = special(tmp_path / "x.npy", kind)
    with pytest.raises(MotionFormatError, match="not a regular file"):
        load_motion(p, joints="humanml3d")


@pytest.mark.parametrize("header", [
    b"{'descr': '<f8', 'fortran_order': False, 'shape': (4, 22, 3), ",  # tokenize.TokenError
    b"{'descr': '<f8', 'fortran_order': False, 'shape': (4, 22, 3)) }",  # SyntaxError
    b"{'descr': [('a', '<f8')] * 99999, 'fortran_order': False, 'shape': (1,) }",
    b"\xff\xfe",
])
def test_a_malformed_npy_header_is_one_line(tmp_path, header):
    head = header + b" " * (-(len(header) + 11) % 64) + b"\n"
    p = tmp_path / "bad.npy"
    p.write_bytes(b"\x93NUMPY\x01\x00" + struct.pack("<H", len(head)) + head + b"\0" * 64)
    refused_npy = pytest.raises(MotionFormatError, match="not a .npy array|dtype")
    with refused_npy as exc:
        load_motion(p, joints="humanml3d")
    assert "\n" not in str(exc.value)


def test_npy_frame_and_joint_limits_are_npz_s_before_reading(tmp_path):
    p = tmp_path / "long.npy"
    with open(p, "wb") as fh:  # the header of 2,000,000 frames, no data: refused from the header
        np.lib.format.write_array_header_1_0(fh, {"descr": "<f4", "fortran_order": False, "shape": (2_000_000, 2, 3)})
    with pytest.raises(MotionFormatError, match="2000000 frames of 2 joints is beyond the limits"):
        load_motion(p, joints="humanml3d")


@pytest.mark.parametrize("kind", ["fifo", "dev_zero"])
def test_a_fifo_or_device_as_layout_is_refused(tmp_path, kind):
    arr = npy(tmp_path)
    lay = special(tmp_path / "a.toml", kind)  # beside the array, found on its own
    with pytest.raises(MotionFormatError, match="not a regular file"):
        load_motion(arr)
    with pytest.raises(MotionFormatError, match="not a regular file"):
        load_motion(arr, joints=str(lay))


def test_a_layout_with_a_huge_dotted_key_is_refused_at_once(tmp_path):
    arr = npy(tmp_path)
    lay = tmp_path / "lay.toml"
    lay.write_text(".".join(["a"] * 100_000) + " = 1\n")
    with pytest.raises(MotionFormatError, match="nested more than 64 levels"):
        load_motion(arr, joints=str(lay))


def test_layout_faults_are_one_line(tmp_path):
    arr = npy(tmp_path, (4, 2, 3))
    lay = tmp_path / "lay.toml"
    for text, fragment in [('joints = ["a", "a"]\nparents = [-1, 0]\n', "joint name 'a' appears twice"),
                           ('joints = ["a", "b"]\nparents = [-1, 5]\n', "has parent 5"),
                           ('joints = ["a", "b"]\nparents = [-1, 0]\nfps = inf\n', "fps is inf"),
                           ('joints = ["a", "b"]\nparents = [-1, 0]\n"\\u001b[2J" = 1\n', "unknown keys '\\x1b[2J'"),
                           ("joints = [" + ", ".join(f'"j{i}"' for i in range(1001)) + "]\nparents = []\n",
                            "the layout has 1001 joints")]:
        lay.write_text(text)
        with pytest.raises(MotionFormatError) as exc:
            load_motion(arr, joints=str(lay))
        assert fragment in str(exc.value) and "\n" not in str(exc.value), str(exc.value)


@pytest.mark.parametrize("exc", [RuntimeError("boom"), AttributeError("no attribute 'x'"), RecursionError(),
                                 ZeroDivisionError("division by zero"), AssertionError()])
def test_a_plugin_that_raises_anything_gives_one_line(tmp_path, exc, monkeypatch):
    from motionviewer.core import io as mio

    def bad(path):
        raise exc

    monkeypatch.setattr(mio, "_READERS", list(mio._READERS))
    mio.register_reader(mio.Reader("bad", (".bad",), bad))
    (tmp_path / "a.bad").write_text("x")
    with pytest.raises(MotionFormatError) as got:
        load_motion(tmp_path / "a.bad")
    assert str(got.value).startswith(f"{tmp_path / 'a.bad'}: not a readable bad file: ") and "\n" not in str(got.value)


def test_a_plugin_cannot_swallow_an_interrupt(tmp_path, monkeypatch):
    from motionviewer.core import io as mio

    def bad(path):
        raise KeyboardInterrupt

    monkeypatch.setattr(mio, "_READERS", list(mio._READERS))
    mio.register_reader(mio.Reader("bad", (".bad",), bad))
    (tmp_path / "a.bad").write_text("x")
    with pytest.raises(KeyboardInterrupt):
        load_motion(tmp_path / "a.bad")


# ---- names from files reach the terminal escaped ---------------------------------------------

def test_escape_codes_in_glb_joint_names_are_not_printed_raw(tmp_path, capsys):
    doc, binary = chain()
    doc["nodes"][1]["name"] = "\x1b]0;pwned\x07\x1b[2J"
    assert main(["info", str(write(tmp_path, doc, binary))]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\x07" not in out and "\\x1b]0;pwned\\x07\\x1b[2J" in out


def test_escape_codes_in_csv_headers_are_not_printed_raw(tmp_path, capsys):
    p = tmp_path / "m.csv"
    assert main(["convert", "demo:neutral", str(p)]) == 0
    lines = p.read_text().splitlines()
    lines[1] = lines[1].replace("hips_x", "\x1b[31mhips_x", 1)
    p.write_text("\n".join(lines) + "\n")
    capsys.readouterr()
    rc = main(["info", str(p)])
    err = capsys.readouterr().err
    assert rc == 2 and "\x1b" not in err and "\\x1b[31m" in err and len(err.strip().splitlines()) == 1, err


def test_a_large_binary_bvh_is_refused_from_its_first_bytes(tmp_path):
    p = tmp_path / "big.bvh"
    with open(p, "wb") as fh:  # sparse: 900 MB of NUL bytes on paper
        fh.write(b"HIERARCHY\n")
        fh.truncate(900 * 2**20)
    assert f"{p}:2:" in refused_cheaply(p, "binary file (NUL byte at offset 10)")


def test_samplers_on_other_times_are_resampled_onto_the_longest(tmp_path):
    doc, binary = chain(n_frames=2)
    times = np.array([0, 0.1, 0.2, 0.3], np.float32)
    trans = np.array([[0, 0.1, 0], [0, 0.2, 0], [0, 0.3, 0], [0, 0.4, 0]], np.float32)
    at = len(binary)
    binary += times.tobytes() + trans.tobytes()
    doc["bufferViews"] += [{"buffer": 0, "byteOffset": at, "byteLength": 16},
                           {"buffer": 0, "byteOffset": at + 16, "byteLength": 48}]
    doc["accessors"] += [{"bufferView": 2, "componentType": 5126, "count": 4, "type": "SCALAR"},
                         {"bufferView": 3, "componentType": 5126, "count": 4, "type": "VEC3"}]
    doc["animations"][0]["samplers"].append({"input": 2, "output": 3})
    doc["animations"][0]["channels"].append({"sampler": 1, "target": {"node": 1, "path": "translation"}})
    m = load_motion(write(tmp_path, doc, binary))
    assert m.n_frames == 4 and m.fps == 10
    assert np.allclose(m.positions[:, 1, 1], [0.2, 0.3, 0.4, 0.5], atol=1e-6)  # root at 0.1, joint 1 above it


def test_a_large_file_that_is_not_a_motionviewer_csv_is_refused_from_its_first_bytes(tmp_path):
    p = tmp_path / "big.csv"
    with open(p, "wb") as fh:
        fh.write(b"frame,time\n")
        fh.truncate(900 * 2**20)
    refused_cheaply(p, "not a motionviewer CSV")


@pytest.mark.parametrize("kind", ["fifo", "dev_zero"])
def test_a_plugin_reader_never_sees_a_fifo_or_device(tmp_path, monkeypatch, kind):
    from motionviewer.core import io as mio

    calls = []
    monkeypatch.setattr(mio, "_READERS", list(mio._READERS))
    mio.register_reader(mio.Reader("plug", (".plug",), lambda path: calls.append(path)))
    refused(special(tmp_path / "x.plug", kind), "device), not a plug file")
    assert not calls
