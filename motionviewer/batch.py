"""Many pairs at once: the method over a whole collection, on one process, joblib or a Dask cluster.

``motionviewer batch`` and ``motionviewer similar`` are thin layers over this module:

- :func:`expand_clips` turns files, folders, globs and names (``demo:neutral``, ``bandai:`` for a
  whole fetched dataset, ``bandai:walk_*``, ``demo:*``) into a sorted list of clip specs;
- :func:`make_pairs` forms all ordered pairs, every clip against one reference, or the pairs of a
  CSV file;
- :func:`run_pair` runs the whole pipeline on one pair and returns one flat row (every metric of
  ``synth --json``, nested blocks flattened with dots); it never raises: a bad file is a row with
  ``status = "error"`` and the message;
- :func:`execute` maps a function over chunks of work, in this process, on joblib's loky
  processes (``jobs > 1``) or on a Dask distributed cluster (``scheduler="local"`` starts a small
  :class:`~dask.distributed.LocalCluster`, any other value is a scheduler address), yielding
  results as they complete. Nothing here distributes work itself: joblib and Dask do;
- :func:`rank_similar` ranks clips by :func:`style_distance` to a query on the same machinery;
- :class:`ResultStore` makes runs resumable: rows are appended to a journal
  (``OUT.part.jsonl``) as they complete and merged into ``OUT`` (CSV or Parquet) at the end or on
  an interrupt, and a re-run skips the pairs already done.

Opened clips are cached per process (:func:`open_cached`): in an all-pairs run every clip is read
``2 (n - 1)`` times, and reading BVH is most of a pair's cost. Work is chunked by clip A so that a
worker reads each A once per chunk.
"""

from __future__ import annotations

import contextlib
import csv
import fnmatch
import functools
import glob
import hashlib
import json
import logging
import os
import re
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from motionviewer.core import dtw as dtw_mod, dtw_kernel
from motionviewer.core.errors import MotionViewerError
from motionviewer.core.io import SUFFIXES
from motionviewer.core.io.atomic import atomic_path
from motionviewer.core.io.export import result_record, save_motion, to_jsonable
from motionviewer.core.pipeline import Params, Session, canonical_clip
from motionviewer.core.preprocess import flatten, reference_lengths, resample, retarget, split_root
from motionviewer.core.skeleton import CANONICAL_JOINTS
from motionviewer.datasets import DATASETS
from motionviewer.sources import is_named, open_motion

if TYPE_CHECKING:  # for annotations only (imported where used, to keep start-up short)
    from motionviewer.core.motion import Motion

__all__ = ["expand_clips", "make_pairs", "read_pairs_csv", "flatten_record", "run_pair", "run_pairs",
           "execute", "chunked", "ResultStore", "run_batch", "open_cached", "FIRST_COLUMNS", "pose_signal",
           "style_distance", "style_distances", "rank_similar"]

log = logging.getLogger(__name__)

#: columns every results table starts with
FIRST_COLUMNS = ("a", "b", "status", "error")

_GLOB = re.compile(r"[*?\[]")


# -- what to run -------------------------------------------------------------------------------
def _named_collection(spec):
    """Clip names for ``demo:*``, ``bandai:``, ``bandai:walk_*`` or a bare dataset name; None otherwise."""
    name, sep, rest = spec.partition(":")
    key = name.lower()
    if not sep and key not in DATASETS:
        return None
    if sep and rest and not _GLOB.search(rest):
        return None  # one named clip
    pattern = rest or "*"
    if key == "demo":
        # here, not at the top: the walk generator costs about 1.3 s of start-up (it pulls in
        # scipy.interpolate, ndimage and spatial) and only demo:* collections need its style names
        from motionviewer.core.gait import STYLES

        return [f"demo:{s}" for s in STYLES if fnmatch.fnmatchcase(s, pattern)]
    if key in DATASETS:
        return [f"{key}:{c}" for c in sorted(DATASETS[key].clips) if fnmatch.fnmatchcase(c, pattern)]
    return None


