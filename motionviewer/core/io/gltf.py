"""glTF 2.0 binary (``.glb``) out and back in: a skinned skeleton with its animation.

glTF is the route into Unity, Unreal, Godot, three.js, Babylon and web viewers, and Blender imports
it natively. What is written, from any :class:`~motionviewer.core.io.bvh.BvhData` (a source BVH
as it is, or :func:`~motionviewer.core.io.bvh_export.motion_to_bvh` of a canonical motion):

* one node per joint, its rest translation the BVH offset, in metres (glTF's unit), Y up, facing
  +Z (glTF's axes, the same as BVH's habit);
* one animation: a rotation channel (unit quaternions, sign-continuous so linear interpolation
  takes the short way) for every joint with rotation channels, a translation channel for every
  joint with position channels (the root; stretch channels if asked for), sampled at the BVH's
  frame times, ``LINEAR``;
* a skin over the joints (inverse bind matrices of the rest pose) and a mesh of one thin
  double pyramid per bone, each vertex weighted wholly to the bone's parent joint, so importers
  make an armature and show the bones.

No library: a GLB is a 12-byte header, a JSON chunk and a binary chunk, written here with ``json``
and ``struct`` in pure numpy, so the lean core gains no dependency (and stays numpy/scipy only).
The tests read the files back with pygltflib, an independent parser, and run the Khronos
validator on them where it is installed.

:func:`read_gltf` reads such a file back (and any GLB with one skin and a joint animation) into a
:class:`Motion` of joint positions, strictly: chunk lengths, every index, offset, stride, count,
component type and magnitude, and the node graph are checked before a byte is decoded.

Why not pygltflib for reading (issue 22 asked): it is kept as the tests' independent parser, not
made a core dependency, because it would do none of the part that matters on a hostile file. Its
``load_from_bytes`` parses the JSON with plain ``json`` through dataclasses-json (a deep chunk
still raises ``RecursionError``, 1e400 still becomes ``inf``), warns rather than fails on a wrong
version or an unknown chunk, raises ``struct.error`` on a short file, and checks no index, offset,
stride or count, so every check here would still be written over its objects; it would add
dataclasses-json, marshmallow, typing-inspect and deprecated to a core that is numpy/scipy only.
The container itself is 30 lines of ``struct`` here.
"""

from __future__ import annotations

import json
import os
import reprlib
import struct
from typing import TYPE_CHECKING, Any

import numpy as np

from motionviewer.core.errors import MotionFormatError, MotionViewerError
from motionviewer.core.io.atomic import atomic_path
from motionviewer.core.io.files import loads_json, memory_budget, read_file_bytes
# scipy's from_euler quaternions in numpy: scipy.spatial.transform costs 75-90 ms of a `synth --out x.glb`
from motionviewer.core.lite import euler_quats

if TYPE_CHECKING:  # for annotations only: imported where used, to keep start-up short
    from motionviewer.core.io.bvh import BvhData
    from motionviewer.core.motion import Motion

__all__ = ["write_gltf", "read_gltf", "gltf_document", "parse_glb"]

_FLOAT, _USHORT, _UINT = 5126, 5123, 5125
_ARRAY, _ELEMENTS = 34962, 34963
_NCOMP = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
_DTYPE = {_FLOAT: np.float32, _USHORT: np.uint16, _UINT: np.uint32, 5121: np.uint8}
#: a GLB larger than this is not read (a 2-hour 120 fps take of 100 joints is about 400 MB)
MAX_GLB_BYTES = 1_000_000_000
#: nor a JSON chunk larger than this (a 1,000-joint file of motionviewer's holds about 0.3 MB)
MAX_JSON_BYTES = 64 * 2**20


