"""A style search engine: clips prepared once into a Parquet library, searched exactly with lower bounds.

``motionviewer index CLIPS --out LIB`` and ``motionviewer similar QUERY --index LIB`` are thin
layers over this module (the format is documented in ``docs/scale.md``):

- :func:`prepare_row` reads one clip and keeps what every later search needs from it: its
  canonical joints, their unit bone directions resampled to 30 fps, its root height, its own bone
  lengths, and the summary statistics the first lower bound needs. A bad clip is a row with its
  error, never an exception;
- :func:`build_index` runs it over a collection on one process, joblib or Dask
  (:func:`motionviewer.batch.execute`), writes finished chunks to a journal folder at once
  (resumable) and merges them into the library; a re-run prepares only new or changed clips (by
  size and modification time) and drops the files that vanished;
- :func:`search` ranks the library by :func:`motionviewer.batch.style_distance` to a query with
  the same distances (to the last bits of a float64) and, with ``top``, lower bounds that keep
  most candidates from the full DTW (and from being read at all);
- :func:`all_pairs` is the distance table of every ordered pair, for a style map
  (:func:`classical_mds`, :func:`plot_map`).

The library is a folder of two Parquet files: ``clips.parquet`` (one row per clip: source,
stamps, joints, lengths, statistics) and ``bones.parquet`` (the same rows' frames, one row group
per clip, so that a query reads only the clips its bounds do not rule out: 91 clips of 10,000 read
in ~25 ms, where the whole 2 GB file takes seconds).

Why bone directions and not the pose signal itself: ``similar`` retargets every candidate to the
*query's* bone lengths, so the signal it compares depends on the query. Retargeting keeps each
bone's per-frame direction and gives it the query's length, and resampling (a Gaussian low-pass
and a cubic spline) is linear, so the resampled positions are ``sum of L_b * R(u_b)`` over the
bones from the root: storing ``R(u_b)`` (the resampled unit directions) lets a query rebuild every
candidate's signal for its own lengths with a few multiply-adds per frame and joint, and the
heading (which depends on the hip lengths) from those positions exactly as
:func:`~motionviewer.core.preprocess.split_root` takes it. ``tests/test_index.py`` checks the
result against :func:`~motionviewer.batch.pose_signal` to 1e-12.

The lower bounds, for the DTW ``similar`` runs (squared Euclidean cost, steps (1, 0), (0, 1),
(1, 1) with unit weights, both ends fixed, optional Sakoe-Chiba window). Every row of the cost
matrix holds at least one cell of the path, and the path holds cells (0, 0) and (n-1, m-1), so

    cost >= d(q_0, c_0) + d(q_{n-1}, c_{m-1}) + sum over rows 0 < i < n-1 of dist²(q_i, box(c))

where ``box(c)`` is the bounding box of all the candidate's frames (a window only removes cells,
so this holds with any window); the same with rows and columns swapped. That is LB_Keogh's
envelope bound (the envelope is the whole clip: the default search has no window) with LB_Kim's
first and last cells in place of the first and last rows: the second, exact stage
(:func:`lower_bounds`), on the candidate's rebuilt signal. The first stage (:func:`coarse_bounds`)
needs no frame of the candidate: each joint's frame values are mapped to its height ``y`` and its
horizontal distance ``r`` from the root's vertical (a map that shrinks every distance, so DTW on
it is a lower bound, and that the heading does not change), and the box of ``(y, r)`` at the
query's lengths is bounded from the clip's own box and the range of each bone's direction
(heights are linear in the lengths; ``r`` moves by at most ``sum |dL_b| * max |horizontal u_b|``).
A candidate left by both is bounded last by a DTW of both signals projected on the query's 12
principal axes (any orthonormal projection shrinks every cell's cost; a quarter of the full DTW's
time), which is what separates a query's near copies, whose boxes are the query's own.
Candidates are taken in order of the bounds and the search stops when the next bound exceeds the
``top``-th best distance found (plus the 1e-4 mm of the rounding the ranking uses), so the hits
are the exhaustive search's, ties included.
"""

from __future__ import annotations

import datetime as _dt
import functools
import heapq
import json
import logging
import os
import re
import shutil
import time
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from motionviewer.core.errors import MotionViewerError
from motionviewer.sources import is_named

if TYPE_CHECKING:  # for annotations only (pyarrow is imported where used: about 0.3 s of start-up)
    import pyarrow as pa

__all__ = ["FORMAT", "VERSION", "FPS", "STATS", "HEADING", "Library", "prepare_row", "prepare_rows", "build_index",
           "read_library", "signals", "coarse_bounds", "lower_bounds", "search", "all_pairs", "all_pairs_chunk",
           "distance_matrix", "classical_mds", "plot_map", "clip_label"]

log = logging.getLogger(__name__)

#: the ``format`` key of the files' metadata, and its version (bumped on any layout change)
FORMAT = "motionviewer-style-index"
VERSION = 1
#: the working rate ``similar`` compares clips at
FPS = 30.0
#: a bound must exceed the ``top``-th best distance by this much (mm) before its clip is skipped:
#: the ranking uses distances rounded to 4 decimals, and the bounds' own rounding is ~1e-12 mm
MARGIN_MM = 1e-4
#: candidates read, rebuilt and bounded at once in the exact stage
BLOCK = 32
#: principal axes of the query for the last bound, a DTW of the projected signals: at 12 the
#: kernel costs about 6 ns a cell against 23 for the 54-60 coordinates, and on the shared walks the
#: projected cost is 87-96% of the full one for a query's near copies (4 axes: 48-93%)
PROJECTED_DIMS = 12

#: per-joint statistics in clips.parquet (one value per joint, in the row's joint order), at the
#: clip's own bone lengths and heading: the range over frames of the joint's signal coordinates
#: (``x``, ``y``, ``z``: root-relative, heading-free), their first and last values and the largest
#: horizontal distance from the root ``r_max``; of the joint's bone direction (unit, resampled,
#: turned by the same heading; 0 for the root, which has no bone) the range of each component
#: (``w*``), its first and last values and the largest horizontal norm ``uh_max``
STATS = tuple(f"{c}_{k}" for c in "xyz" for k in ("min", "max", "first", "last")) + ("r_max",) + \
    tuple(f"w{c}_{k}" for c in "xyz" for k in ("min", "max", "first", "last")) + ("uh_max",)
#: per-clip numbers of the heading's sensitivity to the hip lengths (see :func:`coarse_bounds`):
#: the clip's own ratio of its left to right hip bone, ``kappa = max over frames of |u_lhip,xz| /
#: |hip_ratio u_lhip,xz - u_rhip,xz|`` and the largest step of its unwrapped raw heading (radians)
HEADING = ("hip_ratio", "kappa", "max_step")

_SCALARS = ("path", "label", "status", "error", "size", "mtime_ns", "source_fps", "n_frames", *HEADING, "indexed_at")


def _clips_schema() -> pa.Schema:
    import pyarrow as pa

    return pa.schema([
        ("path", pa.string()), ("label", pa.string()), ("status", pa.string()), ("error", pa.string()),
        ("size", pa.int64()), ("mtime_ns", pa.int64()), ("source_fps", pa.float64()), ("n_frames", pa.int32()),
        ("joints", pa.list_(pa.string())), ("parents", pa.list_(pa.int32())), ("lengths", pa.list_(pa.float64())),
        *[(s, pa.list_(pa.float64())) for s in STATS], *[(s, pa.float64()) for s in HEADING],
        ("indexed_at", pa.timestamp("ms", tz="UTC"))])


def _bones_schema() -> pa.Schema:
    import pyarrow as pa

    return pa.schema([("path", pa.string()), ("bones", pa.large_list(pa.float64()))])


def _import_pyarrow():
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise MotionViewerError("the style index is made of Parquet files and needs pyarrow: "
                                "pip install 'motionviewer[parquet]'") from None


