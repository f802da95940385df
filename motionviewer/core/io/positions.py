"""Joint positions in and out: npz and CSV, read back strictly.

npz arrays: ``positions`` (n_frames, n_joints, 3) in the file's unit and axes, ``fps`` (scalar),
``joint_names`` (n_joints,) str, ``parents`` (n_joints,) int, and ``unit``, ``up``, ``forward``
(str scalars; files without them are metres, Y up, facing +Z). CSV: a ``# fps=.. joints=..
units=.. up=.. forward=.. parents=..`` comment line, a header, then one row a frame: ``frame``,
``time``, then ``<joint>_x, <joint>_y, <joint>_z`` per joint.

The readers trust nothing: ``np.load(allow_pickle=False)``, each array's header read (and its
size capped) before its data, dtypes, shapes, finiteness, frame and joint counts and the joint
tree checked; any fault is a :class:`MotionFormatError` naming the file. Both give metres, Y up.
"""

from __future__ import annotations

import io
import logging
import lzma
import os
import re
import zipfile
import zlib
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from motionviewer.core.errors import MotionFormatError, MotionViewerError
from motionviewer.core.io.atomic import atomic_path, atomic_write_text
from motionviewer.core.io.files import check_regular_file, load_json_file
from motionviewer.core.io.axes import DEFAULT_FORWARD, DEFAULT_UNIT, DEFAULT_UP, from_file_frame, to_file_frame
from motionviewer.core.motion import Motion

__all__ = ["write_npz", "write_csv", "read_npz", "read_csv", "format_csv", "read_sidecar", "check_motion_arrays",
           "MAX_FRAMES", "MAX_JOINTS"]

log = logging.getLogger(__name__)

#: readers refuse more frames than this (about 2.3 hours at 120 fps) ...
MAX_FRAMES = 1_000_000
#: ... or more joints (a full-body capture with fingers has about 70)
MAX_JOINTS = 1_000
#: and more values in one array than this (about 800 MB as float64)
MAX_VALUES = 100_000_000
#: a sidecar larger than this is not read
MAX_SIDECAR_BYTES = 10_000_000
#: and a CSV larger than this
MAX_CSV_BYTES = 2_000_000_000
_FRAME_KEYS = {"unit": DEFAULT_UNIT, "up": DEFAULT_UP, "forward": DEFAULT_FORWARD}
#: an npz holds at most this many entries (motionviewer writes about ten)
_MAX_ENTRIES = 64
#: the arrays read beside positions, and their size cap in bytes (1,000 names of 256 characters)
_SMALL_KEYS = {"fps", "joint_names", "parents", "end_sites", *_FRAME_KEYS}
_SMALL_BYTES = 2**20
# what zipfile, zlib, bz2, lzma and numpy's npy reader raise on a broken or hostile file (an LZMA
# entry's corrupt data raised LZMAError; NotImplementedError, an unknown compression, is a
# RuntimeError; MemoryError: a header numpy allocates from)
_NPZ_ERRORS = (zipfile.BadZipFile, zlib.error, lzma.LZMAError, EOFError, OSError, ValueError, KeyError,
               RuntimeError, MemoryError)