class _Buffer:
    """The binary chunk being built: each array appended 4-byte aligned as its own buffer view."""

    def __init__(self):
        self.parts, self.length, self.views, self.accessors = [], 0, [], []

    def add(self, array, kind, *, target=None, minmax=False) -> int:
        array = np.ascontiguousarray(array)
        comp = {np.dtype(np.float32): _FLOAT, np.dtype(np.uint16): _USHORT, np.dtype(np.uint32): _UINT}[array.dtype]
        data = array.tobytes()
        view = {"buffer": 0, "byteOffset": self.length, "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.views.append(view)
        pad = (-len(data)) % 4
        self.parts.append(data + b"\0" * pad)
        self.length += len(data) + pad
        acc = {"bufferView": len(self.views) - 1, "componentType": comp, "count": int(array.shape[0]), "type": kind}
        if minmax:
            flat = array.reshape(array.shape[0], -1)
            acc["min"] = [float(v) for v in flat.min(axis=0)]
            acc["max"] = [float(v) for v in flat.max(axis=0)]
        self.accessors.append(acc)
        return len(self.accessors) - 1


def _local_rotations(bvh):
    """Per joint, the (F, 3, 3) local rotation from its rotation channels (``None`` if it has none),
    and the (F, 3) local translation where it has position channels (``None`` otherwise)."""
    starts = bvh.channel_slices()
    rots: list[np.ndarray | None] = []  # (F, 4) quaternions, or None
    trans: list[np.ndarray | None] = []
    for j, chans in enumerate(bvh.channels):
        s = starts[j]
        axes = "".join(c[0].upper() for c in chans if c.lower().endswith("rotation"))
        cols = [s + k for k, c in enumerate(chans) if c.lower().endswith("rotation")]
        rots.append(euler_quats(axes, bvh.motion[:, cols], degrees=True) if axes else None)
        pos = [(s + k, "xyz".index(c[0].lower())) for k, c in enumerate(chans) if c.lower().endswith("position")]
        if pos:
            t = np.tile(np.asarray(bvh.offsets[j], dtype=float), (bvh.n_frames, 1))
            for col, axis in pos:
                t[:, axis] = bvh.motion[:, col]
            trans.append(t)
        else:
            trans.append(None)
    return rots, trans


def _quaternions(q) -> np.ndarray:
    """The (F, 4) x, y, z, w quaternions ``q``, each frame's sign chosen nearest the last frame's."""
    flip = np.concatenate([[False], np.sum(q[1:] * q[:-1], axis=1) < 0])
    sign = np.where(np.logical_xor.accumulate(flip), -1.0, 1.0)
    return q * sign[:, None]


def _bone_mesh(rest, parents):
    """Vertices (V, 3), joint index per vertex (V,), triangles (T, 3) of a double pyramid per bone."""
    verts: list[np.ndarray] = []
    joints: list[int] = []
    tris: list[tuple[int, int, int]] = []
    for j, p in enumerate(parents):
        if p < 0:
            continue
        a, b = rest[p], rest[j]
        d = b - a
        length = float(np.linalg.norm(d))
        if length < 1e-6:
            continue
        u = d / length
        side = np.cross(u, [0.0, 0.0, 1.0] if abs(u[2]) < 0.9 else [1.0, 0.0, 0.0])
        side /= np.linalg.norm(side)
        other = np.cross(u, side)
        r = max(0.08 * length, 0.004)
        mid = a + 0.15 * d
        ring = [mid + r * (np.cos(t) * side + np.sin(t) * other) for t in np.arange(4) * np.pi / 2]
        base = len(verts)
        verts.extend([a, b] + ring)
        joints.extend([p] * 6)
        for k in range(4):
            r0, r1 = base + 2 + k, base + 2 + (k + 1) % 4
            tris.extend([(base, r1, r0), (base + 1, r0, r1)])
    return np.array(verts, dtype=float).reshape(-1, 3), np.array(joints, dtype=int), np.array(tris, dtype=int).reshape(-1, 3)


def _rest_world(offsets, parents) -> np.ndarray:
    rest = np.zeros((len(parents), 3))
    for j, p in enumerate(parents):
        rest[j] = offsets[j] + (rest[p] if p >= 0 else 0.0)
    return rest


def gltf_document(bvh: BvhData, *, scale: float = 1.0, name: str = "motion") -> tuple[dict[str, Any], bytes]:
    """The glTF JSON (a dict) and its binary chunk (bytes) for ``bvh``.

    Parameters
    ----------
    bvh : BvhData
    scale : float
        Metres per BVH file unit.
    name : str
        Scene and animation name.

    Returns
    -------
    (dict, bytes)
    """
    n_joints = len(bvh.names)
    if n_joints > 65535:
        raise MotionViewerError(f"{n_joints} joints: glTF's skin indices here take at most 65535")
    offsets = np.asarray(bvh.offsets, dtype=float) * scale
    buf = _Buffer()
    nodes: list[dict[str, Any]] = []
    for j, n in enumerate(bvh.names):
        kids = [c for c, p in enumerate(bvh.parents) if p == j]
        node = {"name": str(n), "translation": [float(v) for v in offsets[j]]}
        if kids:
            node["children"] = kids
        nodes.append(node)
    times = (np.arange(bvh.n_frames) * bvh.frame_time).astype(np.float32)
    t_acc = buf.add(times, "SCALAR", minmax=True)
    rots, trans = _local_rotations(bvh)
    samplers, channels = [], []
    for j in range(n_joints):
        for path, values in (("rotation", None if rots[j] is None else _quaternions(rots[j])),
                             ("translation", None if trans[j] is None else trans[j] * scale)):
            if values is None:
                continue
            out = buf.add(values.astype(np.float32), "VEC4" if path == "rotation" else "VEC3")
            samplers.append({"input": t_acc, "output": out, "interpolation": "LINEAR"})
            channels.append({"sampler": len(samplers) - 1, "target": {"node": j, "path": path}})
    rest = _rest_world(offsets, bvh.parents)
    ibm = np.tile(np.eye(4), (n_joints, 1, 1))
    ibm[:, :3, 3] = -rest
    ibm_acc = buf.add(np.swapaxes(ibm, 1, 2).reshape(n_joints, 16).astype(np.float32), "MAT4")  # column-major
    verts, vjoint, tris = _bone_mesh(rest, bvh.parents)
    roots = [j for j, p in enumerate(bvh.parents) if p < 0]
    scene_nodes = list(roots)
    meshes: list[dict[str, Any]] = []
    if len(verts):
        jw = np.zeros((len(verts), 4), dtype=np.uint16)
        jw[:, 0] = vjoint
        wt = np.zeros((len(verts), 4), dtype=np.float32)
        wt[:, 0] = 1.0
        attrs = {"POSITION": buf.add(verts.astype(np.float32), "VEC3", target=_ARRAY, minmax=True),
                 "JOINTS_0": buf.add(jw, "VEC4", target=_ARRAY),
                 "WEIGHTS_0": buf.add(wt, "VEC4", target=_ARRAY)}
        idx = buf.add(tris.reshape(-1).astype(np.uint32), "SCALAR", target=_ELEMENTS)
        meshes.append({"name": f"{name}_bones", "primitives": [{"attributes": attrs, "indices": idx, "mode": 4}]})
        nodes.append({"name": f"{name}_bones", "mesh": 0, "skin": 0})
        scene_nodes.append(len(nodes) - 1)
    doc: dict[str, Any] = {
        "asset": {"version": "2.0", "generator": "motionviewer"},
        "scene": 0, "scenes": [{"name": name, "nodes": scene_nodes}], "nodes": nodes,
        "skins": [{"name": f"{name}_skeleton", "joints": list(range(n_joints)), "skeleton": roots[0],
                   "inverseBindMatrices": ibm_acc}],
        "animations": [{"name": name, "samplers": samplers, "channels": channels}] if channels else [],
        "accessors": buf.accessors, "bufferViews": buf.views, "buffers": [{"byteLength": buf.length}],
    }
    if meshes:
        doc["meshes"] = meshes
    if not doc["animations"]:
        del doc["animations"]
    return doc, b"".join(buf.parts)


def write_gltf(bvh: BvhData, path: str | os.PathLike[str], *, scale: float = 1.0, name: str | None = None) -> None:
    """Write ``bvh`` as a GLB file (atomically); see :func:`gltf_document` and the module notes.

    Parameters
    ----------
    bvh : BvhData
    path : str or os.PathLike
        The ``.glb`` to write.
    scale : float
        Metres per BVH file unit (glTF is in metres).
    name : str, optional
        Scene and animation name (the file stem by default).
    """
    path = os.fspath(path)
    doc, binary = gltf_document(bvh, scale=scale, name=name or os.path.splitext(os.path.basename(path))[0])
    js = json.dumps(doc, separators=(",", ":")).encode("utf-8")
    js += b" " * ((-len(js)) % 4)
    total = 12 + 8 + len(js) + 8 + len(binary)
    with atomic_path(path, suffix=".glb") as tmp:
        with open(tmp, "wb") as fh:
            fh.write(struct.pack("<4sII", b"glTF", 2, total))
            fh.write(struct.pack("<I4s", len(js), b"JSON") + js)
            fh.write(struct.pack("<I4s", len(binary), b"BIN\0") + binary)


def _check_magic(head: bytes) -> None:
    """Refuse a file that does not start like a GLB from its first bytes, before the rest is read."""
    if head[:4] != b"glTF":
        raise MotionFormatError("not a glTF binary", None, None, "a file starting with 'glTF'")


def parse_glb(data: bytes, path: str | os.PathLike[str] | None = None) -> tuple[dict[str, Any], bytes]:
    """The JSON (dict) and binary chunk (bytes) of a GLB, its container checked.

    The JSON chunk goes through :func:`~motionviewer.core.io.files.loads_json` (nesting at most
    64 deep, finite numbers, short integers), as every other JSON motionviewer reads.

    Raises
    ------
    MotionFormatError
        For a bad magic, version, length or chunk, or JSON that is not a bounded object.
    """
    if len(data) < 20 or data[:4] != b"glTF":
        raise MotionFormatError("not a glTF binary", path, None, "a file starting with 'glTF'")
    _, version, length = struct.unpack_from("<4sII", data)
    if version != 2 or length != len(data):
        raise MotionFormatError(f"glTF version {version}, length {length} of a {len(data)}-byte file", path, None,
                                "version 2 and the file's length")
    js_len, js_type = struct.unpack_from("<I4s", data, 12)
    if js_type != b"JSON" or 20 + js_len > len(data):
        raise MotionFormatError("first chunk is not a JSON chunk inside the file", path)
    if js_len > MAX_JSON_BYTES:
        raise MotionFormatError(f"glTF JSON chunk of {js_len} bytes", path, None, f"at most {MAX_JSON_BYTES} bytes")
    try:
        text = data[20:20 + js_len].decode("utf-8")
    except UnicodeDecodeError as exc:
        raise MotionFormatError(f"glTF JSON chunk is not UTF-8 (offset {20 + exc.start})", path) from None
    doc = loads_json(text, path, "glTF JSON")
    binary = b""
    at = 20 + js_len
    if at + 8 <= len(data):
        b_len, b_type = struct.unpack_from("<I4s", data, at)
        if b_type != b"BIN\0" or at + 8 + b_len > len(data):
            raise MotionFormatError("second chunk is not a BIN chunk inside the file", path)
        binary = data[at + 8: at + 8 + b_len]
    if not isinstance(doc, dict):
        raise MotionFormatError("glTF JSON is not an object", path)
    return doc, binary


# -- validation: every index, offset, stride, count and the node graph, before a byte is touched --
def _show(value: Any) -> str:
    return reprlib.repr(value)


def _objects(parent: dict, key: str, path, where: str = "glTF") -> list:
    """``parent[key]``, a list of objects (empty when absent)."""
    items = parent.get(key, [])
    if not isinstance(items, list) or not all(isinstance(x, dict) for x in items):
        raise MotionFormatError(f"{where} {key!r} is {_show(items)}", path, None, "a list of objects")
    return items


def _int(value: Any, what: str, path, low: int = 0, high: int | None = None) -> int:
    """``value`` if it is an integer in ``[low, high]`` (JSON has no other kind of index or size)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < low or (high is not None and value > high):
        rng = f"{low}..{high}" if high is not None else f">= {low}"
        raise MotionFormatError(f"{what} is {_show(value)}", path, None, f"an integer {rng}")
    return value


def _index(value: Any, n: int, what: str, path) -> int:
    if n == 0:
        raise MotionFormatError(f"{what} is {_show(value)}, but there is none to point at", path)
    return _int(value, what, path, 0, n - 1)


def _vector(node: dict, key: str, default: list, path, where: str, max_abs: float) -> list:
    """A node's ``translation`` or ``rotation``: ``len(default)`` finite numbers of bounded magnitude."""
    v = node.get(key, default)
    if (not isinstance(v, list) or len(v) != len(default)
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and abs(x) <= max_abs for x in v)):
        raise MotionFormatError(f"{where} {key} is {_show(v)}", path, None,
                                f"{len(default)} numbers of magnitude at most {max_abs:g}")
    return v