# -- one clip ----------------------------------------------------------------------------------
def clip_label(spec: str) -> str:
    """A style label from a clip's name: the last word of its stem that is not a number
    (``dataset-1_walk_angry_001.bvh`` -> ``angry``, ``demo:proud`` -> ``proud``), else its folder
    (``cmu-142/142_02.bvh`` -> ``cmu-142``)."""
    spec = spec.split("#")[0]  # a benchmark's jittered copy "clip.bvh#copy7" is labelled as its clip
    if is_named(spec):
        folder, _, stem = spec.partition(":")
    else:
        stem, folder = os.path.splitext(os.path.basename(spec))[0], os.path.basename(os.path.dirname(spec))
    words = [w for w in re.split(r"[_\s]+", stem) if re.search(r"[A-Za-z]", w)]
    return words[-1] if len(words) > 1 or (words and is_named(spec)) else folder or stem


def _stamp(spec: str) -> tuple[int | None, int | None]:
    try:
        st = os.stat(spec)
    except OSError:
        return None, None
    return int(st.st_size), int(st.st_mtime_ns)


def _joint_major(V: npt.NDArray[np.float64]) -> np.ndarray:
    """(F, J, 3) -> (J, 3, F) contiguous: the per-joint loops below then run on contiguous rows."""
    return np.ascontiguousarray(V.transpose(1, 2, 0))


def _root_relative(W: npt.NDArray[np.float64], parents: Sequence[int], L: npt.NDArray[np.float64]) -> np.ndarray:
    """Positions (J, 3, F) relative to the root's ground point from joint-major bone directions ``W``
    (the root's row holds its height) and lengths ``L`` (J,): retarget's placement, parents first."""
    pos = np.empty_like(W)
    for j, pj in enumerate(parents):
        if pj < 0:
            pos[j] = 0.0
            pos[j, 1] = W[j, 1]
        else:
            np.multiply(W[j], L[j], out=pos[j])
            pos[j] += pos[pj]
    return pos


def _stats(V: npt.NDArray[np.float64], names: Sequence[str], parents: Sequence[int],
           L: npt.NDArray[np.float64]) -> dict[str, Any]:
    """The :data:`STATS` (lists) and :data:`HEADING` numbers of a clip's bone directions ``V``
    (F, J, 3) at its own lengths ``L`` (J,)."""
    W = _joint_major(V)
    pos = _root_relative(W, parents, L)
    bone = np.array([p >= 0 for p in parents])[:, None]
    W = np.where(bone[:, :, None], W, 0.0)
    out: dict[str, Any] = {"hip_ratio": 1.0, "kappa": np.inf, "max_step": np.pi}
    if "l_hip" in names and "r_hip" in names:
        li, ri = names.index("l_hip"), names.index("r_hip")
        h, = _headings([pos[[li, ri]]])
        raw, = _headings([pos[[li, ri]]], 0.0)
        lam = L[li] / L[ri] if L[ri] > 0 else np.inf
        left = lam * W[li][[0, 2]] - W[ri][[0, 2]]
        den = np.hypot(left[0], left[1])
        ratio = np.divide(np.hypot(W[li, 0], W[li, 2]), den, out=np.full(den.shape, np.inf), where=den > 0)
        out.update(hip_ratio=float(lam), kappa=float(ratio.max()),
                   max_step=float(np.abs(np.diff(raw)).max()) if len(raw) > 1 else 0.0)
        c, s = np.cos(h), -np.sin(h)
        for A in (pos, W):  # both turned by the clip's heading, as split_root turns the positions
            x = A[:, 0].copy()
            A[:, 0] = c * x + s * A[:, 2]
            A[:, 2] = c * A[:, 2] - s * x
    for k, c in enumerate("xyz"):
        for pre, A in (("", pos), ("w", W)):
            a = A[:, k]
            out.update({f"{pre}{c}_min": a.min(1), f"{pre}{c}_max": a.max(1), f"{pre}{c}_first": a[:, 0],
                        f"{pre}{c}_last": a[:, -1]})
    out["r_max"] = np.hypot(pos[:, 0], pos[:, 2]).max(1)
    out["uh_max"] = np.hypot(W[:, 0], W[:, 2]).max(1)
    return {k: ([float(x) for x in v] if k in STATS else v) for k, v in out.items()}


def prepare_row(spec: str, user_mapping: dict[str, str] | None = None) -> dict[str, Any]:
    """One library row for clip ``spec``; never raises.

    The clip is read and mapped to the canonical joints as ``similar`` does
    (:func:`~motionviewer.core.pipeline.canonical_clip`); each joint's bone (from its parent) is
    made a unit vector per frame, the root keeps only its height, and the whole is resampled to
    :data:`FPS` by :func:`~motionviewer.core.preprocess.resample` (the same filter and spline).

    Returns
    -------
    dict
        The columns of the library (see ``docs/scale.md``): ``bones`` is an ndarray of shape
        ``(n_frames, n_joints, 3)`` (flattened when written); ``status`` is ``"ok"`` or
        ``"error"`` with ``error`` the message.
    """
    from motionviewer.core.pipeline import canonical_clip
    from motionviewer.core.preprocess import reference_lengths, resample
    from motionviewer.sources import open_motion

    size, mtime = _stamp(spec)
    row: dict[str, Any] = {"path": spec, "label": clip_label(spec), "status": "ok", "error": None, "size": size,
                           "mtime_ns": mtime, "indexed_at": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0)}
    try:
        m = canonical_clip(open_motion(spec), user_mapping)
        P = m.positions
        par = np.asarray(m.parents)
        root = par < 0
        B = P - P[:, np.where(root, 0, par)]
        n = np.sqrt(np.einsum("fjc,fjc->fj", B, B))
        # a bone without length in a frame has no direction and keeps zero length, as retarget does
        U = np.divide(B, n[..., None], out=np.zeros_like(B), where=n[..., None] > 1e-12)
        U[:, root] = 0.0
        U[:, root, 1] = P[:, root, 1]
        V = resample(m.with_positions(U), FPS).positions
        if not np.all(np.isfinite(V)):
            raise MotionViewerError(f"{spec}: the clip holds NaN or infinite positions")
        L = reference_lengths(m)
        row.update(source_fps=float(m.fps), n_frames=int(V.shape[0]), joints=list(m.joint_names),
                   parents=[int(p) for p in m.parents], lengths=[float(x) for x in L],
                   bones=np.ascontiguousarray(V, dtype=np.float64), **_stats(V, m.joint_names, m.parents, L))
    except Exception as exc:  # noqa: BLE001 - one bad clip is a row with its error, never a stopped index
        from motionviewer.batch import _error_text

        log.debug("index %s failed", spec, exc_info=True)
        row.update(status="error", error=_error_text(exc))
    return row


def prepare_rows(chunk: Sequence[str], user_mapping: dict[str, str] | None = None) -> list[dict[str, Any]]:
    """:func:`prepare_row` over a chunk of clip specs (the unit of work sent to a worker)."""
    return [prepare_row(s, user_mapping) for s in chunk]


