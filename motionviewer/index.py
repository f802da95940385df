"""A style search engine: clips prepared once into a Parquet library, searched exactly with lower bounds.

``motionviewer index CLIPS --out LIB`` and ``motionviewer similar QUERY --index LIB`` are thin
layers over this module (the format is documented in ``docs/scale.md``):

- :func:`prepare_row` reads one clip and keeps what every later search needs from it: its
  canonical joints, their unit bone directions resampled to 30 fps, its root height and its own
  bone lengths. A bad clip is a row with its error, never an exception;
- :func:`build_index` runs it over a collection on one process, joblib or Dask
  (:func:`motionviewer.batch.execute`), writes finished chunks to a journal folder at once
  (resumable) and merges them into one Parquet file atomically; a re-run prepares only new or
  changed clips (by size and modification time) and drops the files that vanished;
- :func:`search` ranks the library by :func:`motionviewer.batch.style_distance` to a query with
  the same distances (to the last bits of a float64) and, with ``top``, lower bounds that keep
  most candidates from the full DTW;
- :func:`all_pairs` is the distance table of every ordered pair, for a style map
  (:func:`classical_mds`, :func:`plot_map`).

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
(1, 1) with unit weights, both ends fixed, optional Sakoe-Chiba window): every row of the cost
matrix holds at least one cell of the path, and the path holds cells (0, 0) and (n-1, m-1), so

    cost >= d(q_0, c_0) + d(q_{n-1}, c_{m-1}) + sum over rows 0 < i < n-1 of dist²(q_i, box(c))

where ``box(c)`` is the bounding box of all the candidate's frames (a window only removes cells,
so the bound holds with any window); the same with rows and columns swapped. The larger of the
two is LB_Keogh's envelope bound (the envelope is the whole clip, because the default search has
no window) with LB_Kim's first and last cells in place of the first and last rows. Candidates are
taken in order of the bound and the search stops when the bound of the next one exceeds the
``top``-th best distance found (plus the 1e-4 mm of the rounding the ranking uses), so the hits
are the exhaustive search's, ties included.
"""

from __future__ import annotations

import datetime as _dt
import functools
import json
import logging
import os
import re
import shutil
import time
import uuid
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from motionviewer.core.errors import MotionViewerError
from motionviewer.sources import is_named

if TYPE_CHECKING:  # for annotations only (pyarrow is imported where used: about 0.3 s of start-up)
    import pyarrow as pa

__all__ = ["FORMAT", "VERSION", "FPS", "Library", "prepare_row", "prepare_rows", "build_index", "read_library",
           "signals", "lower_bounds", "search", "all_pairs", "all_pairs_chunk", "distance_matrix", "classical_mds", "plot_map",
           "clip_label"]

log = logging.getLogger(__name__)

#: the ``format`` key of the Parquet file's metadata, and its version (bumped on any layout change)
FORMAT = "motionviewer-style-index"
VERSION = 1
#: the working rate ``similar`` compares clips at
FPS = 30.0
#: a bound must exceed the ``top``-th best distance by this much (mm) before its clip is skipped:
#: the ranking uses distances rounded to 4 decimals, and the bound's own rounding is ~1e-12 mm
MARGIN_MM = 1e-4
#: candidates whose signals and bounds are built at once (memory: about 2 x 60 x 8 bytes per frame)
BLOCK = 256

_COLUMNS = ("path", "label", "status", "error", "size", "mtime_ns", "source_fps", "n_frames", "joints",
            "parents", "lengths", "bones", "indexed_at")


def _schema() -> pa.Schema:
    import pyarrow as pa

    return pa.schema([
        ("path", pa.string()), ("label", pa.string()), ("status", pa.string()), ("error", pa.string()),
        ("size", pa.int64()), ("mtime_ns", pa.int64()), ("source_fps", pa.float64()), ("n_frames", pa.int32()),
        ("joints", pa.list_(pa.string())), ("parents", pa.list_(pa.int32())), ("lengths", pa.list_(pa.float64())),
        ("bones", pa.large_list(pa.float64())), ("indexed_at", pa.timestamp("ms", tz="UTC"))])


def _import_pyarrow():
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise MotionViewerError("the style index is a Parquet file and needs pyarrow: "
                                "pip install 'motionviewer[parquet]'") from None