class _View:
    """One accessor, validated: where its elements are in the binary chunk and what they are."""

    def __init__(self, doc: dict, binary: bytes, index: Any, kind: str, path) -> None:
        accessors, views = _objects(doc, "accessors", path), _objects(doc, "bufferViews", path)
        self.index = i = _index(index, len(accessors), "an accessor index", path)
        acc, where = accessors[i], f"accessor {i}"
        if "sparse" in acc or "bufferView" not in acc:
            raise MotionFormatError(f"{where} is sparse or has no bufferView", path, None, "a plain accessor")
        v = _index(acc["bufferView"], len(views), f"{where}'s bufferView", path)
        view = views[v]
        comp = acc.get("componentType")
        if isinstance(comp, bool) or not isinstance(comp, int) or comp not in _DTYPE:
            raise MotionFormatError(f"{where}'s componentType is {_show(comp)}", path, None,
                                    "5121, 5123, 5125 or 5126")
        if acc.get("type") != kind:
            raise MotionFormatError(f"{where} is {_show(acc.get('type'))}", path, None, kind)
        self.dtype = np.dtype(_DTYPE[comp]).newbyteorder("<")
        self.ncomp = _NCOMP[kind]
        elem = self.dtype.itemsize * self.ncomp
        from motionviewer.core.io.positions import MAX_FRAMES

        # per-frame arrays: more elements than the frame limit is no motion (and would be decoded)
        self.count = _int(acc.get("count"), f"{where}'s count", path, 1, MAX_FRAMES)
        offset = _int(acc.get("byteOffset", 0), f"{where}'s byteOffset", path)
        if _int(view.get("buffer"), f"bufferView {v}'s buffer", path) != 0:
            raise MotionFormatError(f"bufferView {v} is in buffer {view['buffer']}", path, None,
                                    "buffer 0, the GLB's own binary chunk")
        v_off = _int(view.get("byteOffset", 0), f"bufferView {v}'s byteOffset", path)
        v_len = _int(view.get("byteLength"), f"bufferView {v}'s byteLength", path, 1)
        # a stride below the element size overlaps elements (1 byte made 50 MB decode to 1.7 GB)
        # and a negative one read before the buffer (SIGSEGV); 252 is the glTF maximum
        stride = view.get("byteStride")
        self.stride = elem if stride is None else _int(stride, f"bufferView {v}'s byteStride", path, elem, max(elem, 252))
        if v_off + v_len > len(binary):
            raise MotionFormatError(f"bufferView {v} reaches outside the binary chunk", path, None,
                                    f"bytes within 0..{len(binary)}")
        if offset + self.stride * (self.count - 1) + elem > v_len:
            raise MotionFormatError(f"{where} reaches outside its buffer view", path)
        self.start, self.elem, self.binary, self.path = v_off + offset, elem, binary, path

    def nbytes(self) -> int:
        """Bytes of the decoded (float64) array."""
        return self.count * self.ncomp * 8

    def decode(self, max_abs: float) -> np.ndarray:
        """The (count, n_components) float64 array; finite, of magnitude at most ``max_abs``."""
        # np.ndarray checks the strides against the buffer itself: bounds are checked twice
        raw = np.ndarray((self.count, self.elem), np.uint8, buffer=self.binary, offset=self.start,
                         strides=(self.stride, 1))
        out = np.ascontiguousarray(raw).view(self.dtype).reshape(self.count, self.ncomp).astype(np.float64)
        if not np.all(np.isfinite(out)):
            raise MotionFormatError(f"accessor {self.index} holds values that are not finite", self.path)
        if out.size and float(np.abs(out).max()) > max_abs:
            raise MotionFormatError(f"accessor {self.index} holds a magnitude of {float(np.abs(out).max()):g}",
                                    self.path, None, f"at most {max_abs:g}")
        return out