# -- the library files -------------------------------------------------------------------------
@dataclass
class Library:
    """An index read back: every clip's row, and its frames read on demand.

    Attributes
    ----------
    path : str
        The library folder.
    rows : list of dict
        Per clip, the scalar columns and ``joints`` (tuple), ``parents`` (tuple), ``lengths``
        (ndarray), in the files' order (sorted by path).
    stats : dict of str -> ndarray
        Each of :data:`STATS` as one flat array over the clips, and ``offsets`` (n_clips + 1,)
        where each clip's joint values start.
    meta : dict
        The files' ``motionviewer`` metadata (format, version, fps, mapping, build).
    """

    path: str
    rows: list[dict[str, Any]]
    stats: dict[str, np.ndarray]
    meta: dict[str, Any]
    _bones: dict[int, npt.NDArray[np.float64]] = field(default_factory=dict, repr=False)
    _file: Any = field(default=None, repr=False)

    def ok(self) -> list[int]:
        """Positions of the clips that were read."""
        return [i for i, r in enumerate(self.rows) if r["status"] == "ok"]

    def bones(self, idx: Sequence[int], keep: bool = True) -> list[npt.NDArray[np.float64]]:
        """The bone directions of clips ``idx`` (each (n_frames, n_joints, 3)): one row group each,
        read once and kept (``keep=False``: not kept, for one pass over a whole library)."""
        if not keep:
            need = sorted({int(i) for i in idx if i not in self._bones})
            got = dict(zip(need, self._read(need)))
            return [self._bones[int(i)] if int(i) in self._bones else got[int(i)] for i in idx]
        need = sorted({int(i) for i in idx if i not in self._bones})
        self._bones.update(zip(need, self._read(need)))
        return [self._bones[int(i)] for i in idx]

    def _read(self, need: Sequence[int]) -> list[npt.NDArray[np.float64]]:
        out = []
        if need:
            if self._file is None:
                import pyarrow.parquet as pq

                self._file = pq.ParquetFile(os.path.join(self.path, "bones.parquet"), memory_map=True)
            col = self._file.read_row_groups(list(need), columns=["bones"]).column("bones").combine_chunks()
            flat = col.values.to_numpy(zero_copy_only=False)
            off = col.offsets.to_numpy()
            for k, i in enumerate(need):
                r = self.rows[i]
                out.append(flat[off[k]:off[k + 1]].reshape(r["n_frames"], len(r["joints"]), 3))
        return out

    def stat(self, name: str, idx: Sequence[int], n_joints: int) -> npt.NDArray[np.float64]:
        """Statistic ``name`` of clips ``idx`` (all of ``n_joints`` joints), shape (len(idx), n_joints)."""
        start = self.stats["offsets"][np.asarray(idx, dtype=np.int64)]
        return self.stats[name][start[:, None] + np.arange(n_joints)[None, :]]


def _meta(user_mapping, build: str) -> dict[str, Any]:
    from motionviewer import __version__

    return {"format": FORMAT, "version": VERSION, "fps": FPS, "build": build,
            "mapping": dict(sorted(user_mapping.items())) if user_mapping else None, "motionviewer": __version__}


def _clips_table(rows: Sequence[Mapping[str, Any]], meta: Mapping[str, Any] | None) -> pa.Table:
    import pyarrow as pa

    schema = _clips_schema()
    arrays = []
    for f in schema:
        values = [r.get(f.name) for r in rows]
        if f.name in ("joints", "parents", "lengths") or f.name in STATS:
            values = [None if v is None else list(v) for v in values]
        arrays.append(pa.array(values, type=f.type))
    table = pa.Table.from_arrays(arrays, schema=schema)
    return table.replace_schema_metadata({"motionviewer": json.dumps(meta)}) if meta is not None else table


def _bones_table(rows: Sequence[Mapping[str, Any]]) -> pa.Table:
    import pyarrow as pa

    vals = [None if r.get("bones") is None else np.asarray(r["bones"], dtype=np.float64).reshape(-1) for r in rows]
    sizes = [0 if v is None else len(v) for v in vals]
    # one flat buffer and offsets: 10,000 arrays converted value by value would take seconds
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    flat = np.concatenate([v for v in vals if v is not None]) if any(sizes) else np.empty(0)
    bones = pa.LargeListArray.from_arrays(pa.array(offsets), pa.array(flat, pa.float64()),
                                          mask=pa.array([v is None for v in vals]))
    return pa.Table.from_arrays([pa.array([r["path"] for r in rows], pa.string()), bones], schema=_bones_schema())


def _flat_lists(col: pa.ChunkedArray, dtype: Any) -> tuple[np.ndarray, np.ndarray]:
    """A list column as its values and offsets (null lists as empty)."""
    import pyarrow as pa

    arr = col.combine_chunks()
    if arr.null_count:
        arr = arr.fill_null(pa.scalar([], type=arr.type))
    return arr.values.to_numpy(zero_copy_only=False).astype(dtype, copy=False), arr.offsets.to_numpy()


def _read_clips(path: str) -> tuple[list[dict[str, Any]], dict[str, np.ndarray], dict[str, Any]]:
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except Exception as exc:  # noqa: BLE001 - any reader error is one message about this file
        raise MotionViewerError(f"{path}: cannot read the index ({type(exc).__name__}: {exc})") from None
    meta = _check_meta(path, table.schema.metadata)
    rows = table.select(list(_SCALARS)).to_pylist()
    joined = pc.binary_join(table.column("joints"), ",").to_pylist()  # one string a clip, split once per layout
    layouts: dict[str | None, tuple[str, ...]] = {}
    par, poff = _flat_lists(table.column("parents"), np.int64)
    lens, loff = _flat_lists(table.column("lengths"), np.float64)
    trees: dict[bytes, tuple[int, ...]] = {}
    for i, (r, j) in enumerate(zip(rows, joined)):
        r["joints"] = layouts.setdefault(j, tuple(j.split(",")) if j else ())
        p = par[poff[i]:poff[i + 1]]
        r["parents"] = trees.setdefault(p.tobytes(), tuple(int(x) for x in p))
        r["lengths"] = lens[loff[i]:loff[i + 1]]
    stats = {s: _flat_lists(table.column(s), np.float64)[0] for s in STATS}
    stats["offsets"] = _flat_lists(table.column(STATS[0]), np.float64)[1]
    # the lengths by the same offsets as the statistics (one value per joint, 0-padded error rows)
    if np.array_equal(loff, stats["offsets"]):
        stats["lengths"] = lens
    else:
        stats["lengths"] = np.zeros(len(stats[STATS[0]]))
    for i in range(len(rows) if stats["lengths"] is not lens else 0):
        n = min(loff[i + 1] - loff[i], stats["offsets"][i + 1] - stats["offsets"][i])
        stats["lengths"][stats["offsets"][i]:stats["offsets"][i] + n] = lens[loff[i]:loff[i] + n]
    return rows, stats, meta


def read_library(path: str | os.PathLike[str]) -> Library:
    """The library folder ``path`` (written by :func:`build_index`); frames are read on demand.

    Raises
    ------
    MotionViewerError
        For a missing or unreadable library, or one that is not a style index of this version.
    """
    _import_pyarrow()
    path = os.fspath(path)
    clips = os.path.join(path, "clips.parquet")
    if not os.path.isfile(clips):
        raise MotionViewerError(f"{path}: no style index there (build one with `motionviewer index CLIPS --out {path}`)")
    rows, stats, meta = _read_clips(clips)
    import pyarrow.parquet as pq

    bones = os.path.join(path, "bones.parquet")
    try:
        bmeta = _check_meta(bones, pq.read_schema(bones).metadata)
        n_groups = pq.ParquetFile(bones).num_row_groups
    except MotionViewerError:
        raise
    except Exception as exc:  # noqa: BLE001 - a missing or unreadable frames file is one message
        raise MotionViewerError(f"{bones}: cannot read the index's frames ({type(exc).__name__}: {exc})") from None
    if bmeta.get("build") != meta.get("build") or n_groups != len(rows):
        raise MotionViewerError(f"{path}: clips.parquet and bones.parquet are of different builds "
                                "(an interrupted write?); run `motionviewer index` on it again")
    return Library(path, rows, stats, meta)


def _check_meta(path, raw) -> dict[str, Any]:
    try:
        meta = json.loads((raw or {})[b"motionviewer"])
    except (KeyError, ValueError, TypeError):
        raise MotionViewerError(f"{path}: a Parquet file, but not part of a motionviewer style index") from None
    if meta.get("format") != FORMAT or meta.get("version") != VERSION:
        raise MotionViewerError(f"{path}: an index of format {meta.get('format')} version {meta.get('version')}; "
                                f"this motionviewer reads {FORMAT} version {VERSION} (build it again)")
    return meta


@functools.lru_cache(maxsize=2)
def _library_cached(path, stamp):  # stamp (size, mtime) invalidates a rebuilt library; one read per worker
    return read_library(path)