# -- one clip ----------------------------------------------------------------------------------
def clip_label(spec: str) -> str:
    """A style label from a clip's name: the last word of its stem that is not a number
    (``dataset-1_walk_angry_001.bvh`` -> ``angry``, ``demo:proud`` -> ``proud``), else its folder
    (``cmu-142/142_02.bvh`` -> ``cmu-142``)."""
    if is_named(spec):
        stem, folder = spec.partition(":")[2] or spec, spec.partition(":")[0]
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
                           "mtime_ns": mtime, "source_fps": None, "n_frames": None, "joints": None, "parents": None,
                           "lengths": None, "bones": None,
                           "indexed_at": _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0)}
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
        row.update(source_fps=float(m.fps), n_frames=int(V.shape[0]), joints=list(m.joint_names),
                   parents=[int(p) for p in m.parents], lengths=[float(x) for x in reference_lengths(m)],
                   bones=np.ascontiguousarray(V, dtype=np.float64))
    except Exception as exc:  # noqa: BLE001 - one bad clip is a row with its error, never a stopped index
        from motionviewer.batch import _error_text

        log.debug("index %s failed", spec, exc_info=True)
        row.update(status="error", error=_error_text(exc))
    return row


def prepare_rows(chunk: Sequence[str], user_mapping: dict[str, str] | None = None) -> list[dict[str, Any]]:
    """:func:`prepare_row` over a chunk of clip specs (the unit of work sent to a worker)."""
    return [prepare_row(s, user_mapping) for s in chunk]


# -- the library file --------------------------------------------------------------------------
@dataclass
class Library:
    """An index read back: one entry per clip, the bone arrays as views of one flat buffer.

    Attributes
    ----------
    path : str
    rows : list of dict
        Every column but ``bones``, per clip, in the file's order.
    bones : list of ndarray or None
        Per clip, shape ``(n_frames, n_joints, 3)`` (None for an error row).
    meta : dict
        The file's ``motionviewer`` metadata (format, version, fps, mapping).
    """

    path: str
    rows: list[dict[str, Any]]
    bones: list[npt.NDArray[np.float64] | None]
    meta: dict[str, Any]

    def ok(self) -> list[int]:
        """Positions of the clips that were read."""
        return [i for i, r in enumerate(self.rows) if r["status"] == "ok"]


def _meta(user_mapping) -> dict[str, Any]:
    from motionviewer import __version__

    return {"format": FORMAT, "version": VERSION, "fps": FPS,
            "mapping": dict(sorted(user_mapping.items())) if user_mapping else None,
            "motionviewer": __version__}


def _table(rows: Sequence[Mapping[str, Any]], meta: Mapping[str, Any] | None) -> pa.Table:
    import pyarrow as pa

    cols: dict[str, list[Any]] = {c: [] for c in _COLUMNS}
    for r in rows:
        for c in _COLUMNS:
            v = r.get(c)
            if c == "bones" and v is not None:
                v = np.asarray(v, dtype=np.float64).reshape(-1)
            cols[c].append(v)
    schema = _schema()
    arrays = []
    for field in schema:
        if field.name == "bones":
            # one flat buffer and offsets: a list of 10,000 arrays converted element by element is slow
            sizes = [0 if v is None else len(v) for v in cols["bones"]]
            offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
            flat = np.concatenate([v for v in cols["bones"] if v is not None]) if any(sizes) else np.empty(0)
            mask = pa.array([v is None for v in cols["bones"]])
            arrays.append(pa.LargeListArray.from_arrays(pa.array(offsets), pa.array(flat, pa.float64()), mask=mask))
        else:
            arrays.append(pa.array(cols[field.name], type=field.type))
    table = pa.Table.from_arrays(arrays, schema=schema)
    if meta is not None:
        table = table.replace_schema_metadata({"motionviewer": json.dumps(meta)})
    return table


def _rows_of(table: pa.Table) -> tuple[list[dict[str, Any]], list[npt.NDArray[np.float64] | None]]:
    names = [c for c in _COLUMNS if c != "bones" and c in table.column_names]
    rows = table.select(names).to_pylist()
    col = table.column("bones").combine_chunks() if table.num_rows else None
    bones: list[npt.NDArray[np.float64] | None] = []
    if col is not None:
        import pyarrow as pa

        col = col.cast(pa.large_list(pa.float64()))
        flat = col.values.to_numpy(zero_copy_only=False)
        offsets = col.offsets.to_numpy()
        valid = col.is_valid().to_numpy(zero_copy_only=False)
        for i, r in enumerate(rows):
            if not valid[i] or r["status"] != "ok":
                bones.append(None)
                continue
            bones.append(flat[offsets[i]:offsets[i + 1]].reshape(r["n_frames"], len(r["joints"]), 3))
    return rows, bones