def _parents_and_order(nodes: list, path) -> tuple[list, list]:
    """Each node's parent (-1 for a root) and the nodes parents first, in O(nodes).

    Raises
    ------
    MotionFormatError
        For a bad child index, a node with two parents, or a cycle (glTF's nodes form a forest).
    """
    parent = [-1] * len(nodes)
    for i, node in enumerate(nodes):
        kids = node.get("children", [])
        if not isinstance(kids, list):
            raise MotionFormatError(f"node {i}'s children are {_show(kids)}", path, None, "a list of node indices")
        for c in kids:
            c = _index(c, len(nodes), f"a child of node {i}", path)
            if parent[c] != -1 or c == i:
                raise MotionFormatError(f"node {c} is a child of node {i} and of node {parent[c] if c != i else i}",
                                        path, None, "one parent per node (the nodes form a forest)")
            parent[c] = i
    order = [i for i, p in enumerate(parent) if p < 0]
    k = 0
    while k < len(order):  # breadth first from the roots: parents before children
        order.extend(nodes[order[k]].get("children", []))
        k += 1
    if len(order) < len(nodes):  # what no root reaches hangs in a cycle (every node has one parent)
        seen = set(order)
        lost = next(i for i in range(len(nodes)) if i not in seen)
        raise MotionFormatError(f"node {lost} is in (or below) a cycle of nodes", path, None,
                                "a node hierarchy without cycles")
    return parent, order