def _write_library(path: str, rows: Sequence[Mapping[str, Any]], meta: Mapping[str, Any]) -> None:
    """Both files, each atomically, the frames first (a reader checks that their builds agree)."""
    import pyarrow.parquet as pq

    from motionviewer.core.io.atomic import atomic_path

    os.makedirs(path, exist_ok=True)
    with atomic_path(os.path.join(path, "bones.parquet")) as tmp:
        schema = _bones_schema().with_metadata({"motionviewer": json.dumps(meta)})
        # one row group per clip, uncompressed (float64 directions barely compress; snappy only
        # slows the read): a query reads the few clips its bounds leave
        with pq.ParquetWriter(tmp, schema, compression="none", write_statistics=False) as w:
            for r in rows:
                if callable(r.get("bones")):
                    r = dict(r, bones=r["bones"]())
                w.write_table(_bones_table([r]).replace_schema_metadata(schema.metadata))
    with atomic_path(os.path.join(path, "clips.parquet")) as tmp:
        pq.write_table(_clips_table(rows, meta), tmp)


def _write_part(path: str, rows: Sequence[Mapping[str, Any]]) -> None:
    """A journal part: the rows of one finished chunk, frames and all, in one Parquet file."""
    import pyarrow.parquet as pq

    from motionviewer.core.io.atomic import atomic_path

    with atomic_path(path) as tmp:
        pq.write_table(_clips_table(rows, None).append_column("bones", _bones_table(rows).column("bones")), tmp)


# -- building ----------------------------------------------------------------------------------
def _part_rows(path: str) -> list[dict[str, Any]]:
    import pyarrow.parquet as pq

    table = pq.read_table(path)
    rows = table.drop_columns(["bones"]).to_pylist()
    flat, off = _flat_lists(table.column("bones"), np.float64)
    for i, r in enumerate(rows):
        r["bones"] = flat[off[i]:off[i + 1]].reshape(r["n_frames"], len(r["joints"]), 3) if r["status"] == "ok" else None
    return rows


def _journal_rows(parts: str) -> list[dict[str, Any]]:
    """Rows a crashed or interrupted run left in the journal folder (a file cut by a crash is skipped)."""
    rows: list[dict[str, Any]] = []
    if not os.path.isdir(parts):
        return rows
    for name in sorted(os.listdir(parts)):
        if name.endswith(".parquet"):
            try:
                rows += _part_rows(os.path.join(parts, name))
            except Exception:  # noqa: BLE001 - a part half-written when the run died
                log.warning("skipping the unreadable journal part %s", name)
    return rows


def _old_rows(out: str, meta: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """The existing library's rows with their frames (all of them: it is written again)."""
    if not os.path.exists(os.path.join(out, "clips.parquet")):
        if os.path.isdir(out) and set(os.listdir(out)) - {"parts"}:
            raise MotionViewerError(f"{out}: the folder exists and is not a style index; choose another --out")
        if os.path.exists(out) and not os.path.isdir(out):
            raise MotionViewerError(f"{out}: a file, not a library folder; choose another --out")
        return {}
    lib = read_library(out)
    if lib.meta.get("mapping") != meta["mapping"]:
        raise MotionViewerError(f"{out} was built with another joint mapping; choose another --out or remove it")
    ok = lib.ok()
    is_ok = set(ok)
    old: dict[str, dict[str, Any]] = {}
    for i, r in enumerate(lib.rows):
        row = dict(r, joints=list(r["joints"]), parents=list(r["parents"]), lengths=list(r["lengths"]))
        row.update({s: list(lib.stat(s, [i], len(r["joints"]))[0]) if i in is_ok else None for s in STATS})
        old[r["path"]] = row
    for i in ok:  # frames read only if the library is written again, one clip at a time
        old[lib.rows[i]["path"]]["bones"] = functools.partial(_one_bones, lib, i)
    return old


def _one_bones(lib: Library, i: int) -> npt.NDArray[np.float64]:
    return lib.bones([i], keep=False)[0]


def build_index(clips: Sequence[str], out: str | os.PathLike[str], *, user_mapping: dict[str, str] | None = None,
                jobs: int = 1, scheduler: str | None = None, progress: bool = True) -> dict[str, Any]:
    """Index ``clips`` into the library folder ``out``, incrementally and resumably.

    Parameters
    ----------
    clips : sequence of str
        Clip specs (:func:`motionviewer.batch.expand_clips`).
    out : str
        The library folder. An existing one keeps its rows whose file has the same size and
        modification time (and names, which have none); files it lists that no longer exist are
        dropped; rows of other clips that still exist are kept (a library may grow from several
        folders).
    user_mapping : dict, optional
        Joint-mapping overrides; an existing library must have been built with the same ones.
    jobs, scheduler
        See :func:`motionviewer.batch.execute`.
    progress : bool
        A tqdm bar on stderr.

    Returns
    -------
    dict
        ``n_clips`` (in the library now), ``added`` (prepared this run), ``kept``, ``resumed``
        (from an interrupted run's journal), ``dropped`` (the vanished files), ``errors`` (rows
        with an error now), ``seconds``, ``ms_per_clip`` (this run's), ``out``.
    """
    from tqdm import tqdm

    from motionviewer.batch import _error_text, chunked, execute

    _import_pyarrow()
    out = os.fspath(out)
    meta = _meta(user_mapping, uuid.uuid4().hex)
    old = _old_rows(out, meta)
    parts = os.path.join(out, "parts")
    journal = {r["path"]: r for r in _journal_rows(parts)}

    def fresh(r):
        return r is not None and (r["size"], r["mtime_ns"]) == _stamp(r["path"])

    dropped = sorted(p for p in old if not is_named(p) and not os.path.exists(p))
    keep = {p: r for p, r in old.items() if p not in dropped}
    resumed = {p: r for p, r in journal.items() if fresh(r)}
    todo = [c for c in dict.fromkeys(clips) if c not in resumed and not fresh(keep.get(c))]
    keep.update(resumed)
    t0 = time.perf_counter()
    os.makedirs(parts, exist_ok=True)
    try:
        with tqdm(total=len(todo), unit="clip", disable=not progress, dynamic_ncols=True) as bar:
            kw = {"user_mapping": user_mapping}
            for chunk, result in execute(prepare_rows, chunked(todo, max(jobs, 1)), jobs=jobs, scheduler=scheduler, **kw):
                if isinstance(result, BaseException):
                    result = [{"path": c, "label": clip_label(c), "status": "error",
                               "error": f"worker failed: {_error_text(result)}"} for c in (chunk or [])]
                if result:
                    # written at once: an interrupted or crashed run resumes from here
                    _write_part(os.path.join(parts, f"part-{uuid.uuid4().hex}.parquet"), result)
                for r in result:
                    keep[r["path"]] = r
                bar.update(len(result))
    finally:
        rows = [keep[p] for p in sorted(keep)]
        if todo or dropped or resumed or not old:  # nothing new: the library stays as it is, unwritten
            _write_library(out, rows, meta)
        shutil.rmtree(parts, ignore_errors=True)
    dt = time.perf_counter() - t0
    return {"n_clips": len(rows), "added": len(todo), "kept": len(rows) - len(todo) - len(resumed),
            "resumed": len(resumed), "dropped": dropped, "errors": sum(r["status"] != "ok" for r in rows),
            "seconds": round(dt, 3), "ms_per_clip": round(1e3 * dt / len(todo), 2) if todo else None, "out": out}


# -- signals and bounds --------------------------------------------------------------------------
@functools.lru_cache(maxsize=64)
def _pair_joints(q_joints: tuple[str, ...], c_joints: tuple[str, ...]) -> tuple[str, ...]:
    from motionviewer.core.skeleton import CANONICAL_JOINTS

    return tuple(n for n in CANONICAL_JOINTS if n in q_joints and n in c_joints)


def _layout(names: Sequence[str], parents: Sequence[int], keep: Sequence[str]) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """Positions of ``keep`` in a clip's joints and their parents among ``keep`` (as Motion.subset)."""
    where = {n: k for k, n in enumerate(names)}
    idx = tuple(where[n] for n in keep)
    pos_of = {k: t for t, k in enumerate(idx)}
    par = []
    for k in idx:
        if parents[k] >= 0 and parents[k] not in pos_of:
            raise MotionViewerError(f"cannot keep {names[k]!r} without its parent")
        par.append(-1 if parents[k] < 0 else pos_of[parents[k]])
    return idx, tuple(par)


def _headings(hips: Sequence[npt.NDArray[np.float64]], smooth_s: float = 1.0) -> list[np.ndarray]:
    """:func:`~motionviewer.core.preprocess.heading_of` of several clips at once, to the bit.

    Parameters
    ----------
    hips : sequence of ndarray, each shape (2, 3, F_c)
        Each clip's left and right hip, joint-major.

    Returns
    -------
    list of ndarray, each shape (F_c,)

    The low-pass is the same sums as :func:`motionviewer.core.lite.gaussian_filter1d` (mode
    ``nearest``), run once over the clips laid end to end, each padded with its own edge values:
    one pass of 2 r + 1 taps instead of one per clip (a clip of 200 frames cost 1.1 ms alone).
    """
    sigma = 0.5 * smooth_s * FPS
    radius = int(4.0 * sigma + 0.5)
    angs = []
    for h in hips:
        left = h[0] - h[1]
        angs.append(np.unwrap(np.arctan2(-left[2], left[0])))  # forward = left x up, as heading_of
    if radius == 0 or not angs:
        return angs
    t = np.arange(-radius, radius + 1)
    w = np.exp(-0.5 / (float(sigma) ** 2) * t ** 2)
    w /= w.sum()
    p = np.concatenate([np.pad(a, radius, mode="edge") for a in angs])
    n = len(p) - 2 * radius
    out = p[radius:radius + n] * w[radius]
    for k in range(1, radius + 1):
        out = out + (p[radius + k:radius + k + n] + p[radius - k:radius - k + n]) * w[radius + k]
    res, start = [], 0
    for a in angs:
        res.append(out[start:start + len(a)] if len(a) > 1 else a)
        start += len(a) + 2 * radius
    return res


def signals(bones: Sequence[npt.NDArray[np.float64]], joints: Sequence[Sequence[str]],
            parents: Sequence[Sequence[int]], keep: Sequence[str],
            lengths: Mapping[str, float]) -> list[npt.NDArray[np.float64]]:
    """The pose signals ``similar`` compares, rebuilt from library rows for one query's lengths.

    Parameters
    ----------
    bones : sequence of ndarray, each shape (F_c, J_c, 3)
        The rows' bone directions (resampled unit bone vectors; the root's height in its y).
    joints, parents : sequences, per clip
        The rows' ``joints`` and ``parents``.
    keep : sequence of str
        The joints of the pair, in canonical order (every clip must hold them, with their parents).
    lengths : mapping str -> float
        The query's bone length per joint (metres).

    Returns
    -------
    list of ndarray, each shape (F_c, 3 * len(keep))
        :func:`motionviewer.batch.pose_signal` of each clip retargeted to ``lengths`` (the same
        numbers to ~1e-15 m): root-relative, heading-free positions at 30 fps.
    """
    L = np.array([lengths[n] for n in keep])
    li, ri = keep.index("l_hip"), keep.index("r_hip")  # split_root needs both (a ValueError like its own)
    # clips of one layout (nearly all of a library) are rebuilt laid end to end: a few numpy calls
    # per joint for a whole block instead of per clip
    groups: dict[tuple, list[int]] = {}
    for k, (names, par) in enumerate(zip(joints, parents)):
        groups.setdefault(_layout(names, par, keep), []).append(k)
    out: list[npt.NDArray[np.float64]] = [np.empty(0)] * len(bones)
    for (idx, p), members in groups.items():
        pos = _root_relative(_joint_major(np.concatenate([bones[k][:, list(idx)] for k in members])), p, L)
        sizes = [len(bones[k]) for k in members]
        cuts = np.cumsum(sizes)[:-1]
        h = np.concatenate(_headings(np.split(pos[[li, ri]], cuts, axis=2)))
        c, s = np.cos(h), -np.sin(h)
        x = pos[:, 0].copy()
        pos[:, 0] = c * x + s * pos[:, 2]
        pos[:, 2] = c * pos[:, 2] - s * x
        flat = np.ascontiguousarray(pos.transpose(2, 0, 1)).reshape(pos.shape[2], -1)
        for k, sig in zip(members, np.split(flat, cuts)):
            out[k] = sig
    return out


def _box_sq(x: npt.NDArray[np.float64], lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64]) -> np.ndarray:
    """Squared distance of each point of ``x`` (..., D) to the box [lo, hi] (..., D), summed over D."""
    g = np.maximum(lo - x, 0.0) + np.maximum(x - hi, 0.0)
    return np.einsum("...d,...d->...", g, g)


