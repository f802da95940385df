"""glTF binary export: read back to the joint positions on every frame, a structural check of the
file as strict as the Khronos validator's on what we write, pygltflib (an independent parser)
reads it, and the Khronos validator itself passes it where it is installed (.ci/run installs it)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from motionviewer.cli import main
from motionviewer.core.errors import MotionFormatError
from motionviewer.core.io import load_motion
from motionviewer.core.io.bvh_export import fixed_length
from motionviewer.core.io.gltf import parse_glb
from motionviewer.core.skeleton import map_to_canonical

ROOT = Path(__file__).resolve().parents[1]
NODE_MODULES = Path(os.environ.get("MOTIONVIEWER_GLTF_VALIDATOR",
                                   Path.home() / ".cache" / "motionviewer-ci" / "node_modules"))


def max_mm(a, b):
    return float(np.linalg.norm(a - b, axis=-1).max() * 1000)


@pytest.fixture(scope="module")
def synth_glb(tmp_path_factory):
    d = tmp_path_factory.mktemp("glb")
    for ext in (".glb", ".npz"):
        assert main(["synth", "demo:neutral?duration=4", "demo:limp-left?duration=4", "--out", str(d / f"w{ext}"),
                     "--json"]) == 0
    return d


def test_synth_glb_reads_back_to_the_joint_positions_on_every_frame(synth_glb):
    glb = load_motion(synth_glb / "w.glb")
    ref = load_motion(synth_glb / "w.npz")
    assert glb.meta["format"] == "gltf" and glb.fps == ref.fps and glb.n_frames == ref.n_frames
    back = map_to_canonical(glb)
    assert back.joint_names == ref.joint_names
    assert max_mm(back.positions, ref.positions) < 0.01  # float32 in the file; the target is 1 mm


def test_convert_source_bvh_to_glb_keeps_the_hierarchy(cmu_happy, tmp_path):
    out = tmp_path / "take.glb"
    assert main(["convert", str(cmu_happy), str(out)]) == 0
    glb, src = load_motion(out), load_motion(cmu_happy)
    assert glb.n_frames == src.n_frames == 3033 and glb.fps == 120
    names = [n for n in src.joint_names if n not in src.meta["end_sites"]]
    assert set(glb.joint_names) == set(names)
    assert max_mm(glb.subset(names).positions, src.subset(names).positions) < 0.01


@pytest.mark.parametrize("stretch", [False, True])
def test_convert_canonical_capture_to_glb(bandai_old, tmp_path, stretch):
    out = tmp_path / "b.glb"
    assert main(["convert", str(bandai_old), str(out), "--canonical"] + (["--stretch"] if stretch else [])) == 0
    ref = map_to_canonical(load_motion(bandai_old))
    back = map_to_canonical(load_motion(out))
    want = ref.positions if stretch else fixed_length(ref)
    assert max_mm(back.positions, want) < 0.01


def test_glb_is_metres_y_up_only(tmp_path, capsys):
    rc = main(["synth", "demo:neutral?duration=2", "demo:old?duration=2", "--out", str(tmp_path / "x.glb"), "--up", "z"])
    assert rc == 2 and "glTF is in metres, Y up" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


# ---------------------------------------------------------------- the file's structure

def _accessor(doc, binary, i):
    acc = doc["accessors"][i]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = {5126: np.float32, 5123: np.uint16, 5125: np.uint32}[acc["componentType"]]
    n = {"SCALAR": 1, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc["type"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    assert start % np.dtype(dtype).itemsize == 0, f"accessor {i} misaligned"
    assert acc["count"] * n * np.dtype(dtype).itemsize <= view["byteLength"], f"accessor {i} overruns its view"
    return np.frombuffer(binary, dtype=dtype, count=acc["count"] * n, offset=start).reshape(acc["count"], n)


def check_structure(path):
    """The checks of the Khronos validator that bear on what motionviewer writes."""
    data = Path(path).read_bytes()
    doc, binary = parse_glb(data)
    assert len(data) % 4 == 0 and doc["asset"]["version"] == "2.0"
    assert doc["buffers"] == [{"byteLength": len(binary)}]
    for v in doc["bufferViews"]:
        assert v["byteOffset"] % 4 == 0 and v["byteOffset"] + v["byteLength"] <= len(binary)
    arrays = [_accessor(doc, binary, i) for i in range(len(doc["accessors"]))]
    for acc, a in zip(doc["accessors"], arrays):
        if "min" in acc:  # min/max, where given (POSITION and animation inputs must), are exact
            assert np.allclose(acc["min"], a.min(axis=0)) and np.allclose(acc["max"], a.max(axis=0))
    nodes = doc["nodes"]
    parent = {}
    for i, n in enumerate(nodes):
        for c in n.get("children", []):
            assert c not in parent and c != i, "a node has two parents"
            parent[c] = i
    assert not set(doc["scenes"][0]["nodes"]) & set(parent), "scene roots must be root nodes"
    skin = doc["skins"][0]
    joints = skin["joints"]
    assert len(set(joints)) == len(joints) and arrays[skin["inverseBindMatrices"]].shape == (len(joints), 16)
    assert skin["skeleton"] in joints and skin["skeleton"] not in parent
    prim = doc["meshes"][0]["primitives"][0]
    pos = arrays[prim["attributes"]["POSITION"]]
    assert "min" in doc["accessors"][prim["attributes"]["POSITION"]]
    assert arrays[prim["attributes"]["JOINTS_0"]].max() < len(joints)
    assert np.allclose(arrays[prim["attributes"]["WEIGHTS_0"]].sum(axis=1), 1.0)
    assert arrays[prim["indices"]].max() < len(pos)
    mesh_node = next(n for n in nodes if "mesh" in n)
    assert mesh_node["skin"] == 0 and nodes.index(mesh_node) not in parent
    anim = doc["animations"][0]
    targets = [(c["target"]["node"], c["target"]["path"]) for c in anim["channels"]]
    assert len(set(targets)) == len(targets), "two channels animate one node's property"
    for s in anim["samplers"]:
        t, v = arrays[s["input"]][:, 0], arrays[s["output"]]
        assert "min" in doc["accessors"][s["input"]] and np.all(np.diff(t) > 0) and len(v) == len(t)
    for (node, what), c in zip(targets, anim["channels"]):
        v = arrays[anim["samplers"][c["sampler"]]["output"]]
        if what == "rotation":
            assert np.allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-6), "rotations must be unit quaternions"
    return doc


def test_the_files_pass_the_structural_check(synth_glb, cmu_happy, tmp_path):
    check_structure(synth_glb / "w.glb")
    assert main(["convert", str(cmu_happy), str(tmp_path / "c.glb")]) == 0
    check_structure(tmp_path / "c.glb")


def test_pygltflib_an_independent_parser_reads_them(synth_glb):
    pygltflib = pytest.importorskip("pygltflib")
    g = pygltflib.GLTF2().load_binary(str(synth_glb / "w.glb"))
    ours = parse_glb((synth_glb / "w.glb").read_bytes())[0]
    assert len(g.skins) == 1 and len(g.animations) == 1
    assert [n.name for n in g.nodes] == [n["name"] for n in ours["nodes"]]
    assert [n.name for n in g.nodes[:3]] == ["hips", "spine", "neck"]
    assert list(load_motion(synth_glb / "w.glb").joint_names) == [n.name for n in g.nodes if n.mesh is None]
    blob = g.binary_blob()
    acc = g.accessors[g.animations[0].samplers[0].input]
    view = g.bufferViews[acc.bufferView]
    times = np.frombuffer(blob, np.float32, acc.count, view.byteOffset + (acc.byteOffset or 0))
    assert times[1] == pytest.approx(1 / 30) and acc.count == load_motion(synth_glb / "w.npz").n_frames


def test_the_khronos_validator_passes_them(synth_glb, bandai_old, tmp_path):
    node = shutil.which("node")
    if not node or not (NODE_MODULES / "gltf-validator").is_dir():
        msg = f"the Khronos glTF validator is not installed in {NODE_MODULES} (.ci/run installs it with npm)"
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail(msg)
        pytest.skip(msg)
    assert main(["convert", str(bandai_old), str(tmp_path / "b.glb"), "--canonical", "--stretch"]) == 0
    for f in (synth_glb / "w.glb", tmp_path / "b.glb"):
        out = subprocess.run([node, str(ROOT / "scripts" / "validate_gltf.js"), str(f)], capture_output=True,
                             text=True, timeout=120, env={**os.environ, "NODE_PATH": str(NODE_MODULES)})
        assert out.returncode == 0, out.stderr
        issues = json.loads(out.stdout)
        assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, issues["messages"][:5]


# ---------------------------------------------------------------- strict reading

@pytest.mark.parametrize("mutate,match", [
    (lambda b: b[:10], "not a glTF binary"),
    (lambda b: b"glTF" + (3).to_bytes(4, "little") + b[8:], "version 3"),
    (lambda b: b[:-4], "length"),
    (lambda b: b[:12] + b[12:16] + b"XXXX" + b[20:], "JSON chunk"),
])
def test_bad_glb_is_a_one_line_error(synth_glb, tmp_path, mutate, match):
    p = tmp_path / "bad.glb"
    p.write_bytes(mutate((synth_glb / "w.glb").read_bytes()))
    with pytest.raises(MotionFormatError, match=match) as exc:
        load_motion(p)
    assert str(p) in str(exc.value)


def test_glb_whose_accessor_points_outside_is_refused(synth_glb, tmp_path):
    import struct

    doc, binary = parse_glb((synth_glb / "w.glb").read_bytes())
    doc["accessors"][0]["count"] = 900_000  # within the frame limit, beyond the view
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    data = struct.pack("<4sII", b"glTF", 2, 28 + len(js) + len(binary)) + struct.pack("<I4s", len(js), b"JSON") + js
    data += struct.pack("<I4s", len(binary), b"BIN\0") + binary
    (tmp_path / "o.glb").write_bytes(data)
    with pytest.raises(MotionFormatError, match="outside its buffer"):
        load_motion(tmp_path / "o.glb")