def _skeleton(doc, path):
    """Skin joint node indices, their names and parent indices (within the skin), parents first."""
    from motionviewer.core.io.positions import MAX_JOINTS

    nodes = _objects(doc, "nodes", path)
    skins = _objects(doc, "skins", path)
    joints = skins[0].get("joints") if skins else None
    if not isinstance(joints, list) or not joints:
        raise MotionFormatError("no skin: motionviewer reads a glTF's first skin as the skeleton", path)
    if len(joints) > MAX_JOINTS:
        raise MotionFormatError(f"the skin has {len(joints)} joints", path, None, f"at most {MAX_JOINTS}")
    joints = [_index(j, len(nodes), "a skin joint", path) for j in joints]
    first = {j: k for k, j in enumerate(joints)}
    if len(first) != len(joints):
        dup = next(j for k, j in enumerate(joints) if first[j] != k)
        raise MotionFormatError(f"the skin lists node {dup} twice", path, None, "each joint once")
    parent, order = _parents_and_order(nodes, path)
    above = [-1] * len(nodes)  # each node's nearest ancestor among the skin's joints
    for i in order:
        p = parent[i]
        if p >= 0:
            above[i] = p if p in first else above[p]
    # the skin's own order where it lists parents first (motionviewer's files do), else by depth
    if not all(above[j] < 0 or first[above[j]] < first[j] for j in joints):
        joints = [i for i in order if i in first]
    pos = {j: k for k, j in enumerate(joints)}
    parents = [pos[above[j]] if above[j] >= 0 else -1 for j in joints]
    if sum(1 for p in parents if p < 0) != 1:
        raise MotionFormatError("the skin's joints do not form one tree", path)
    names = []
    for j in joints:
        name = nodes[j].get("name", "")
        if not isinstance(name, str):
            raise MotionFormatError(f"node {j}'s name is {_show(name)}", path, None, "a string")
        names.append(name or f"joint{j}")
    if len(set(names)) != len(names):
        seen: set[str] = set()
        dup = next(n for n in names if n in seen or seen.add(n))  # type: ignore[func-returns-value]
        raise MotionFormatError(f"joint name {dup!r} appears twice", path, None, "a distinct name for each joint")
    return joints, names, parents