def write_npz(motion: Motion, path: str | os.PathLike[str], *, unit: str = DEFAULT_UNIT, up: str = DEFAULT_UP,
              forward: str = DEFAULT_FORWARD, **extra: npt.ArrayLike) -> None:
    """Write ``motion`` as npz (atomically).

    Parameters
    ----------
    motion : Motion
    path : str or os.PathLike
    unit, up, forward : str
        The file's unit and axes (see :mod:`motionviewer.core.io.axes`), recorded in the file.
    **extra : ndarray
        Stored beside the standard arrays.
    """
    pos = to_file_frame(motion.positions, unit, up, forward)
    with atomic_path(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(
                fh, positions=pos, fps=np.float64(motion.fps),
                joint_names=np.array(motion.joint_names), parents=np.array(motion.parents, dtype=np.int64),
                end_sites=np.array(list(motion.meta.get("end_sites", ())), dtype=str),
                unit=np.array(unit), up=np.array(up), forward=np.array(forward),
                **extra)  # type: ignore[arg-type]  # mypy matches **extra against allow_pickle: bool


def check_motion_arrays(path: str | os.PathLike[str], positions: npt.NDArray[np.float64], fps: float,
                        names: Sequence[str], parents: Sequence[int]) -> None:
    """Raise :class:`MotionFormatError` naming ``path`` unless the arrays make a sane motion.

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_joints, 3), real
    fps : float
    names : sequence of str, length n_joints, unique
    parents : sequence of int, length n_joints
    """
    if positions.dtype.kind not in "fiu":
        raise MotionFormatError(f"positions have dtype {positions.dtype}", path, None, "real numbers")
    if positions.ndim != 3 or positions.shape[2] != 3:
        raise MotionFormatError(f"positions have shape {positions.shape}", path, None, "(frames, joints, 3)")
    n_frames, n_joints = positions.shape[:2]
    if n_frames < 1 or n_joints < 1:
        raise MotionFormatError(f"{n_frames} frames of {n_joints} joints", path, None, "at least one of each")
    if n_frames > MAX_FRAMES or n_joints > MAX_JOINTS:
        raise MotionFormatError(f"{n_frames} frames of {n_joints} joints is beyond the limits", path, None,
                                f"at most {MAX_FRAMES} frames and {MAX_JOINTS} joints")
    if not np.all(np.isfinite(positions)):
        bad = np.argwhere(~np.isfinite(positions))[0]
        raise MotionFormatError(f"position of joint {int(bad[1])} at frame {int(bad[0])} is not finite", path)
    if not (np.isfinite(fps) and 0 < fps <= 10_000):
        raise MotionFormatError(f"fps is {fps}", path, None, "a rate in (0, 10000]")
    if len(names) != n_joints or len(parents) != n_joints:
        raise MotionFormatError(f"{len(names)} joint names and {len(parents)} parents for {n_joints} joints", path)
    if len(set(names)) != len(names):
        dup = next(n for n in names if list(names).count(n) > 1)
        raise MotionFormatError(f"joint name {dup!r} appears twice", path)
    for j, p in enumerate(parents):
        if not (-1 <= p < j) or (p == -1) != (j == 0):
            raise MotionFormatError(f"joint {names[j]!r} has parent {p}", path, None,
                                    "the root first (parent -1), every other joint after its parent")


def _array_headers(path) -> dict:
    """Shape and dtype of each array in an npz, read from the headers before any data is."""
    out = {}
    try:
        with zipfile.ZipFile(path) as zf:
            infos = zf.infolist()
            _check_entries(path, [i.filename.removesuffix(".npy") for i in infos])
            for info in infos:
                name = info.filename[:-4] if info.filename.endswith(".npy") else info.filename
                with zf.open(info) as f:
                    version = np.lib.format.read_magic(f)
                    reader = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
                    shape, _, dtype = reader(f)
                size = float(np.prod(shape, dtype=np.float64))
                # the arrays read besides positions are a handful of numbers and names
                if size > MAX_VALUES or (name in _SMALL_KEYS and size * dtype.itemsize > _SMALL_BYTES):
                    raise MotionFormatError(f"array {name!r} of shape {shape} is too large", path, None,
                                            f"at most {MAX_VALUES} values" if size > MAX_VALUES else
                                            f"at most {_SMALL_BYTES} bytes")
                out[name] = (shape, dtype)
    except MotionFormatError:
        raise
    except _NPZ_ERRORS as exc:
        raise MotionFormatError(f"not a readable npz: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", path) from None
    return out


def _check_entries(path, names) -> None:
    # every entry's header is checked, and np.load opens an entry by name: a positions.npy given
    # twice (a small one, 70 others, then a bomb) got past the checks (3 MB read as 720 MB)
    if len(names) > _MAX_ENTRIES:
        raise MotionFormatError(f"holds {len(names)} entries", path, None, f"at most {_MAX_ENTRIES} arrays")
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise MotionFormatError(f"holds two entries named {dup[:40]!r}", path, None, "each array once")


def _scalar_str(data, key, path, default):
    if key not in data:
        return default
    a = data[key]
    if a.dtype.kind != "U" or a.shape != ():
        raise MotionFormatError(f"{key!r} must be a string, got dtype {a.dtype} shape {a.shape}", path)
    return str(a)


def read_npz(path: str | os.PathLike[str], name: str | None = None) -> Motion:
    """Read an npz written by :func:`write_npz` (joint positions in metres, Y up).

    Parameters
    ----------
    path : str or os.PathLike
    name : str, optional
        Display name (the file stem by default).

    Returns
    -------
    Motion
        ``meta`` has ``format``, ``unit``, ``up``, ``forward`` and ``sidecar`` (the ``.json``
        beside the file, or ``None``).

    Raises
    ------
    MotionFormatError
        Naming the file, for anything but a well-formed motion.
    """
    path = os.fspath(path)
    check_regular_file(path, "npz")  # a FIFO would block zipfile's open, /dev/zero stream forever
    headers = _array_headers(path)
    missing = [k for k in ("positions", "fps", "joint_names", "parents") if k not in headers]
    if missing:
        raise MotionFormatError(f"not a motionviewer npz: no {', '.join(missing)} array", path, None,
                                "positions, fps, joint_names and parents")
    shape = headers["positions"][0]
    if len(shape) == 3 and (shape[0] > MAX_FRAMES or shape[1] > MAX_JOINTS):  # before decompressing it
        raise MotionFormatError(f"{shape[0]} frames of {shape[1]} joints is beyond the limits", path, None,
                                f"at most {MAX_FRAMES} frames and {MAX_JOINTS} joints")
    try:
        with np.load(path, allow_pickle=False) as data:
            pos, fps, names, parents = (data[k] for k in ("positions", "fps", "joint_names", "parents"))
            frame = {k: _scalar_str(data, k, path, d) for k, d in _FRAME_KEYS.items()}
            ends = data["end_sites"] if "end_sites" in headers else np.array([], dtype=str)
    except MotionFormatError:
        raise
    except _NPZ_ERRORS as exc:
        raise MotionFormatError(f"not a readable npz: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", path) from None
    if fps.dtype.kind not in "fiu" or fps.size != 1:
        raise MotionFormatError(f"fps has dtype {fps.dtype} and shape {fps.shape}", path, None, "one number")
    if names.dtype.kind not in "US" or names.ndim != 1:
        raise MotionFormatError(f"joint_names has dtype {names.dtype} and shape {names.shape}", path, None, "a list of strings")
    if parents.dtype.kind not in "iu" or parents.ndim != 1:
        raise MotionFormatError(f"parents has dtype {parents.dtype} and shape {parents.shape}", path, None, "a list of integers")
    names = tuple(n.decode("utf-8", "replace") if isinstance(n, bytes) else str(n) for n in names.tolist())
    fps = float(fps.reshape(()))
    check_motion_arrays(path, pos, fps, names, [int(p) for p in parents])
    if ends.dtype.kind not in "U" or ends.ndim != 1 or not set(ends.tolist()) <= set(names):
        raise MotionFormatError("end_sites must list joints of the file", path)
    return _make_motion(path, pos, fps, names, parents, name, "npz", frame, tuple(ends.tolist()))


def _make_motion(path, pos, fps, names, parents, name, fmt, frame, end_sites=()) -> Motion:
    try:
        pos = from_file_frame(pos.astype(np.float64), frame["unit"], frame["up"], frame["forward"])
    except MotionViewerError as exc:
        raise MotionFormatError(f"bad unit or axes: {exc}", path) from None
    meta = {"format": fmt, **frame, "end_sites": tuple(end_sites), "sidecar": read_sidecar(path)}
    stem = os.path.splitext(os.path.basename(path))[0]
    try:
        return Motion(pos, fps, tuple(names), tuple(int(p) for p in parents), name or stem, path, meta)
    except MotionViewerError as exc:
        raise MotionFormatError(str(exc), path) from None


def read_sidecar(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The JSON sidecar ``<path>.json`` as a dict, or ``None`` when there is none (or it is not a
    readable JSON object: the motion file stands on its own, so that is logged, not raised)."""
    side = os.fspath(path) + ".json"
    try:
        if not os.path.isfile(side) or os.path.getsize(side) > MAX_SIDECAR_BYTES:
            return None
        # bounded nesting and finite numbers: a 100,000-deep sidecar raised RecursionError
        data = load_json_file(side, "sidecar (JSON)", MAX_SIDECAR_BYTES)
    except (OSError, MotionFormatError) as exc:
        log.warning("%s: sidecar not read: %s", side, exc)
        return None
    return data if isinstance(data, dict) else None


def format_csv(motion: Motion, *, unit: str = DEFAULT_UNIT, up: str = DEFAULT_UP,
               forward: str = DEFAULT_FORWARD) -> str:
    """CSV text of ``motion``'s joint positions in ``unit`` and axes ``up``/``forward``."""
    bad = [n for n in motion.joint_names if re.search(r"[,\s]", n)]
    if bad:
        raise MotionFormatError(f"joint name {bad[0]!r} has a comma or a space, which CSV columns cannot hold")
    buf = io.StringIO()
    parents = ",".join(str(p) for p in motion.parents)
    ends = ",".join(motion.meta.get("end_sites", ()))
    buf.write(f"# fps={motion.fps:.17g} joints={motion.n_joints} units={unit} up={up} forward={forward} "
              f"parents={parents}" + (f" end_sites={ends}" if ends else "") + "\n")
    cols = ["frame", "time"] + [f"{n}_{a}" for n in motion.joint_names for a in "xyz"]
    buf.write(",".join(cols) + "\n")
    t = np.arange(motion.n_frames) / motion.fps
    pos = to_file_frame(motion.positions, unit, up, forward)
    table = np.column_stack([np.arange(motion.n_frames), t, pos.reshape(motion.n_frames, -1)])
    np.savetxt(buf, table, delimiter=",", fmt=["%d", "%.6f"] + ["%.6f"] * (3 * motion.n_joints))
    return buf.getvalue()


def write_csv(motion: Motion, path: str | os.PathLike[str], *, unit: str = DEFAULT_UNIT, up: str = DEFAULT_UP,
              forward: str = DEFAULT_FORWARD) -> None:
    """Write ``motion`` as CSV (atomically); see :func:`format_csv`."""
    atomic_write_text(path, format_csv(motion, unit=unit, up=up, forward=forward))


def _csv_comment(path, line: str) -> dict:
    if not line.startswith("# fps="):
        raise MotionFormatError("not a motionviewer CSV", path, 1, "a '# fps=... joints=...' first line")
    fields = dict(kv.split("=", 1) for kv in line[1:].split() if "=" in kv)
    try:
        fps = float(fields["fps"])
        n_joints = int(fields["joints"])
    except (KeyError, ValueError):
        raise MotionFormatError(f"bad first line {line[:80]!r}", path, 1, "'# fps=<number> joints=<integer>'") from None
    out = {"fps": fps, "n_joints": n_joints, "unit": fields.get("units", DEFAULT_UNIT),
           "up": fields.get("up", DEFAULT_UP), "forward": fields.get("forward", DEFAULT_FORWARD)}
    out["end_sites"] = tuple(e for e in fields.get("end_sites", "").split(",") if e)
    if "parents" in fields:
        try:
            out["parents"] = [int(p) for p in fields["parents"].split(",")]
        except ValueError:
            raise MotionFormatError("bad parents list", path, 1, "comma-separated integers") from None
    return out


def _csv_names(path, header: str, n_joints: int) -> list:
    cols = header.strip().split(",")
    if cols[:2] != ["frame", "time"] or (len(cols) - 2) != 3 * n_joints:
        raise MotionFormatError(f"header has {len(cols)} columns", path, 2,
                                f"frame, time and 3 columns for each of the {n_joints} joints")
    names = []
    for j in range(n_joints):
        trio = cols[2 + 3 * j: 5 + 3 * j]
        stem = trio[0][:-2]
        if [c[-2:] for c in trio] != ["_x", "_y", "_z"] or any(c[:-2] != stem for c in trio) or not stem:
            raise MotionFormatError(f"columns {', '.join(trio)}", path, 2, f"<joint>_x, <joint>_y, <joint>_z")
        names.append(stem)
    return names


def read_csv(path: str | os.PathLike[str], name: str | None = None) -> Motion:
    """Read a CSV written by :func:`write_csv` (joint positions in metres, Y up).

    A file from before the ``parents=`` field was written is accepted when its joints are the
    canonical ones (their tree is known).

    Raises
    ------
    MotionFormatError
        Naming the file and line, for anything but a well-formed table.
    """
    from motionviewer.core.skeleton import CANONICAL_JOINTS, CANONICAL_PARENTS

    path = os.fspath(path)
    check_regular_file(path, "CSV")
    try:
        if os.path.getsize(path) > MAX_CSV_BYTES:
            raise MotionFormatError("file is too large", path, None, f"at most {MAX_CSV_BYTES} bytes")
        with open(path, "rb") as fh:  # the first line's start, before a 2 GB file is read whole
            if not fh.read(6) == b"# fps=":
                raise MotionFormatError("not a motionviewer CSV", path, 1, "a '# fps=... joints=...' first line")
        with open(path, encoding="utf-8", newline="") as fh:
            text = fh.read()
    except UnicodeDecodeError as exc:
        raise MotionFormatError(f"not UTF-8 text (offset {exc.start})", path) from None
    except OSError as exc:
        raise MotionFormatError(f"cannot read: {exc.strerror or exc}", path) from None
    lines = text.splitlines()
    if len(lines) < 2:
        raise MotionFormatError("no header", path, len(lines) + 1, "a comment line, a header and rows")
    head = _csv_comment(path, lines[0])
    names = _csv_names(path, lines[1], head["n_joints"])
    parents = head.get("parents")
    if parents is None:
        if not set(names) <= set(CANONICAL_JOINTS):
            raise MotionFormatError("no parents= field and the joints are not the canonical ones", path, 1,
                                    "parents=<comma-separated indices>")
        parents = [-1 if CANONICAL_PARENTS[CANONICAL_JOINTS.index(n)] < 0
                   else names.index(CANONICAL_JOINTS[CANONICAL_PARENTS[CANONICAL_JOINTS.index(n)]]) for n in names]
    rows = [ln for ln in lines[2:] if ln.strip()]
    width = 2 + 3 * head["n_joints"]
    if not rows or len(rows) > MAX_FRAMES:
        raise MotionFormatError(f"{len(rows)} frames", path, 3, f"1 to {MAX_FRAMES} rows")
    values = np.empty((len(rows), width))
    for i, ln in enumerate(rows):
        cells = ln.split(",")
        if len(cells) != width:
            raise MotionFormatError(f"row has {len(cells)} values", path, i + 3, f"{width}")
        try:
            values[i] = [float(c) for c in cells]
        except ValueError:
            raise MotionFormatError(f"not a number in {ln[:60]!r}", path, i + 3) from None
    pos = values[:, 2:].reshape(len(rows), head["n_joints"], 3)
    check_motion_arrays(path, pos, head["fps"], names, parents)
    frame = {k: head[k] for k in _FRAME_KEYS}
    if not set(head["end_sites"]) <= set(names):
        raise MotionFormatError("end_sites must list joints of the file", path, 1)
    return _make_motion(path, pos, head["fps"], names, parents, name, "csv", frame, head["end_sites"])