def expand_clips(specs: Iterable[str]) -> list[str]:
    """Clip specs from files, folders, globs and names.

    Parameters
    ----------
    specs : iterable of str
        A file (any format :func:`~motionviewer.core.io.load_motion` reads); a folder (its
        ``.bvh`` and ``.amc`` files, not recursive); a glob (``walks/*.bvh``: every readable
        motion file it matches); a name (``demo:neutral``, ``bandai:walk_old_001``); a collection
        (``demo:*``, ``bandai`` or ``bandai:`` for every clip of a dataset, ``bandai:walk_*``).

    Returns
    -------
    list of str
        Files as absolute paths (a Dask worker may run elsewhere), names as given; in the order
        given, each folder or glob sorted, duplicates dropped.

    Raises
    ------
    MotionViewerError
        For a spec that names nothing (a missing file, an empty folder or glob).
    """
    out: list[str] = []
    for spec in specs:
        spec = os.fspath(spec)
        if os.path.isdir(spec):
            found = sorted(os.path.join(spec, f) for f in os.listdir(spec)
                           if os.path.splitext(f)[1].lower() in (".bvh", ".amc"))
            if not found:
                raise MotionViewerError(f"{spec}: the folder holds no .bvh or .amc file")
        elif os.path.exists(spec):
            found = [spec]
        elif (named := _named_collection(spec)) is not None:
            found = named
            if not found:
                raise MotionViewerError(f"{spec}: no clip of that collection matches")
        elif is_named(spec):
            found = [spec]
        elif _GLOB.search(spec):
            # any readable motion file the pattern names (an .asf is a skeleton, read with its .amc)
            found = sorted(p for p in glob.glob(spec) if os.path.splitext(p)[1].lower() in SUFFIXES
                           and not p.lower().endswith(".asf"))
            if not found:
                raise MotionViewerError(f"{spec}: the pattern matches no motion file")
        else:
            raise MotionViewerError(f"{spec}: no such file, folder, pattern or clip name")
        out.extend(os.path.abspath(p) if not is_named(p) else p for p in found)
    return list(dict.fromkeys(out))


def read_pairs_csv(path: str | os.PathLike[str]) -> list[tuple[str, str]]:
    """Pairs ``(a, b)`` from a CSV file of two columns (a header ``a,b`` is optional).

    Relative file paths are taken from the current folder. Raises :class:`MotionViewerError` for an
    unreadable file or a row without two fields.
    """
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if r and any(x.strip() for x in r)]
    except (OSError, UnicodeDecodeError) as exc:
        raise MotionViewerError(f"{path}: cannot read the pairs file: {getattr(exc, 'strerror', None) or exc}") from None
    if rows and [x.strip().lower() for x in rows[0][:2]] == ["a", "b"]:
        rows = rows[1:]
    pairs = []
    for n, row in enumerate(rows, 1):
        if len(row) < 2 or not row[0].strip() or not row[1].strip():
            raise MotionViewerError(f"{path}: row {n} needs two clips a,b, got {','.join(row)!r}")
        pairs.append((expand_clips([row[0].strip()])[0], expand_clips([row[1].strip()])[0]))
    if not pairs:
        raise MotionViewerError(f"{path}: the pairs file lists no pair")
    return pairs


def make_pairs(clips: Sequence[str], reference: str | None = None) -> list[tuple[str, str]]:
    """All ordered pairs of ``clips`` (``a != b``), or ``(reference, c)`` for every other clip.

    The reference is clip A of each pair (its timing and trajectory); each clip is B, the style.
    Returns a list of ``(a, b)`` tuples; raises :class:`MotionViewerError` when there is no pair.
    """
    clips = list(clips)
    if reference is not None:
        pairs = [(reference, c) for c in clips if c != reference]
    else:
        pairs = [(a, b) for a in clips for b in clips if a != b]
    if not pairs:
        raise MotionViewerError(f"no pair to run: {len(clips)} clip(s)" + (" besides the reference" if reference else ""))
    return pairs