def _channels(doc, path, joints) -> dict:
    """``{(node, "rotation" | "translation"): sampler}`` of the first animation's channels on the
    skin's joints (the others are not read)."""
    anims = _objects(doc, "animations", path)
    if not anims:
        raise MotionFormatError("no animation", path)
    n_nodes = len(doc["nodes"])
    channels = _objects(anims[0], "channels", path, "animation 0's")
    samplers = _objects(anims[0], "samplers", path, "animation 0's")
    wanted: dict[tuple[int, str], dict] = {}
    skin = set(joints)
    for c, ch in enumerate(channels):
        target = ch.get("target")
        if not isinstance(target, dict):
            raise MotionFormatError(f"channel {c}'s target is {_show(target)}", path, None, "an object")
        what = target.get("path")
        if target.get("node") is None or what not in ("rotation", "translation"):
            continue  # scale, weights, or a target of an extension
        node = _index(target.get("node"), n_nodes, f"channel {c}'s target node", path)
        if node not in skin:
            continue
        sampler = samplers[_index(ch.get("sampler"), len(samplers), f"channel {c}'s sampler", path)]
        if sampler.get("interpolation", "LINEAR") not in ("LINEAR", "STEP"):
            raise MotionFormatError(f"channel {c}'s interpolation is {_show(sampler.get('interpolation'))}", path,
                                    None, "LINEAR or STEP (read as LINEAR)")
        if (node, what) in wanted:
            raise MotionFormatError(f"two channels animate node {node}'s {what}", path, None, "one each")
        wanted[(node, what)] = sampler
    if not wanted:
        raise MotionFormatError("the animation has no channels on the skin's joints", path)
    return wanted