class _Sorted:
    """Per dimension, points sorted with prefix sums of them and of their squares (see :func:`_rows_to_boxes`)."""

    def __init__(self, q: npt.NDArray[np.float64]) -> None:
        self.s = np.sort(q, axis=0).T  # (D, n)
        z = np.zeros((self.s.shape[0], 1))
        self.p1 = np.hstack([z, np.cumsum(self.s, axis=1)])
        self.p2 = np.hstack([z, np.cumsum(self.s * self.s, axis=1)])


def _rows_to_boxes(q: npt.NDArray[np.float64] | _Sorted, lo: npt.NDArray[np.float64],
                   hi: npt.NDArray[np.float64]) -> np.ndarray:
    """``sum_i dist²(q_i, box_c)`` for every box: q (n, D), lo and hi (N, D) -> (N,).

    Per dimension the points are sorted once with prefix sums of them and their squares, so each
    box costs a binary search and a few products instead of n: ``sum over q_i < lo of
    (lo - q_i)² = k lo² - 2 lo S1 + S2``, and the same above ``hi``.
    """
    srt = q if isinstance(q, _Sorted) else _Sorted(np.asarray(q, dtype=np.float64))
    n = srt.s.shape[1]
    out = np.zeros(len(lo))
    if n == 0:
        return out
    for d in range(srt.s.shape[0]):
        s, p1, p2 = srt.s[d], srt.p1[d], srt.p2[d]
        a, b = lo[:, d], hi[:, d]
        k = np.searchsorted(s, a, "left")
        below = k * a * a - 2 * a * p1[k] + p2[k]
        k2 = np.searchsorted(s, b, "right")
        above = (p2[n] - p2[k2]) - 2 * b * (p1[n] - p1[k2]) + (n - k2) * b * b
        out += np.maximum(below, 0.0) + np.maximum(above, 0.0)
    return out


def _safe(lb: npt.NDArray[np.float64]) -> np.ndarray:
    """A bound lowered by its own rounding (prefix sums cancel: ~1e-15 of the sums involved)."""
    return np.maximum(np.asarray(lb) * (1 - 1e-9) - 1e-12, 0.0)


def _heading_slack(lib: Library, idx: Sequence[int], par: Sequence[int], keep: Sequence[str],
                   lengths: Mapping[str, float]) -> np.ndarray:
    """Per candidate, the most its heading at the query's hip lengths can differ from its own (rad).

    The heading is the angle of ``L_l u_l - L_r u_r`` (the hip line), so only the ratio of the two
    hip bones counts: at the query's ratio the raw angle moves by at most ``arcsin(|d ratio| *
    kappa)`` in every frame; when that, twice, plus the largest raw step stays below pi the unwrap
    makes the same turns, and the low-pass (positive weights summing to 1) keeps the bound.
    Otherwise (or with hips not on the root) pi: any turn.
    """
    li, ri = keep.index("l_hip"), keep.index("r_hip")
    if par[li] < 0 or par[ri] < 0 or par[par[li]] >= 0 or par[par[ri]] >= 0:
        return np.full(len(idx), np.pi)
    lam_q = lengths["l_hip"] / lengths["r_hip"] if lengths["r_hip"] > 0 else np.inf
    rows = [lib.rows[i] for i in idx]
    t = np.abs(lam_q - np.array([r["hip_ratio"] for r in rows])) * np.array([r["kappa"] for r in rows])
    with np.errstate(invalid="ignore"):
        E = np.where(t < 1.0, np.arcsin(np.minimum(t, 1.0)), np.pi)
    steps = np.array([r["max_step"] for r in rows])
    return np.where(np.isfinite(E) & (steps + 2 * E < np.pi), E, np.pi)