def read_library(path: str | os.PathLike[str]) -> Library:
    """The library file ``path`` (written by :func:`build_index`).

    Raises
    ------
    MotionViewerError
        For a missing or unreadable file, or one that is not a style index of this version.
    """
    _import_pyarrow()
    import pyarrow.parquet as pq

    path = os.fspath(path)
    if not os.path.isfile(path):
        raise MotionViewerError(f"{path}: no such index (build one with `motionviewer index CLIPS --out {path}`)")
    try:
        table = pq.read_table(path)
    except Exception as exc:  # noqa: BLE001 - any reader error is one message about this file
        raise MotionViewerError(f"{path}: cannot read the index ({type(exc).__name__}: {exc})") from None
    meta = _check_meta(path, table.schema.metadata)
    rows, bones = _rows_of(table)
    return Library(path, rows, bones, meta)


def _check_meta(path, raw) -> dict[str, Any]:
    try:
        meta = json.loads((raw or {})[b"motionviewer"])
    except (KeyError, ValueError, TypeError):
        raise MotionViewerError(f"{path}: a Parquet file, but not a motionviewer style index") from None
    if meta.get("format") != FORMAT or meta.get("version") != VERSION:
        raise MotionViewerError(f"{path}: an index of format {meta.get('format')} version {meta.get('version')}; "
                                f"this motionviewer reads {FORMAT} version {VERSION} (build it again)")
    return meta


@functools.lru_cache(maxsize=2)
def _library_cached(path, stamp):  # stamp (size, mtime) invalidates a rebuilt file; one read per worker
    return read_library(path)


def _write(path: str, rows: Sequence[Mapping[str, Any]], meta: Mapping[str, Any] | None) -> None:
    import pyarrow.parquet as pq

    from motionviewer.core.io.atomic import atomic_path

    with atomic_path(path) as tmp:
        pq.write_table(_table(rows, meta), tmp)


# -- building ----------------------------------------------------------------------------------
def _journal_rows(parts: str) -> list[dict[str, Any]]:
    """Rows a crashed or interrupted run left in the journal folder (a file cut by a crash is skipped)."""
    import pyarrow.parquet as pq

    rows: list[dict[str, Any]] = []
    if not os.path.isdir(parts):
        return rows
    for name in sorted(os.listdir(parts)):
        if not name.endswith(".parquet"):
            continue
        try:
            r, b = _rows_of(pq.read_table(os.path.join(parts, name)))
        except Exception:  # noqa: BLE001 - a part half-written when the run died
            log.warning("skipping the unreadable journal part %s", name)
            continue
        for row, bones in zip(r, b):
            row["bones"] = bones
            rows.append(row)
    return rows


def build_index(clips: Sequence[str], out: str | os.PathLike[str], *, user_mapping: dict[str, str] | None = None,
                jobs: int = 1, scheduler: str | None = None, progress: bool = True) -> dict[str, Any]:
    """Index ``clips`` into the library ``out`` (a ``.parquet`` file), incrementally and resumably.

    Parameters
    ----------
    clips : sequence of str
        Clip specs (:func:`motionviewer.batch.expand_clips`).
    out : str
        The library. An existing one keeps its rows whose file has the same size and modification
        time (and names, which have none); files it lists that no longer exist are dropped.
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
        (from an interrupted run's journal), ``dropped`` (vanished files), ``errors`` (rows with an
        error now), ``seconds``, ``ms_per_clip`` (this run's), ``out``.
    """
    from tqdm import tqdm

    from motionviewer.batch import _error_text, chunked, execute

    _import_pyarrow()
    out = os.fspath(out)
    if not out.lower().endswith(".parquet"):
        raise MotionViewerError(f"{out}: the index is a Parquet file and must end in .parquet")
    meta = _meta(user_mapping)
    old: dict[str, dict[str, Any]] = {}
    if os.path.exists(out):
        lib = read_library(out)
        if lib.meta.get("mapping") != meta["mapping"]:
            raise MotionViewerError(f"{out} was built with another joint mapping; choose another --out or remove it")
        for r, b in zip(lib.rows, lib.bones):
            old[r["path"]] = dict(r, bones=b)
    parts = out + ".parts"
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
                    _write(os.path.join(parts, f"part-{uuid.uuid4().hex}.parquet"), result, None)
                for r in result:
                    keep[r["path"]] = r
                bar.update(len(result))
    finally:
        rows = [keep[p] for p in sorted(keep)]
        _write(out, rows, meta)
        shutil.rmtree(parts, ignore_errors=True)
    dt = time.perf_counter() - t0
    return {"n_clips": len(rows), "added": len(todo), "kept": len(rows) - len(todo) - len(resumed),
            "resumed": len(resumed), "dropped": dropped, "errors": sum(r["status"] != "ok" for r in rows),
            "seconds": round(dt, 3), "ms_per_clip": round(1e3 * dt / len(todo), 2) if todo else None, "out": out}