def _sampled(doc, binary, path, order):
    """Frame times (F,) and per joint node its local (F, 4) rotations and (F, 3) translations."""
    from motionviewer.core.io.bvh import MAX_ABS
    from motionviewer.core.io.positions import MAX_VALUES

    nodes = doc["nodes"]
    wanted = _channels(doc, path, order)
    views: dict[int, _View] = {}
    pairs = []
    for (node, what), s in wanted.items():
        t = _View(doc, binary, s.get("input"), "SCALAR", path)
        v = _View(doc, binary, s.get("output"), "VEC4" if what == "rotation" else "VEC3", path)
        if v.count != t.count:
            raise MotionFormatError(f"accessor {v.index}: {v.count} values for {t.count} times", path)
        views.update({t.index: t, v.index: v})
        pairs.append((node, what, t.index, v.index))
    main = max((ti for _, _, ti, _ in pairs), key=lambda ti: views[ti].count)  # the longest times
    n = views[main].count
    # the arrays this builds, checked before any is: per joint and frame a rotation, a
    # translation and their composition (scipy's Rotation), and the positions
    need = n * len(order) * 8 * (4 + 3 + 4 + 3 + 3) + sum(w.nbytes() for w in views.values())
    if n * len(order) * 3 > MAX_VALUES or need > memory_budget():
        raise MotionFormatError(f"{n} frames of {len(order)} joints need {need / 2**30:.1f} GiB", path, None,
                                f"at most {MAX_VALUES} position values and half the memory available")
    data = {i: w.decode(MAX_ABS) for i, w in views.items()}
    for _, _, ti, _ in pairs:
        if np.any(np.diff(data[ti][:, 0]) <= 0):
            raise MotionFormatError(f"accessor {ti}: animation times must increase", path)
    times = data[main][:, 0]
    rot = {j: np.tile(_vector(nodes[j], "rotation", [0, 0, 0, 1], path, f"node {j}", MAX_ABS), (n, 1)).astype(float)
           for j in order}
    tra = {j: np.tile(_vector(nodes[j], "translation", [0, 0, 0], path, f"node {j}", MAX_ABS), (n, 1)).astype(float)
           for j in order}
    for node, what, ti, vi in pairs:
        values = data[vi]
        # on our own files every sampler shares the times; others are resampled linearly onto them
        if ti != main:
            values = np.column_stack([np.interp(times, data[ti][:, 0], values[:, c]) for c in range(values.shape[1])])
        (rot if what == "rotation" else tra)[node] = values
    return times, rot, tra