def coarse_bounds(lib: Library, idx: Sequence[int], keep: Sequence[str], query: npt.NDArray[np.float64],
                  lengths: Mapping[str, float], inner: _Sorted | None = None) -> np.ndarray:
    """Lower bounds of the DTW cost from clips.parquet alone (no frame of the candidates read).

    Parameters
    ----------
    lib : Library
    idx : sequence of int
        Candidates (rows of ``lib``) that all hold ``keep`` with one joint layout.
    keep : sequence of str
        The pair's joints.
    query : ndarray, shape (n, 3 * len(keep))
        The query's signal.
    lengths : mapping str -> float
        The query's bone lengths (what the candidates are retargeted to).
    inner : optional
        ``_Sorted(query[1:-1])``, when the caller keeps it for several calls.

    Returns
    -------
    ndarray, shape (len(idx),)
        LB_Kim's first and last cells plus LB_Keogh's rows, with the candidate's box at the query's
        lengths bounded from its own box and its bones' ranges: a joint's coordinates are linear in
        the bone lengths at a fixed heading, and a heading that differs by at most ``E``
        (:func:`_heading_slack`) moves a point at horizontal distance ``r`` by at most ``E r``.
        Never above the DTW cost (tests/test_index.py).
    """
    r0 = lib.rows[idx[0]]
    cols, par = _layout(r0["joints"], r0["parents"], keep)
    K, J = len(keep), len(r0["joints"])
    A = np.zeros((K, K))  # A[j, b]: bone b lies on the way from the root to joint j
    for j in range(K):
        b = j
        while par[b] >= 0:
            A[j, b] = 1.0
            b = par[b]
    st = {s: lib.stat(s, idx, J)[:, list(cols)] for s in STATS}
    own = lib.stat("lengths", idx, J)[:, list(cols)]
    dL = np.array([lengths[n] for n in keep])[None, :] - own
    dL[:, [k for k in range(K) if par[k] < 0]] = 0.0
    up, dn = np.maximum(dL, 0.0), np.minimum(dL, 0.0)
    E = _heading_slack(lib, idx, par, keep, lengths)[:, None]
    spin = E * (st["r_max"] + (np.abs(dL) * st["uh_max"]) @ A.T)  # the most a heading change moves x or z
    lo, hi, ends = [], [], np.zeros(len(idx))
    q3 = query.reshape(len(query), K, 3)
    for k, c in enumerate("xyz"):
        pad = spin if c != "y" else 0.0
        lo.append(st[f"{c}_min"] + (up * st[f"w{c}_min"] + dn * st[f"w{c}_max"]) @ A.T - pad)
        hi.append(st[f"{c}_max"] + (up * st[f"w{c}_max"] + dn * st[f"w{c}_min"]) @ A.T + pad)
    for t, e in ((0, "first"), (-1, "last")):
        # the end frames are exact at the clip's heading (linear in the lengths), then turned by E at most
        v = np.stack([st[f"{c}_{e}"] + (dL * st[f"w{c}_{e}"]) @ A.T for c in "xyz"], axis=2)
        turn = E * np.hypot(v[..., 0], v[..., 2])
        pad = np.stack([turn, np.zeros_like(turn), turn], axis=2)
        ends += _box_sq(q3[t][None], v - pad, v + pad).sum(1)
    box_lo = np.stack(lo, axis=2).reshape(len(idx), 3 * K)
    box_hi = np.stack(hi, axis=2).reshape(len(idx), 3 * K)
    return _safe(ends + _rows_to_boxes(inner if inner is not None else query[1:-1], box_lo, box_hi))


def lower_bounds(query: npt.NDArray[np.float64], cands: Sequence[npt.NDArray[np.float64]],
                 inner: _Sorted | None = None) -> np.ndarray:
    """Exact lower bounds of the DTW cost ``similar`` computes, one per candidate signal.

    Parameters
    ----------
    query : ndarray, shape (n, D)
    cands : sequence of ndarray, each shape (m_c, D)
    inner : optional
        ``_Sorted(query[1:-1])``, when the caller keeps it for several calls.

    Returns
    -------
    ndarray, shape (len(cands),)
        For each, the larger of the row bound (the first and last cells plus every other query
        frame's squared distance to the candidate's bounding box) and the column bound (the same
        with the two clips swapped); never above the DTW cost with any window (see the module
        docstring; tests/test_index.py checks it on real and random signals).
    """
    q = np.asarray(query, dtype=np.float64)
    if not cands:
        return np.zeros(0)
    lo = np.array([c.min(0) for c in cands])
    hi = np.array([c.max(0) for c in cands])
    first = np.array([np.sum((q[0] - c[0]) ** 2) for c in cands])
    last = np.array([np.sum((q[-1] - c[-1]) ** 2) for c in cands])
    ends = first + last
    rows = ends + _rows_to_boxes(inner if inner is not None else q[1:-1], lo, hi)
    qlo, qhi = q.min(0), q.max(0)
    allc = np.concatenate(cands)
    per_frame = _box_sq(allc, qlo, qhi)
    sizes = np.array([len(c) for c in cands])
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
    # every column but the first and last (whose cells the end terms count), summed per candidate
    cols = ends + np.add.reduceat(per_frame, starts) - per_frame[starts] - np.where(
        sizes > 1, per_frame[starts + sizes - 1], 0.0)
    return _safe(np.maximum(rows, cols))


def _distance_mm(cost: float, n: int, m: int, n_joints: int) -> float:
    return 1000.0 * float(np.sqrt(max(cost, 0.0) / ((n + m) * n_joints)))


def _dtw(a, b, window):
    from motionviewer.core import dtw as dtw_mod, dtw_kernel

    # as style_distance: the cost-only kernel where built, else the numpy oracle
    return dtw_kernel.dtw_cost(a, b, window) if dtw_kernel.available() else dtw_mod.align(a, b, window).cost


# -- search --------------------------------------------------------------------------------------
def _query_row(lib: Library, query: str) -> dict[str, Any]:
    """The query's row: the library's own when it holds the unchanged file, else prepared now."""
    for i, r in enumerate(lib.rows):
        if r["path"] == query and r["status"] == "ok" and (is_named(query) or (r["size"], r["mtime_ns"]) == _stamp(query)):
            return dict(r, bones=lib.bones([i])[0])
    row = prepare_row(query, lib.meta.get("mapping"))
    if row["status"] != "ok":
        raise MotionViewerError(f"the query {query}: {row['error']}")
    return row


def _error(lib: Library, i: int, exc: BaseException) -> dict[str, Any]:
    from motionviewer.batch import _error_text

    return {"clip": lib.rows[i]["path"], "status": "error", "error": _error_text(exc)}