# -- signals and bounds --------------------------------------------------------------------------
def _pair_joints(q_joints: Sequence[str], c_joints: Sequence[str]) -> tuple[str, ...]:
    from motionviewer.core.skeleton import CANONICAL_JOINTS

    return tuple(n for n in CANONICAL_JOINTS if n in q_joints and n in c_joints)


def signals(bones: Sequence[npt.NDArray[np.float64]], joints: Sequence[Sequence[str]],
            parents: Sequence[Sequence[int]], keep: Sequence[str],
            lengths: Mapping[str, float]) -> list[npt.NDArray[np.float64]]:
    """The pose signals ``similar`` compares, rebuilt from library rows for one query's lengths.

    Parameters
    ----------
    bones : sequence of ndarray, each shape (F_c, J_c, 3)
        The rows' ``bones`` (resampled unit bone directions; the root's height in its y).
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
    from motionviewer.core.preprocess import heading_of

    cols = []
    for names, par in zip(joints, parents):
        where = {n: k for k, n in enumerate(names)}
        idx = [where[n] for n in keep]
        pos_of = {k: t for t, k in enumerate(idx)}
        p = []
        for k in idx:
            if par[k] >= 0 and par[k] not in pos_of:
                raise MotionViewerError(f"cannot keep {names[k]!r} without its parent")
            p.append(-1 if par[k] < 0 else pos_of[par[k]])
        cols.append((idx, tuple(p)))
    out: list[npt.NDArray[np.float64]] = [np.empty(0)] * len(bones)
    L = np.array([lengths[n] for n in keep])
    # clips of one layout (nearly all of a library) are rebuilt together, a few numpy calls per joint
    groups: dict[tuple, list[int]] = {}
    for i, c in enumerate(cols):
        groups.setdefault((tuple(c[0]), c[1]), []).append(i)
    li, ri = keep.index("l_hip"), keep.index("r_hip")  # split_root needs both (a ValueError like its own)
    for (idx, par), members in groups.items():
        V = np.concatenate([bones[i][:, list(idx)] for i in members])
        pos = np.empty_like(V)
        for j, pj in enumerate(par):
            if pj < 0:
                pos[:, j] = 0.0
                pos[:, j, 1] = V[:, j, 1]
            else:
                pos[:, j] = pos[:, pj] + L[j] * V[:, j]
        cos = np.empty(len(V))
        sin = np.empty(len(V))
        start = 0
        for i in members:
            stop = start + len(bones[i])
            # per clip: heading_of unwraps and low-passes along one clip's frames
            h = heading_of(pos[start:stop], keep, 1.0, FPS)
            cos[start:stop], sin[start:stop] = np.cos(h), -np.sin(h)
            start = stop
        x, z = pos[..., 0].copy(), pos[..., 2]
        pos[..., 0] = cos[:, None] * x + sin[:, None] * z
        pos[..., 2] = cos[:, None] * z - sin[:, None] * x
        flat = pos.reshape(len(V), -1)
        start = 0
        for i in members:
            stop = start + len(bones[i])
            out[i] = flat[start:stop]
            start = stop
    return out


def _box_sq(x: npt.NDArray[np.float64], lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64]) -> np.ndarray:
    """Squared distance of each point of ``x`` (..., D) to the box [lo, hi] (..., D), summed over D."""
    g = np.maximum(lo - x, 0.0) + np.maximum(x - hi, 0.0)
    return np.einsum("...d,...d->...", g, g)


def lower_bounds(query: npt.NDArray[np.float64], cands: Sequence[npt.NDArray[np.float64]]) -> np.ndarray:
    """Exact lower bounds of the DTW cost ``similar`` computes, one per candidate.

    Parameters
    ----------
    query : ndarray, shape (n, D)
    cands : sequence of ndarray, each shape (m_c, D)

    Returns
    -------
    ndarray, shape (len(cands),)
        For each, the larger of the row bound (the first and last cells plus every other query
        frame's squared distance to the candidate's bounding box) and the column bound (the same
        with the two clips swapped); never above the DTW cost with any window (see the module
        docstring). ``tests/test_index.py`` checks that on real and random signals.
    """
    q = np.asarray(query, dtype=np.float64)
    n = len(q)
    out = np.empty(len(cands))
    qlo, qhi = q.min(0), q.max(0)
    # candidates per block: the (n, block, D) row-bound array stays near 64 MB for long queries
    size = int(max(1, min(BLOCK, 8e6 // max(1, n * q.shape[1]))))
    for s in range(0, len(cands), size):
        block = cands[s:s + size]
        lo = np.array([c.min(0) for c in block])
        hi = np.array([c.max(0) for c in block])
        first = np.array([np.sum((q[0] - c[0]) ** 2) for c in block])
        last = np.array([np.sum((q[-1] - c[-1]) ** 2) for c in block])
        inner = q[1:-1] if n > 2 else q[:0]
        rows = first + last + _box_sq(inner[:, None, :], lo[None], hi[None]).sum(0)
        allc = np.concatenate(block)
        per_frame = _box_sq(allc, qlo, qhi)
        starts = np.concatenate([[0], np.cumsum([len(c) for c in block])[:-1]])
        colsum = np.add.reduceat(per_frame, starts)
        ends = per_frame[starts] + per_frame[starts + np.array([len(c) for c in block]) - 1]
        ms = np.array([len(c) for c in block])
        cols = np.where(ms > 1, colsum - ends + first + last, colsum)
        if n < 2:
            rows = _box_sq(q[:, None, :], lo[None], hi[None]).sum(0)
        out[s:s + len(block)] = np.maximum(rows, cols)
    return out


def _distance_mm(cost: float, n: int, m: int, n_joints: int) -> float:
    return 1000.0 * float(np.sqrt(cost / ((n + m) * n_joints)))


def _dtw(a, b, window):
    from motionviewer.core import dtw as dtw_mod, dtw_kernel

    # as style_distance: the cost-only kernel where built, else the numpy oracle
    return dtw_kernel.dtw_cost(a, b, window) if dtw_kernel.available() else dtw_mod.align(a, b, window).cost


# -- search --------------------------------------------------------------------------------------
def _query_row(lib: Library, query: str) -> dict[str, Any]:
    """The query's row: the library's own when it holds the unchanged file, else prepared now."""
    for r, b in zip(lib.rows, lib.bones):
        if r["path"] == query and r["status"] == "ok" and (is_named(query) or (r["size"], r["mtime_ns"]) == _stamp(query)):
            return dict(r, bones=b)
    row = prepare_row(query, lib.meta.get("mapping"))
    if row["status"] != "ok":
        raise MotionViewerError(f"the query {query}: {row['error']}")
    return row


def _candidates(lib: Library, query_path: str) -> tuple[list[int], list[dict[str, Any]]]:
    ok, errors = [], []
    for i, r in enumerate(lib.rows):
        if r["path"] == query_path:
            continue
        if r["status"] == "ok":
            ok.append(i)
        else:
            errors.append({"clip": r["path"], "status": "error", "error": r["error"]})
    return ok, errors


def _signals_for(lib: Library, idx: Sequence[int], qrow: Mapping[str, Any]) -> tuple[
        dict[int, tuple[str, ...]], dict[int, npt.NDArray[np.float64]], list[dict[str, Any]]]:
    """Each candidate's joints with the query and its signal at the query's lengths (errors apart)."""
    qlen = dict(zip(qrow["joints"], qrow["lengths"]))
    by_keep: dict[tuple[str, ...], list[int]] = {}
    for i in idx:
        by_keep.setdefault(_pair_joints(qrow["joints"], lib.rows[i]["joints"]), []).append(i)
    keeps: dict[int, tuple[str, ...]] = {}
    sigs: dict[int, npt.NDArray[np.float64]] = {}
    errors: list[dict[str, Any]] = []
    for keep, members in by_keep.items():
        try:
            got = signals([lib.bones[i] for i in members], [lib.rows[i]["joints"] for i in members],  # type: ignore[misc]
                          [lib.rows[i]["parents"] for i in members], keep, qlen)
        except Exception as exc:  # noqa: BLE001 - as style_distance: the pair is an error entry
            from motionviewer.batch import _error_text

            errors += [{"clip": lib.rows[i]["path"], "status": "error", "error": _error_text(exc)} for i in members]
            continue
        for i, s in zip(members, got):
            keeps[i], sigs[i] = keep, s
    return keeps, sigs, errors


def _hit(lib, i, cost, n_q, sig, keep) -> dict[str, Any]:
    return {"clip": lib.rows[i]["path"], "status": "ok", "error": None,
            "distance_mm": round(_distance_mm(cost, n_q, len(sig), len(keep)), 4), "dtw_cost": float(cost),
            "n_frames": len(sig), "n_joints": len(keep)}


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
        keys and distances); ``stats``: ``candidates``, ``dtw`` (full DTWs run), ``pruned``
        (share of candidates skipped) and the time of each stage in ms.
    """
    t0 = time.perf_counter()
    qrow = _query_row(lib, query)
    idx, errors = _candidates(lib, query)
    if not idx and not errors:
        raise MotionViewerError("no clip to compare with the query")
    qlen = dict(zip(qrow["joints"], qrow["lengths"]))
    keeps, sigs, errs = _signals_for(lib, idx, qrow)
    errors += errs
    qsig = {k: signals([qrow["bones"]], [qrow["joints"]], [qrow["parents"]], k, qlen)[0] for k in set(keeps.values())}
    t1 = time.perf_counter()
    order = list(sigs)
    lb_mm = np.zeros(len(order))
    if prune and top:
        for k in set(keeps.values()):
            sel = [t for t, i in enumerate(order) if keeps[i] == k]
            lb = lower_bounds(qsig[k], [sigs[order[t]] for t in sel])
            n_q = len(qsig[k])
            lb_mm[sel] = [_distance_mm(max(v, 0.0), n_q, len(sigs[order[t]]), len(k)) for v, t in zip(lb, sel)]
    t2 = time.perf_counter()
    hits: list[dict[str, Any]] = []
    kth = np.inf
    for t in np.argsort(lb_mm, kind="stable"):
        if top and len(hits) >= top and lb_mm[t] > kth + MARGIN_MM:
            break  # every later bound is larger still
        i = order[t]
        q = qsig[keeps[i]]
        try:
            cost = _dtw(q, sigs[i], window)
        except Exception as exc:  # noqa: BLE001 - as style_distance: the pair is an error entry
            from motionviewer.batch import _error_text

            errors.append({"clip": lib.rows[i]["path"], "status": "error", "error": _error_text(exc)})
            continue
        hits.append(_hit(lib, i, cost, len(q), sigs[i], keeps[i]))
        if top and len(hits) >= top:
            kth = sorted(h["distance_mm"] for h in hits)[top - 1]
    t3 = time.perf_counter()
    hits.sort(key=lambda r: (r["distance_mm"], r["clip"]))
    for r, h in enumerate(hits, 1):
        h["rank"] = r
    errors.sort(key=lambda e: e["clip"])
    stats = {"candidates": len(order), "dtw": len(hits), "pruned": round(1 - len(hits) / len(order), 4) if order else 0.0,
             "ms": {"signals": round(1e3 * (t1 - t0), 2), "bounds": round(1e3 * (t2 - t1), 2),
                    "dtw": round(1e3 * (t3 - t2), 2)}}
    return (hits[:top] if top else hits), errors, stats


# -- all pairs -----------------------------------------------------------------------------------
def all_pairs_chunk(chunk: Sequence[str], library: str, window: int | None = None) -> list[dict[str, Any]]:
    """Rows ``(a, b, distance_mm, ...)`` for every clip ``a`` of ``chunk`` against every other clip of
    the library (the unit of work sent to a worker; each worker reads the library once)."""
    lib = _library_cached(library, _stamp(library))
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
    todo = [a for a in clips if per_a.get(a, 0) < len(lib.rows) - 1]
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