def read_gltf(path: str | os.PathLike[str], name: str | None = None) -> Motion:
    """Read a GLB's first skin and first animation as joint positions (metres, Y up).

    The file goes through the front door of :mod:`motionviewer.core.io.files` (a regular file of
    at most :data:`MAX_GLB_BYTES`, its magic checked before the rest is read); every index,
    offset, stride, count, magnitude and the node graph (one parent a node, no cycles, no joint
    listed twice, no two joints of one name) is checked before an array is decoded, and the
    result meets npz's frame and joint limits.

    Returns
    -------
    Motion
        One joint per skin joint (node names), at the animation's frame times.

    Raises
    ------
    MotionFormatError
        Naming the file, for a bad container, accessor, skin, node graph or animation.
    """
    from scipy.spatial.transform import Rotation  # reading only: writing needs none of it (see the imports)

    from motionviewer.core.io.positions import check_motion_arrays
    from motionviewer.core.motion import Motion

    path = os.fspath(path)
    data = read_file_bytes(path, "glTF", MAX_GLB_BYTES, check_head=_check_magic)
    doc, binary = parse_glb(data, path)
    order, names, parents = _skeleton(doc, path)
    times, rot, tra = _sampled(doc, binary, path, order)
    n = len(times)
    pos = np.zeros((n, len(order), 3))
    world: list[Any] = [None] * len(order)
    for k, j in enumerate(order):
        q = rot[j]
        norm = np.linalg.norm(q, axis=1, keepdims=True)
        if np.any(norm < 1e-6):
            raise MotionFormatError(f"joint {names[k]!r} has a zero rotation quaternion", path)
        r = Rotation.from_quat(q / norm)
        p = parents[k]
        if p < 0:
            world[k], pos[:, k] = r, tra[j]
        else:
            world[k] = world[p] * r
            pos[:, k] = pos[:, p] + world[p].apply(tra[j])
    fps = 1.0 / float(np.median(np.diff(times))) if n > 1 else 30.0
    from motionviewer.core.io import tidy_fps

    fps = tidy_fps(fps)
    check_motion_arrays(path, pos, fps, names, parents)
    stem = os.path.splitext(os.path.basename(path))[0]
    try:
        return Motion(pos, fps, tuple(names), tuple(parents), name or stem, path, {"format": "gltf"})
    except MotionViewerError as exc:
        raise MotionFormatError(str(exc), path) from None