class _Query:
    """The query's signal and lengths for each joint set it meets in the library."""

    def __init__(self, row: Mapping[str, Any]) -> None:
        self.row = row
        self.lengths = dict(zip(row["joints"], (float(x) for x in row["lengths"])))
        self._sig: dict[tuple[str, ...], npt.NDArray[np.float64]] = {}
        self._inner: dict[tuple[str, ...], _Sorted] = {}
        self._proj: dict[tuple[str, ...], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def inner(self, keep: tuple[str, ...]) -> _Sorted:
        """The query's frames but the first and last, sorted per dimension (for the row bounds)."""
        if keep not in self._inner:
            self._inner[keep] = _Sorted(self.signal(keep)[1:-1])
        return self._inner[keep]

    def projected(self, keep: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The query's signal on its :data:`PROJECTED_DIMS` principal axes: (signal, mean, basis (D, k)).

        Any orthonormal basis shrinks every frame-to-frame distance, so the DTW of the projected
        signals (same steps and window) never exceeds the DTW; the query's own axes keep most of
        what separates it from near copies of itself (on the shared walks 87-96% of the cost).
        """
        if keep not in self._proj:
            qs = self.signal(keep)
            mu = qs.mean(axis=0)
            basis = np.linalg.svd(qs - mu, full_matrices=False)[2][:PROJECTED_DIMS].T
            self._proj[keep] = (np.ascontiguousarray((qs - mu) @ basis), mu, np.ascontiguousarray(basis))
        return self._proj[keep]

    def signal(self, keep: tuple[str, ...]) -> npt.NDArray[np.float64]:
        if keep not in self._sig:
            r = self.row
            self._sig[keep] = signals([r["bones"]], [r["joints"]], [r["parents"]], keep, self.lengths)[0]
        return self._sig[keep]


def _first_stage(lib: Library, q: _Query, idx: Sequence[int], prune: bool) -> tuple[
        dict[int, tuple[str, ...]], np.ndarray, list[dict[str, Any]]]:
    """Each candidate's joint set with the query and its coarse bound in mm (0 without pruning)."""
    groups: dict[tuple, list[int]] = {}
    for i in idx:
        r = lib.rows[i]
        groups.setdefault((_pair_joints(tuple(q.row["joints"]), r["joints"]), r["joints"], r["parents"]), []).append(i)
    keeps: dict[int, tuple[str, ...]] = {}
    lb = np.zeros(len(lib.rows))
    errors = []
    for (keep, _, _), members in groups.items():
        try:
            qs = q.signal(keep)
            if prune:
                cost = coarse_bounds(lib, members, keep, qs, q.lengths, q.inner(keep))
                m = np.array([lib.rows[i]["n_frames"] for i in members])
                lb[members] = 1000.0 * np.sqrt(cost / ((len(qs) + m) * len(keep)))
        except Exception as exc:  # noqa: BLE001 - as style_distance: a pair that cannot be made is an error entry
            errors += [_error(lib, i, exc) for i in members]
            continue
        keeps.update(dict.fromkeys(members, keep))
    return keeps, lb, errors


def _block_signals(lib: Library, block: Sequence[int], keeps: Mapping[int, tuple[str, ...]],
                   lengths: Mapping[str, float]) -> dict[int, Any]:
    """The signals of a block of candidates, one :func:`signals` call per joint set (an exception
    in place of a signal that cannot be made)."""
    bones = dict(zip(block, lib.bones(block)))
    by_keep: dict[tuple[str, ...], list[int]] = {}
    for i in block:
        by_keep.setdefault(keeps[i], []).append(i)
    out: dict[int, Any] = {}
    for keep, members in by_keep.items():
        got: list[Any]
        try:
            got = signals([bones[i] for i in members], [lib.rows[i]["joints"] for i in members],
                          [lib.rows[i]["parents"] for i in members], keep, lengths)
        except Exception:  # noqa: BLE001 - one at a time, so that each bad clip gets its own error
            got = []
            for i in members:
                try:
                    got += signals([bones[i]], [lib.rows[i]["joints"]], [lib.rows[i]["parents"]], keep, lengths)
                except Exception as exc:  # noqa: BLE001 - the pair is an error entry, as in style_distance
                    got.append(exc)
        out.update(zip(members, got))
    return out


def _exact_bounds(q: _Query, block: Sequence[int], keeps: Mapping[int, tuple[str, ...]],
                  sigs: Mapping[int, Any]) -> dict[int, float]:
    """:func:`lower_bounds` of a block's signals in mm (0 for a signal that could not be made)."""
    out = dict.fromkeys(block, 0.0)
    by_keep: dict[tuple[str, ...], list[int]] = {}
    for i in block:
        if not isinstance(sigs[i], BaseException):
            by_keep.setdefault(keeps[i], []).append(i)
    for keep, members in by_keep.items():
        qs = q.signal(keep)
        lb = lower_bounds(qs, [sigs[i] for i in members], q.inner(keep))
        out.update((i, _distance_mm(float(v), len(qs), len(sigs[i]), len(keep))) for i, v in zip(members, lb))
    return out


def search(lib: Library, query: str, *, top: int | None = 5, window: int | None = None,
           prune: bool = True) -> tuple[list[dict[str, Any]], list[dict[str, Any]], dict[str, Any]]:
    """Rank the library's clips by style distance to ``query``, as :func:`motionviewer.batch.rank_similar`.

    Parameters
    ----------
    lib : Library
    query : str
        A clip spec (a file, as an absolute path, or a name); the library's entry of the same path
        is left out, and used as the query when the file has not changed since.
    top : int, optional
        How many hits (None: all, which needs every DTW).
    window : int, optional
        Sakoe-Chiba half-width in frames.
    prune : bool
        Skip candidates whose lower bound exceeds the ``top``-th best distance (False runs every
        DTW: the exhaustive search on the library, for tests and benchmarks).

    Returns
    -------
    (hits, errors, stats)
        ``hits`` and ``errors`` as :func:`~motionviewer.batch.rank_similar` gives them (the same
        keys and distances); ``stats``: ``candidates``, ``read`` (clips whose frames were read),
        ``dtw`` (full DTWs run), ``pruned`` (share of candidates without a DTW) and the time of
        each stage in ms.
    """
    from motionviewer.core.blas import limit_blas_threads

    # small products (bounds, projections): a second BLAS thread only spins against the DTWs
    limit_blas_threads()
    t0 = time.perf_counter()
    q = _Query(_query_row(lib, query))
    idx = [i for i, r in enumerate(lib.rows) if r["path"] != query]
    if not idx:
        raise MotionViewerError("no clip to compare with the query")
    errors = [{"clip": lib.rows[i]["path"], "status": "error", "error": lib.rows[i]["error"]}
              for i in idx if lib.rows[i]["status"] != "ok"]
    prune = bool(prune and top)
    need = top or 0
    keeps, lb1, errs = _first_stage(lib, q, [i for i in idx if lib.rows[i]["status"] == "ok"], prune)
    errors += errs
    order = sorted(keeps, key=lambda i: (lb1[i], i))
    t1 = time.perf_counter()
    hits: list[dict[str, Any]] = []
    kth, n_read, t_dtw, n_projected = np.inf, 0, 0.0, 0
    best: list[float] = []
    pos = 0
    while pos < len(order):
        if prune and len(hits) >= need and lb1[order[pos]] > kth + MARGIN_MM:
            break  # every later bound is larger still
        block = [i for i in order[pos:pos + BLOCK] if not (prune and lb1[i] > kth + MARGIN_MM)]
        pos += BLOCK
        n_read += len(block)
        sigs = _block_signals(lib, block, keeps, q.lengths)
        lb2 = _exact_bounds(q, block, keeps, sigs) if prune else dict.fromkeys(block, 0.0)
        for i in sorted(block, key=lambda i: (lb2[i], i)):
            keep = keeps[i]
            qs = q.signal(keep)
            try:
                sig = sigs[i]
                if isinstance(sig, BaseException):
                    raise sig
                if prune and len(hits) >= need and lb2[i] > kth + MARGIN_MM:
                    continue
                t = time.perf_counter()
                if prune and len(hits) >= need and sig.shape[1] > PROJECTED_DIMS:
                    # a DTW in the query's 12 principal axes: a quarter of the cost, and a lower bound
                    qp, mu, basis = q.projected(keep)
                    lb3 = _distance_mm(float(_safe(np.array([_dtw(qp, (sig - mu) @ basis, window)]))[0]),
                                       len(qs), len(sig), len(keep))
                    if lb3 > kth + MARGIN_MM:
                        t_dtw += time.perf_counter() - t
                        n_projected += 1
                        continue
                cost = _dtw(qs, sig, window)
                t_dtw += time.perf_counter() - t
            except Exception as exc:  # noqa: BLE001 - as style_distance: the pair is an error entry
                errors.append(_error(lib, i, exc))
                continue
            hits.append({"clip": lib.rows[i]["path"], "status": "ok", "error": None,
                         "distance_mm": round(_distance_mm(cost, len(qs), len(sig), len(keep)), 4),
                         "dtw_cost": float(cost), "n_frames": len(sig), "n_joints": len(keep)})
            if need:  # the need-th best so far: a max-heap of the need smallest distances
                heapq.heappush(best, -hits[-1]["distance_mm"])
                if len(best) > need:
                    heapq.heappop(best)
                if len(best) == need:
                    kth = -best[0]
    t2 = time.perf_counter()
    hits.sort(key=lambda r: (r["distance_mm"], r["clip"]))
    for r, h in enumerate(hits, 1):
        h["rank"] = r
    errors.sort(key=lambda e: e["clip"])
    n = len(order)
    stats = {"candidates": n, "read": n_read, "projected": n_projected, "dtw": len(hits), "pruned": round(1 - len(hits) / n, 4) if n else 0.0,
             "ms": {"query_and_bounds": round(1e3 * (t1 - t0), 2), "read_and_exact_bounds": round(1e3 * (t2 - t1 - t_dtw), 2),
                    "dtw": round(1e3 * t_dtw, 2)}}  # the projected DTWs included
    return (hits[:top] if top else hits), errors, stats


# -- all pairs -----------------------------------------------------------------------------------
def all_pairs_chunk(chunk: Sequence[str], library: str, window: int | None = None) -> list[dict[str, Any]]:
    """Rows ``(a, b, distance_mm, ...)`` for every clip ``a`` of ``chunk`` against every other clip of
    the library (the unit of work sent to a worker; each worker reads the library once)."""
    lib = _library_cached(library, _stamp(os.path.join(library, "clips.parquet")))
    rows = []
    for a in chunk:
        try:
            hits, errors, _ = search(lib, a, top=None, window=window, prune=False)
        except Exception as exc:  # noqa: BLE001 - one bad query is a row with its error
            from motionviewer.batch import _error_text

            rows.append({"a": a, "b": None, "status": "error", "error": _error_text(exc)})
            continue
        rows += [{"a": a, "b": h["clip"], "status": "ok", "error": None, "distance_mm": h["distance_mm"],
                  "dtw_cost": h["dtw_cost"], "n_joints": h["n_joints"]} for h in hits]
        rows += [{"a": a, "b": e["clip"], "status": "error", "error": e["error"]} for e in errors]
    return rows


def all_pairs(library: str | os.PathLike[str], out: str | os.PathLike[str], *, window: int | None = None,
              jobs: int = 1, scheduler: str | None = None, progress: bool = True) -> dict[str, Any]:
    """The style distance of every ordered pair of the library's clips into the table ``out``.

    The distance is not symmetric (each query retargets the other clip to its own bones), so both
    orders are computed. Resumable (:class:`motionviewer.batch.ResultStore`): a re-run skips the
    clips whose every pair is done.

    Parameters
    ----------
    library : str
    out : str
        ``.parquet`` or ``.csv``: columns ``a``, ``b``, ``status``, ``error``, ``distance_mm``,
        ``dtw_cost``, ``n_joints``.
    window, jobs, scheduler, progress
        As for :func:`search` and :func:`motionviewer.batch.execute`.

    Returns
    -------
    dict
        ``n_clips``, ``n_pairs``, ``ran`` (clips as query this run), ``seconds``, ``out``.
    """
    from tqdm import tqdm

    from motionviewer.batch import ResultStore, _error_text, chunked, execute

    library = os.path.abspath(os.fspath(library))
    lib = read_library(library)
    clips = [lib.rows[i]["path"] for i in lib.ok()]
    if len(clips) < 2:
        raise MotionViewerError(f"{library}: the all-pairs table needs at least 2 readable clips, it holds {len(clips)}")
    store = ResultStore(out)
    done = store.done()
    per_a: dict[str, int] = {}
    for a, _ in done:
        per_a[a] = per_a.get(a, 0) + 1
    todo = [a for a in clips if per_a.get(a, 0) < len(clips) - 1]
    t0 = time.perf_counter()
    try:
        with tqdm(total=len(todo), unit="clip", disable=not progress, dynamic_ncols=True) as bar:
            for chunk, result in execute(all_pairs_chunk, chunked(todo, max(jobs, 1), max_size=4), jobs=jobs,
                                         scheduler=scheduler, library=library, window=window):
                if isinstance(result, BaseException):
                    result = [{"a": a, "b": None, "status": "error", "error": f"worker failed: {_error_text(result)}"}
                              for a in (chunk or [])]
                for row in result:
                    store.add(row)
                bar.update(len({r["a"] for r in result}))
    finally:
        store.close()
    return {"n_clips": len(clips), "n_pairs": sum(r.get("status") == "ok" for r in store.rows.values()),
            "ran": len(todo), "seconds": round(time.perf_counter() - t0, 3), "out": store.out}


def distance_matrix(rows: Sequence[Mapping[str, Any]]) -> tuple[list[str], npt.NDArray[np.float64]]:
    """Clips and their symmetric distance matrix (mean of both orders, mm) from an all-pairs table.

    Returns
    -------
    (list of str, ndarray of shape (n, n))
        NaN where a pair has no distance in either order.
    """
    ok = [r for r in rows if r.get("status") == "ok" and r.get("b") is not None]
    names = sorted({r["a"] for r in ok} | {r["b"] for r in ok})
    pos = {n: k for k, n in enumerate(names)}
    D = np.full((len(names), len(names)), np.nan)
    for r in ok:
        D[pos[r["a"]], pos[r["b"]]] = float(r["distance_mm"])
    np.fill_diagonal(D, 0.0)
    S = np.where(np.isnan(D), D.T, np.where(np.isnan(D.T), D, 0.5 * (D + D.T)))
    return names, S


def classical_mds(D: npt.NDArray[np.float64], dims: int = 2) -> npt.NDArray[np.float64]:
    """Classical (Torgerson) MDS of a symmetric distance matrix.

    Parameters
    ----------
    D : ndarray, shape (n, n)
        Distances (NaN entries, pairs never computed, are set to the largest distance).
    dims : int

    Returns
    -------
    ndarray, shape (n, dims)
        Coordinates whose Euclidean distances best match ``D`` in the least-squares sense of the
        double-centred squared distances (negative eigenvalues, from a non-Euclidean ``D``, are
        dropped to 0).
    """
    D = np.array(D, dtype=float)
    D[np.isnan(D)] = np.nanmax(D) if np.isfinite(np.nanmax(D)) else 0.0
    n = len(D)
    J = np.eye(n) - 1.0 / n
    B = -0.5 * J @ (D ** 2) @ J
    w, v = np.linalg.eigh(0.5 * (B + B.T))
    order = np.argsort(w)[::-1][:dims]
    X = v[:, order] * np.sqrt(np.maximum(w[order], 0.0))
    if X.shape[1] < dims:
        X = np.hstack([X, np.zeros((n, dims - X.shape[1]))])
    return X


def plot_map(rows: Sequence[Mapping[str, Any]], out: str | os.PathLike[str], title: str = "style map") -> dict[str, Any]:
    """The style map: classical MDS of the all-pairs distances, one dot per clip coloured by its label.

    Written atomically to ``out`` (any format matplotlib writes, by its suffix). Returns the
    number of clips and labels drawn.
    """
    try:
        import matplotlib
    except ImportError:
        raise MotionViewerError("--plot needs matplotlib: pip install 'motionviewer[gui]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from motionviewer.core.io.atomic import atomic_path

    names, D = distance_matrix(rows)
    if len(names) < 2:
        raise MotionViewerError("the style map needs the distances of at least 2 clips")
    X = classical_mds(D)
    labels = [clip_label(n) for n in names]
    fig, ax = plt.subplots(figsize=(7, 6), dpi=110)
    try:
        cmap = plt.get_cmap("tab20")
        for k, lab in enumerate(sorted(set(labels))):
            sel = [i for i, x in enumerate(labels) if x == lab]
            ax.scatter(X[sel, 0], X[sel, 1], s=28, color=cmap(k % 20), label=f"{lab} ({len(sel)})")
        ax.set_xlabel("MDS 1 (mm)")
        ax.set_ylabel("MDS 2 (mm)")
        ax.set_title(f"{title}: classical MDS of DTW style distances, {len(names)} clips")
        ax.legend(fontsize=7, loc="best", frameon=False)
        ax.set_aspect("equal", adjustable="datalim")
        fig.tight_layout()
        suffix = os.path.splitext(os.fspath(out))[1].lstrip(".") or "png"
        with atomic_path(out) as tmp:
            fig.savefig(tmp, format=suffix)
    finally:
        plt.close(fig)
    return {"clips": len(names), "labels": len(set(labels))}