# -- one pair ----------------------------------------------------------------------------------
def flatten_record(rec: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A ``synth --json`` record as one flat row.

    Nested dicts become dotted columns (``params.k``, ``timings_ms.decompose``, ``style.<key>``
    for whatever a block holds); lists become JSON text (``energy_share``, ``joints``); the
    ``inputs`` block is dropped (the row's ``a`` and ``b`` say it).
    """
    row = {}
    for key, value in rec.items():
        if not prefix and key == "inputs":
            continue
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            row.update(flatten_record(value, name + "."))
        elif isinstance(value, (list, tuple)):
            row[name] = json.dumps(value, separators=(",", ":"))
        else:
            row[name] = value
    return row


@functools.lru_cache(maxsize=64)
def _open(spec, stamp):  # stamp (mtime, size) invalidates a changed file
    return open_motion(spec)


def open_cached(spec: str) -> Motion:
    """:func:`~motionviewer.sources.open_motion` with a per-process cache (64 clips)."""
    try:
        st = os.stat(spec)
        stamp = (st.st_mtime_ns, st.st_size)
    except OSError:
        stamp = None
    return _open(spec, stamp)


def _error_text(exc) -> str:
    if isinstance(exc, MotionViewerError):
        return str(exc)
    return f"{type(exc).__name__}: {exc}"


def _result_file(save_dir, a, b, fmt):
    def stem(s):
        return re.sub(r"[^A-Za-z0-9_.-]+", "_", s if is_named(s) else os.path.splitext(os.path.basename(s))[0])

    tag = hashlib.sha1(f"{a}\0{b}".encode()).hexdigest()[:6]
    return os.path.join(save_dir, f"{stem(a)}__{stem(b)}_{tag}.{fmt}")


def run_pair(a: str, b: str, params: Mapping[str, Any] | None = None, user_mapping: dict[str, str] | None = None,
             save_dir: str | os.PathLike[str] | None = None, save_format: str = "npz") -> dict[str, Any]:
    """Run the whole method on clips ``a`` and ``b``; one flat row, never an exception.

    Parameters
    ----------
    a, b : str
        Clip specs (files or names).
    params : dict, optional
        :class:`~motionviewer.core.pipeline.Params` fields (a dict so that it pickles to any worker).
    user_mapping : dict, optional
        Joint-mapping overrides for both clips.
    save_dir : str, optional
        Also write the synthesised motion there (``<a>__<b>_<hash>.<save_format>`` and its JSON
        sidecar); the row's ``out`` column names it.
    save_format : {"npz", "bvh", "csv"}

    Returns
    -------
    dict
        ``a``, ``b``, ``status`` (``"ok"`` or ``"error"``), ``error`` (the message or None), then
        :func:`flatten_record` of the ``synth --json`` record (``timings_ms.load`` included).
    """
    t_start = time.perf_counter()
    try:
        ma, mb = open_cached(a), open_cached(b)
        t_load = (time.perf_counter() - t_start) * 1e3
        result = Session(ma, mb, user_mapping=user_mapping).synthesize(Params(**(params or {})).validate())
        rec = result_record(result, {"a": a, "b": b})
        rec["timings_ms"] = {"load": t_load, **rec["timings_ms"]}
        if save_dir:
            rec["out"] = save_motion(result.motion, _result_file(save_dir, a, b, save_format), sidecar=rec)
        rec["timings_ms"]["total"] = (time.perf_counter() - t_start) * 1e3
    except Exception as exc:  # noqa: BLE001 - one bad pair is a row with its error, never a stopped run
        log.debug("pair %s, %s failed", a, b, exc_info=True)
        return {"a": a, "b": b, "status": "error", "error": _error_text(exc)}
    return {"a": a, "b": b, "status": "ok", "error": None, **flatten_record(rec)}


def run_pairs(chunk: Sequence[tuple[str, str]], params: Mapping[str, Any] | None = None,
              user_mapping: dict[str, str] | None = None, save_dir: str | os.PathLike[str] | None = None,
              save_format: str = "npz") -> list[dict[str, Any]]:
    """:func:`run_pair` over a chunk of ``(a, b)`` pairs (the unit of work sent to a worker)."""
    return [run_pair(a, b, params, user_mapping, save_dir, save_format) for a, b in chunk]


# -- where it runs -----------------------------------------------------------------------------
def chunked(items: Iterable[Any], n_workers: int, max_size: int = 16) -> list[list[Any]]:
    """``items`` in consecutive chunks: about 8 per worker for load balance, at most ``max_size``
    each so that the progress bar moves and an interrupt loses little."""
    items = list(items)
    size = max(1, min(max_size, len(items) // max(1, 8 * n_workers)))
    return [items[i:i + size] for i in range(0, len(items), size)]


@contextlib.contextmanager
def _dask_client(scheduler, n_workers):
    try:  # only with --scheduler: dask.distributed costs 1-2.4 s of start-up
        from dask.distributed import Client, LocalCluster
    except ImportError:  # the `cluster` extra (the CLI checks it before it starts; this is for the API)
        raise MotionViewerError('--scheduler needs a Dask cluster (dask.distributed is not installed): '
                                'pip install "motionviewer[cluster]"') from None
    if scheduler == "local":
        # processes, one thread each: the method holds the GIL in places and limits BLAS to one thread
        # no dashboard (no fixed port to collide on, no bokeh needed); its INFO chatter off unless -v
        if not log.isEnabledFor(logging.INFO):
            logging.getLogger("distributed").setLevel(logging.WARNING)
        cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                               scheduler_kwargs={"dashboard": False}, dashboard_address=None,
                               silence_logs=logging.ERROR)
        with cluster, Client(cluster) as client:
            yield client
        return
    try:
        client = Client(scheduler, timeout="5s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise MotionViewerError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
    with client:
        yield client


def _dask_map(client, func, chunks, kwargs):
    """Submit chunks as earlier ones complete, a few per worker in flight: a run of millions of
    pairs must not hold a future per chunk on the client."""
    from dask.distributed import as_completed  # imported by _dask_client already (1-2.4 s the first time)

    n_workers = max(1, len(client.scheduler_info().get("workers", {})))
    todo = iter(chunks)
    futures = {}

    def submit():
        for c in todo:
            fut = client.submit(func, c, pure=False, **kwargs)
            futures[fut] = c
            return fut
        return None

    ac = as_completed([f for f in (submit() for _ in range(4 * n_workers)) if f is not None])
    for fut in ac:
        chunk = futures.pop(fut)
        try:
            yield chunk, fut.result()
        except Exception as exc:  # noqa: BLE001 - a lost worker fails its chunk only
            yield chunk, exc
        nxt = submit()
        if nxt is not None:
            ac.add(nxt)


def execute(func: Callable[..., Any], chunks: Sequence[Any], *, jobs: int = 1, scheduler: str | None = None,
            **kwargs: Any) -> Iterator[tuple[Any, Any]]:
    """``func(chunk, **kwargs)`` for every chunk, yielding ``(chunk, result)`` as each completes.

    Parameters
    ----------
    func : callable
        A module-level function (it is pickled by reference to the workers).
    chunks : list
    jobs : int
        Local processes (joblib's loky backend when > 1; in this process when 1); with
        ``scheduler="local"``, the number of Dask workers.
    scheduler : str, optional
        ``"local"`` for a small local Dask cluster, or a Dask scheduler address
        (``tcp://host:8786``): the cluster's workers must reach the same files and datasets.

    Yields
    ------
    (chunk, result)
        In completion order. A chunk whose worker died yields the exception as its result.
    """
    if scheduler:
        with _dask_client(scheduler, max(1, jobs)) as client:
            yield from _dask_map(client, func, chunks, kwargs)
        return
    if jobs == 1:
        for c in chunks:
            yield c, func(c, **kwargs)
        return
    from joblib import Parallel, delayed  # only for --jobs > 1: joblib costs about 0.3 s of start-up

    tasks = (delayed(func)(c, **kwargs) for c in chunks)
    # joblib yields results only, in completion order: each result carries its own pair names
    for res in Parallel(n_jobs=jobs, return_as="generator_unordered")(tasks):
        yield None, res


# -- where results go --------------------------------------------------------------------------
def _same(old, new) -> bool:
    old = "" if old is None else old
    new = "" if new is None else new
    if str(old) == str(new):
        return True
    try:
        return float(old) == float(new)
    except (TypeError, ValueError):
        return str(old).lower() == str(new).lower()  # CSV's "True" against JSON's true


class ResultStore:
    """The results table ``out`` (``.csv`` or ``.parquet``), resumable.

    Rows already in ``out`` (or in the journal ``out.part.jsonl`` a crashed run left) are loaded;
    :meth:`done` is the set of pairs with ``status == "ok"`` (errors are tried again).
    :meth:`add` appends a row to the journal at once (flushed, so a crash keeps it);
    :meth:`close` writes the merged table atomically and removes the journal.

    Raises
    ------
    MotionViewerError
        For another suffix, an unreadable table, or one made with other parameters (a resumed
        table must hold one experiment).
    """

    def __init__(self, out: str | os.PathLike[str], params: Mapping[str, Any] | None = None,
                 resume: bool = True) -> None:
        self.out = os.fspath(out)
        self.format = os.path.splitext(self.out)[1].lower().lstrip(".")
        if self.format not in ("csv", "parquet"):
            raise MotionViewerError(f"{self.out}: the results file must end in .csv or .parquet")
        if self.format == "parquet":
            try:  # said before the run, not after hours of work when the table is written (0.3 s)
                import pyarrow  # noqa: F401
            except ImportError:
                raise MotionViewerError(f"{self.out}: Parquet tables need pyarrow: pip install "
                                        "'motionviewer[parquet]' (or write a .csv)") from None
        self.journal = self.out + ".part.jsonl"
        self.rows = {}
        if resume:
            for row in self._read_table() + self._read_journal():
                self.rows[(row.get("a"), row.get("b"))] = row
        elif os.path.exists(self.journal):
            os.unlink(self.journal)
        if params:
            self._check_params(params)
        self._fh: TextIO | None = None  # the journal, opened at the first row

    def _read_table(self):
        if not os.path.exists(self.out):
            return []
        try:
            if self.format == "csv":
                with open(self.out, newline="", encoding="utf-8") as fh:
                    return [{k: (v if v != "" else None) for k, v in r.items()} for r in csv.DictReader(fh)]
            import pyarrow.parquet as pq  # only for .parquet tables: about 0.3 s of start-up

            return pq.read_table(self.out).to_pylist()
        except Exception as exc:  # noqa: BLE001 - any reader error is one message about this file
            raise MotionViewerError(f"{self.out}: cannot read the existing results ({_error_text(exc)}); "
                                    "move it away or pass --no-resume") from None

    def _read_journal(self):
        rows = []
        if os.path.exists(self.journal):
            with open(self.journal, encoding="utf-8") as fh:
                for line in fh:
                    with contextlib.suppress(json.JSONDecodeError):  # a line cut by a crash
                        rows.append(json.loads(line))
        return rows

    def _check_params(self, params):
        flat = flatten_record({"params": params})
        for row in self.rows.values():
            if row.get("status") != "ok":
                continue
            diff = [k for k, v in flat.items() if k in row and not _same(row[k], v)]
            if diff:
                k = diff[0]
                raise MotionViewerError(
                    f"{self.out} holds results made with other parameters ({k} {row[k]} here, {flat[k]} now); "
                    "choose another --out, or --no-resume to start it again")
            return

    def done(self) -> set:
        return {k for k, r in self.rows.items() if r.get("status") == "ok"}

    def add(self, row: dict) -> None:
        row = to_jsonable(row)
        self.rows[(row["a"], row["b"])] = row
        if self._fh is None:
            self._fh = open(self.journal, "a", encoding="utf-8")  # noqa: SIM115 - kept open for the run
        self._fh.write(json.dumps(row) + "\n")
        self._fh.flush()

    def columns(self) -> list:
        cols = dict.fromkeys(FIRST_COLUMNS)
        for row in self.rows.values():
            cols.update(dict.fromkeys(row))
        return list(cols)

    def close(self) -> None:
        """Write the table (atomically) and remove the journal."""
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        cols = self.columns()
        rows = [self.rows[k] for k in sorted(self.rows, key=lambda k: (str(k[0]), str(k[1])))]
        with atomic_path(self.out) as tmp:
            if self.format == "csv":
                with open(tmp, "w", newline="", encoding="utf-8") as fh:
                    w = csv.DictWriter(fh, fieldnames=cols, restval="")
                    w.writeheader()
                    w.writerows({k: ("" if v is None else v) for k, v in r.items()} for r in rows)
            else:
                _write_parquet(tmp, rows, cols)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.journal)


def _write_parquet(path, rows, cols):
    import pyarrow as pa  # only for .parquet tables: about 0.3 s of start-up
    import pyarrow.parquet as pq

    data = {}
    for c in cols:
        values = [r.get(c) for r in rows]
        try:
            data[c] = pa.array(values)
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            # a column mixing types (a resumed CSV's text and new numbers): text, faithfully
            data[c] = pa.array([None if v is None else str(v) for v in values], type=pa.string())
    pq.write_table(pa.table(data), path)


# -- the whole run -----------------------------------------------------------------------------
def run_batch(pairs: Sequence[tuple[str, str]], out: str | os.PathLike[str], *,
              params: Mapping[str, Any] | None = None, user_mapping: dict[str, str] | None = None, jobs: int = 1,
              scheduler: str | None = None, save_dir: str | os.PathLike[str] | None = None, save_format: str = "npz",
              resume: bool = True, progress: bool = True) -> dict[str, Any]:
    """Run every pair, writing one row each to ``out``; resumable.

    Parameters
    ----------
    pairs : list of (str, str)
    out : str
        ``.csv`` or ``.parquet``.
    params : dict, optional
        :class:`~motionviewer.core.pipeline.Params` fields.
    jobs, scheduler
        See :func:`execute`.
    save_dir, save_format
        See :func:`run_pair`.
    resume : bool
        Skip the pairs already ``ok`` in ``out`` (False starts the table again).
    progress : bool
        A tqdm progress bar on stderr.

    Returns
    -------
    dict
        ``n_pairs``, ``skipped`` (already done), ``ran``, ``ok``, ``errors`` (this run),
        ``seconds``, ``pairs_per_s``, ``out``.
    """
    store = ResultStore(out, params, resume)
    if save_dir:
        os.makedirs(save_dir, exist_ok=True)
    done = store.done()
    todo = sorted(p for p in dict.fromkeys(map(tuple, pairs)) if p not in done)
    chunks = chunked(todo, max(jobs, 1))
    t0 = time.perf_counter()
    n_ok = n_err = 0
    # nothing to do (a fully resumed batch): no bar, which drew "0pair" once when made and once when closed
    bar = tqdm(total=len(todo), unit="pair", disable=not progress or not todo, dynamic_ncols=True)
    try:
        kw = {"params": params, "user_mapping": user_mapping, "save_dir": save_dir, "save_format": save_format}
        for chunk, result in execute(run_pairs, chunks, jobs=jobs, scheduler=scheduler, **kw):
            if isinstance(result, BaseException):
                result = [{"a": a, "b": b, "status": "error", "error": f"worker failed: {_error_text(result)}"}
                          for a, b in chunk]
            for row in result:
                store.add(row)
                n_ok += row["status"] == "ok"
                n_err += row["status"] != "ok"
            bar.update(len(result))
    finally:
        bar.close()
        store.close()
    dt = time.perf_counter() - t0
    n_pairs = len(set(map(tuple, pairs)))
    return {"n_pairs": n_pairs, "skipped": n_pairs - len(todo), "ran": len(todo),
            "ok": n_ok, "errors": n_err, "seconds": round(dt, 3),
            "pairs_per_s": round((n_ok + n_err) / dt, 3) if dt > 0 else None, "out": store.out}


# -- style search ------------------------------------------------------------------------------
@functools.lru_cache(maxsize=8)
def _canonical_cached(spec, user_key):
    return canonical_clip(open_cached(spec), dict(user_key) if user_key else None)


def pose_signal(motion: Motion, joints: Sequence[str], lengths: npt.NDArray[np.float64],
                fps: float = 30.0) -> npt.NDArray[np.float64]:
    """The signal ``similar`` compares: root-relative, heading-free joint positions.

    Parameters
    ----------
    motion : Motion
        A canonical clip.
    joints : sequence of str
        Canonical joints to keep (both clips' common ones).
    lengths : ndarray, shape (len(joints),)
        Bone lengths both clips are retargeted to (the query's), so that body size is not style.
    fps : float

    Returns
    -------
    ndarray, shape (n_frames, 3 * len(joints))
    """
    local, _ = split_root(resample(retarget(motion.subset(joints), lengths), fps))
    return flatten(local)


def style_distance(query: str, clip: str, user_mapping: dict[str, str] | None = None,
                   window: int | None = None) -> dict[str, Any]:
    """DTW style distance of ``clip`` to ``query`` (both specs); never raises.

    Both clips are mapped to the canonical skeleton, kept to their common joints, retargeted to
    the query's bone lengths, resampled to 30 fps and freed of root translation and heading; DTW
    (squared Euclidean local cost) aligns the two pose signals, so that speed and phase do not
    count, and what is left is how the poses differ. The distance is
    ``1000 * sqrt(cost / ((F_q + F_c) * n_joints))``: an RMS joint distance in millimetres per
    path step (the path has between ``max(F_q, F_c)`` and ``F_q + F_c - 1`` steps).

    Returns
    -------
    dict
        ``clip``, ``status``, ``error``, ``distance_mm``, ``dtw_cost``, ``n_frames``,
        ``n_joints``.
    """
    try:
        user_key = tuple(sorted(user_mapping.items())) if user_mapping else None
        q = _canonical_cached(query, user_key)
        c = _canonical_cached(clip, user_key)
        joints = [n for n in CANONICAL_JOINTS if n in q.joint_names and n in c.joint_names]
        lengths = reference_lengths(q.subset(joints))
        sq, sc = pose_signal(q, joints, lengths), pose_signal(c, joints, lengths)
        # the cost-only kernel needs no direction matrix: O(F) memory, about twice as fast
        cost = dtw_kernel.dtw_cost(sq, sc, window) if dtw_kernel.available() else dtw_mod.align(sq, sc, window).cost
        dist = 1000.0 * float(np.sqrt(cost / ((len(sq) + len(sc)) * len(joints))))
    except Exception as exc:  # noqa: BLE001 - one bad clip is an error entry, never a stopped search
        log.debug("similar %s, %s failed", query, clip, exc_info=True)
        return {"clip": clip, "status": "error", "error": _error_text(exc)}
    return {"clip": clip, "status": "ok", "error": None, "distance_mm": round(dist, 4), "dtw_cost": float(cost),
            "n_frames": len(sc), "n_joints": len(joints)}


def style_distances(chunk: Sequence[str], query: str, user_mapping: dict[str, str] | None = None,
                    window: int | None = None) -> list[dict[str, Any]]:
    """:func:`style_distance` of each clip of ``chunk`` to ``query`` (the unit of work sent to a worker)."""
    return [style_distance(query, c, user_mapping, window) for c in chunk]


def rank_similar(query: str, clips: Sequence[str], *, top: int | None = None,
                 user_mapping: dict[str, str] | None = None, window: int | None = None, jobs: int = 1,
                 scheduler: str | None = None,
                 progress: bool = True) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Rank ``clips`` by :func:`style_distance` to ``query``, nearest first.

    Returns
    -------
    (list of dict, list of dict)
        The ``top`` nearest (all when None), each with its ``rank`` (1-based); and the clips that
        failed, with their errors. The query itself is left out of ``clips``.
    """
    clips = [c for c in dict.fromkeys(clips) if c != query]
    if not clips:
        raise MotionViewerError("no clip to compare with the query")
    rows = []
    with tqdm(total=len(clips), unit="clip", disable=not progress, dynamic_ncols=True) as bar:
        kw = {"query": query, "user_mapping": user_mapping, "window": window}
        for chunk, result in execute(style_distances, chunked(clips, max(jobs, 1)), jobs=jobs, scheduler=scheduler, **kw):
            if isinstance(result, BaseException):
                result = [{"clip": c, "status": "error", "error": f"worker failed: {_error_text(result)}"} for c in chunk]
            rows.extend(result)
            bar.update(len(result))
    ok = sorted((r for r in rows if r["status"] == "ok"), key=lambda r: (r["distance_mm"], r["clip"]))
    for i, r in enumerate(ok, 1):
        r["rank"] = i
    return ok[:top] if top else ok, [r for r in rows if r["status"] != "ok"]
