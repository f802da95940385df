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
:class:`Motion` of joint positions, strictly: chunk lengths, accessor bounds, component types,
counts and sizes are checked before use.
"""

from __future__ import annotations

import json
import os
import struct
from typing import TYPE_CHECKING, Any

import numpy as np

from motionviewer.core.errors import MotionFormatError, MotionViewerError
from motionviewer.core.io.atomic import atomic_path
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


def parse_glb(data: bytes, path: str | os.PathLike[str] | None = None) -> tuple[dict[str, Any], bytes]:
    """The JSON (dict) and binary chunk (bytes) of a GLB, its container checked.

    Raises
    ------
    MotionFormatError
        For a bad magic, version, length or chunk.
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
    try:
        doc = json.loads(data[20:20 + js_len].decode("utf-8"))
    except (UnicodeDecodeError, ValueError) as exc:
        raise MotionFormatError(f"glTF JSON chunk does not parse: {exc}", path) from None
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


def _accessor(doc, binary, index, path, kind=None) -> np.ndarray:
    """Accessor ``index`` as an array (count, n_components), bounds and types checked."""
    try:
        acc = doc["accessors"][index]
        view = doc["bufferViews"][acc["bufferView"]]
        dtype = np.dtype(_DTYPE[acc["componentType"]]).newbyteorder("<")
        ncomp = _NCOMP[acc["type"]]
        count = int(acc["count"])
        start = int(view.get("byteOffset", 0)) + int(acc.get("byteOffset", 0))
        stride = int(view.get("byteStride", 0)) or dtype.itemsize * ncomp
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        raise MotionFormatError(f"bad accessor {index}: {exc!r}", path) from None
    if kind is not None and acc["type"] != kind:
        raise MotionFormatError(f"accessor {index} is {acc['type']}", path, None, kind)
    end = start + stride * (count - 1) + dtype.itemsize * ncomp if count else start
    view_end = int(view.get("byteOffset", 0)) + int(view.get("byteLength", 0))
    if count < 0 or start < 0 or end > view_end or view_end > len(binary) or view.get("buffer", 0) != 0:
        raise MotionFormatError(f"accessor {index} reaches outside its buffer", path)
    raw = np.lib.stride_tricks.as_strided(np.frombuffer(binary, dtype=np.uint8, count=end - start, offset=start),
                                          shape=(count, dtype.itemsize * ncomp), strides=(stride, 1))
    out = np.ascontiguousarray(raw).view(dtype).reshape(count, ncomp).astype(np.float64)
    if not np.all(np.isfinite(out)):
        raise MotionFormatError(f"accessor {index} holds values that are not finite", path)
    return out


def _skeleton(doc, path):
    """Skin joint node indices, their names and parent indices (within the skin), parents first."""
    try:
        joints = [int(j) for j in doc["skins"][0]["joints"]]
        nodes = doc["nodes"]
    except (KeyError, IndexError, TypeError, ValueError):
        raise MotionFormatError("no skin: motionviewer reads a glTF's first skin as the skeleton", path) from None
    parent_node = {}
    for i, node in enumerate(nodes):
        for c in node.get("children", []):
            parent_node[c] = i
    pos = {}

    def depth(n):
        d = 0
        while n in parent_node and d <= len(nodes):
            n, d = parent_node[n], d + 1
        return d

    # the skin's own order where it lists parents first (motionviewer's files do), else by depth
    first: dict[int | None, int] = {j: k for k, j in enumerate(joints)}  # None: a root's parent
    in_order = all(first.get(parent_node.get(j), -1) < first[j] for j in joints)
    order = joints if in_order else sorted(joints, key=depth)
    for k, j in enumerate(order):
        pos[j] = k
    parents = []
    for j in order:
        p = parent_node.get(j)
        while p is not None and p not in pos:
            p = parent_node.get(p)
        parents.append(-1 if p is None else pos[p])
    if sum(1 for p in parents if p < 0) != 1:
        raise MotionFormatError("the skin's joints do not form one tree", path)
    names = [str(nodes[j].get("name") or f"joint{j}") for j in order]
    return order, names, parents


def _sampled(doc, binary, path, order):
    """Frame times (F,) and per joint node its local (F, 4) rotations and (F, 3) translations."""
    nodes = doc["nodes"]
    anims = doc.get("animations") or []
    if not anims:
        raise MotionFormatError("no animation", path)
    anim = anims[0]
    channels = anim.get("channels", [])
    samplers = anim.get("samplers", [])
    inputs: dict[int, np.ndarray] = {}  # accessor: key times
    for ch in channels:
        s = samplers[ch["sampler"]]
        inputs.setdefault(s["input"], _accessor(doc, binary, s["input"], path, "SCALAR")[:, 0])
    if not inputs:
        raise MotionFormatError("the animation has no channels", path)
    times = max(inputs.values(), key=len)
    if len(times) < 1 or np.any(np.diff(times) <= 0):
        raise MotionFormatError("animation times must increase", path)
    rot = {j: np.tile(nodes[j].get("rotation", [0, 0, 0, 1]), (len(times), 1)).astype(float) for j in order}
    tra = {j: np.tile(nodes[j].get("translation", [0, 0, 0]), (len(times), 1)).astype(float) for j in order}
    for ch in channels:
        node, what = ch["target"].get("node"), ch["target"].get("path")
        if node not in rot or what not in ("rotation", "translation"):
            continue
        s = samplers[ch["sampler"]]
        t = inputs[s["input"]]
        v = _accessor(doc, binary, s["output"], path, "VEC4" if what == "rotation" else "VEC3")
        if len(v) != len(t):
            raise MotionFormatError(f"sampler {ch['sampler']}: {len(v)} values for {len(t)} times", path)
        # on our own files every sampler shares the times; others are resampled linearly onto them
        v = np.column_stack([np.interp(times, t, v[:, c]) for c in range(v.shape[1])])
        (rot if what == "rotation" else tra)[node] = v
    return times, rot, tra


def read_gltf(path: str | os.PathLike[str], name: str | None = None) -> Motion:
    """Read a GLB's first skin and first animation as joint positions (metres, Y up).

    Returns
    -------
    Motion
        One joint per skin joint (node names), at the animation's frame times.

    Raises
    ------
    MotionFormatError
        Naming the file, for a bad container, accessor, skin or animation.
    """
    from scipy.spatial.transform import Rotation  # reading only: writing needs none of it (see the imports)

    from motionviewer.core.motion import Motion

    path = os.fspath(path)
    try:
        if os.path.getsize(path) > MAX_GLB_BYTES:
            raise MotionFormatError("file is too large", path, None, f"at most {MAX_GLB_BYTES} bytes")
        with open(path, "rb") as fh:
            data = fh.read()
    except OSError as exc:
        raise MotionFormatError(f"cannot read: {exc.strerror or exc}", path) from None
    doc, binary = parse_glb(data, path)
    try:
        order, names, parents = _skeleton(doc, path)
        times, rot, tra = _sampled(doc, binary, path, order)
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        raise MotionFormatError(f"malformed glTF: {exc!r}", path) from None
    n = len(times)
    pos = np.zeros((n, len(order), 3))
    world = [None] * len(order)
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

    stem = os.path.splitext(os.path.basename(path))[0]
    try:
        return Motion(pos, tidy_fps(fps), tuple(names), tuple(parents), name or stem, path, {"format": "gltf"})
    except MotionViewerError as exc:
        raise MotionFormatError(str(exc), path) from None
