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

import collections
import contextlib
import csv
import fnmatch
import functools
import glob
import hashlib
import io
import json
import logging
import os
import re
import reprlib
import signal
import stat
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np
import numpy.typing as npt
from tqdm import tqdm

from motionviewer.core import dtw as dtw_mod, dtw_kernel
from motionviewer.core.errors import MotionFormatError, MotionViewerError
from motionviewer.core.io import SUFFIXES
from motionviewer.core.io.atomic import atomic_path
from motionviewer.core.io.files import check_regular_file, loads_json, read_text_file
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
           "style_distance", "style_distances", "rank_similar", "usable_cpus", "PairTimeout", "DEFAULT_PAIR_TIMEOUT"]

log = logging.getLogger(__name__)

#: columns every results table starts with
FIRST_COLUMNS = ("a", "b", "status", "error")
#: seconds one pair may take (``--pair-timeout``): a real pair takes well under a second to a few
#: seconds, so this only stops a hostile or pathological clip from holding a whole dataset
DEFAULT_PAIR_TIMEOUT = 300.0
#: a pairs file larger than this is not read (10 million pairs of 100-character paths)
MAX_PAIRS_BYTES = 2**31
#: a journal row longer than this is no row of ours (a row is 1-3 KB)
MAX_ROW_BYTES = 2**20
#: seconds a worker may take beyond its pairs' limits before it is stopped from outside (its own
#: start-up: importing the method takes about a second, more on a loaded machine)
_GRACE_SECONDS = 60.0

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
    # a regular file of bounded size (a FIFO blocked, /dev/zero filled the memory), one line per fault
    text = read_text_file(path, "pairs (CSV)", MAX_PAIRS_BYTES)
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        rows = [r for r in reader if r and any(x.strip() for x in r)]
    except csv.Error as exc:  # e.g. a field over csv's field size limit
        raise MotionViewerError(f"{path}:{reader.line_num}: not a readable pairs file: {exc}") from None
    if rows and [x.strip().lower() for x in rows[0][:2]] == ["a", "b"]:
        rows = rows[1:]
    pairs = []
    for n, row in enumerate(rows, 1):
        if len(row) < 2 or not row[0].strip() or not row[1].strip():
            raise MotionViewerError(f"{path}: row {n} needs two clips a,b, got {reprlib.repr(','.join(row))}")
        bad = next((x for x in row[:2] if not x.strip().isprintable()), None)
        if bad is not None:  # a quoted newline or escape code: no clip name, and a message of many lines
            raise MotionViewerError(f"{path}: row {n}: clip {reprlib.repr(bad.strip())} holds control characters")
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


class PairTimeout(MotionViewerError):
    """A pair (or a ``similar`` clip) ran longer than its time limit."""


@contextlib.contextmanager
def time_limit(seconds: float | None, what: str, error: type[BaseException] = PairTimeout) -> Iterator[None]:
    """Raise ``error`` (:class:`PairTimeout`) in the block after ``seconds`` (SIGALRM; only in a
    process's main thread, which runs the pairs of ``--jobs 1`` and of each local worker;
    elsewhere, as in a Dask worker's threads, no limit). A timer already running
    (pytest-timeout's) is put back."""
    if not seconds or threading.current_thread() is not threading.main_thread() or not hasattr(signal, "setitimer"):
        yield
        return

    def on_alarm(signum, frame):
        raise error(f"{what} took longer than the {seconds:g} s time limit (--pair-timeout)")

    old_handler = signal.signal(signal.SIGALRM, on_alarm)
    old_left, _ = signal.setitimer(signal.ITIMER_REAL, seconds)
    start = time.monotonic()
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old_handler)
        if old_left:
            signal.setitimer(signal.ITIMER_REAL, max(1e-3, old_left - (time.monotonic() - start)))


def run_pair(a: str, b: str, params: Mapping[str, Any] | None = None, user_mapping: dict[str, str] | None = None,
             save_dir: str | os.PathLike[str] | None = None, save_format: str = "npz",
             timeout: float | None = None) -> dict[str, Any]:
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
    timeout : float, optional
        Seconds the pair may take (see :func:`time_limit`); past it the row is an error.

    Returns
    -------
    dict
        ``a``, ``b``, ``status`` (``"ok"`` or ``"error"``), ``error`` (the message or None), then
        :func:`flatten_record` of the ``synth --json`` record (``timings_ms.load`` included).
    """
    t_start = time.perf_counter()
    try:
        with time_limit(timeout, "the pair"):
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
              save_format: str = "npz", timeout: float | None = None) -> list[dict[str, Any]]:
    """:func:`run_pair` over a chunk of ``(a, b)`` pairs (the unit of work sent to a worker)."""
    return [run_pair(a, b, params, user_mapping, save_dir, save_format, timeout) for a, b in chunk]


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
    if not re.fullmatch(r"(tcp|tls)://[^\s/]+|[^\s/:]+:\d+", scheduler):
        # ucx://, inproc:// ... raised TypeError deep in distributed; a clear line instead
        raise MotionViewerError(f"--scheduler {scheduler!r}: give 'local' or a scheduler address "
                                "(tcp://host:8786, tls://host:8786 or host:8786)")
    try:
        client = Client(scheduler, timeout="5s")
    except Exception as exc:  # noqa: BLE001 - whatever the far end does, one line (it is not ours)
        raise MotionViewerError(f"cannot reach the Dask scheduler at {scheduler}: {_error_text(exc)}") from None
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
        Local processes (pebble's process pool when > 1, see :func:`_local_map`; in this process
        when 1); with ``scheduler="local"``, the number of Dask workers. Clamped to
        :func:`usable_cpus`.
    scheduler : str, optional
        ``"local"`` for a small local Dask cluster, or a Dask scheduler address
        (``tcp://host:8786``): the cluster's workers must reach the same files and datasets.

    Yields
    ------
    (chunk, result)
        In completion order. A chunk whose worker died yields the exception as its result (on
        local workers, a chunk of one item: see :func:`_local_map`); ``kwargs["timeout"]``, when
        given, is also the per-item limit local workers are held to from outside.
    """
    jobs = max(1, min(jobs, usable_cpus()))
    if scheduler:
        try:
            with _dask_client(scheduler, jobs) as client:
                yield from _dask_map(client, func, chunks, kwargs)
        except MotionViewerError:
            raise
        except Exception as exc:  # noqa: BLE001 - a scheduler that answers nonsense: one line, not a traceback
            raise MotionViewerError(f"the Dask scheduler at {scheduler} failed: {_error_text(exc)}") from None
        return
    if jobs == 1:
        for c in chunks:
            yield c, func(c, **kwargs)
        return
    yield from _local_map(func, chunks, jobs, kwargs.get("timeout"), kwargs)


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity mask where the system tells it): ``--jobs`` is
    clamped to it, since more workers than CPUs only thrash (``--jobs 100000`` forked a
    thousand processes)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def _lost(exc, timeout) -> str:
    """Why a worker gave no result, for the rows of the pairs it held."""
    import pebble

    if isinstance(exc, pebble.ProcessExpired):
        code = exc.exitcode
        how = f"killed by {signal.Signals(-code).name}" if code is not None and code < 0 and -code in signal.valid_signals() else f"exit status {code}"
        return f"the worker running it died ({how})"
    return f"the worker running it was stopped after the {timeout:g} s time limit (--pair-timeout)"


def _local_map(func, chunks, jobs, timeout, kwargs):
    """``execute`` on ``jobs`` local worker processes (pebble's ProcessPool).

    Why pebble, not joblib's loky (used before): when a worker dies (a segfault in a reader, the
    OOM killer) loky breaks the whole pool and every pending result is lost (a batch of 12 pairs
    wrote 0 rows); pebble fails only the task that worker held, starts a new worker, and stops a
    task past its time limit. A chunk that dies or overruns is run again one item at a time, so
    that only the item that kills its worker is lost (as an error row saying how).
    """
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, wait
    from concurrent.futures import TimeoutError as FutureTimeout

    import pebble  # only for --jobs > 1

    todo = collections.deque(chunks)
    running: dict[Any, Any] = {}
    # forkserver: workers forked from a clean server, not from this process and its threads
    pool = pebble.ProcessPool(max_workers=jobs, context=multiprocessing.get_context("forkserver"))
    try:
        while todo or running:
            while todo and len(running) < 4 * jobs:  # a few in flight: no future per chunk of a huge run
                c = todo.popleft()
                limit = None if timeout is None else timeout * len(c) + _GRACE_SECONDS
                running[pool.schedule(func, args=(c,), kwargs=kwargs, timeout=limit)] = c
            done, _ = wait(list(running), return_when=FIRST_COMPLETED)
            for fut in done:
                c = running.pop(fut)
                try:
                    res = fut.result()
                except (pebble.ProcessExpired, FutureTimeout) as exc:
                    if len(c) > 1:  # which item did it? each again on its own
                        todo.extendleft([x] for x in reversed(c))
                        continue
                    res = MotionViewerError(_lost(exc, timeout))
                except Exception as exc:  # noqa: BLE001 - a chunk that failed otherwise fails alone
                    res = exc
                yield c, res
    finally:
        pool.stop()
        pool.join()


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
        # the journal, opened and locked first: one writer per table (two runs on one --out both
        # exited 0 and the table kept 15 of their 30 rows)
        self._fh: TextIO | None = _open_locked(self.journal, self.out)
        try:
            self.rows = {}
            if resume:
                for row in self._read_table() + self._read_journal():
                    self.rows[(row.get("a"), row.get("b"))] = row
            else:
                self._fh.truncate(0)
            if params:
                self._check_params(params)
        except BaseException:
            self._release(remove_empty=True)
            raise

    def _release(self, remove_empty: bool = False) -> None:
        """Close the journal (which unlocks it); first remove it if it is empty and asked to (a run
        refused at its start leaves nothing behind). Removed while still locked, so that a run
        waiting on the old file sees it is gone (see :func:`_open_locked`)."""
        if self._fh is None:
            return
        if remove_empty and os.fstat(self._fh.fileno()).st_size == 0:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(self.journal)
        self._fh.close()
        self._fh = None

    def _read_table(self):
        if not os.path.lexists(self.out):
            return []
        check_regular_file(self.out, "results table")  # a FIFO as --out blocked the read for ever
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
        """The rows of the journal (already open and locked). A line that is not JSON is one a
        crash cut short, and skipped; one that is JSON but not a row of ours (``[1, 2]``, 100,000
        levels deep, a 1e400) is refused, naming the line."""
        assert self._fh is not None
        rows = []
        self._fh.seek(0)
        for n, line in enumerate(iter(functools.partial(self._fh.readline, MAX_ROW_BYTES + 1), ""), 1):
            if len(line) > MAX_ROW_BYTES:
                self._bad_journal(n, f"a line of more than {MAX_ROW_BYTES} characters")
            try:
                row = loads_json(line, None, "JSON")
            except MotionFormatError as exc:
                if exc.message.startswith("not valid JSON"):
                    continue  # a line cut by a crash
                self._bad_journal(n, exc.message)
            if not isinstance(row, dict) or not isinstance(row.get("a"), str) or not isinstance(row.get("b"), str):
                self._bad_journal(n, "not a row (an object with clips a and b)")
            rows.append(row)
        return rows

    def _bad_journal(self, n, why):
        raise MotionViewerError(f"{self.journal}:{n}: {why}; move the journal away or pass --no-resume")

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
            raise MotionViewerError(f"{self.out}: the results table is closed")
        self._fh.write(json.dumps(row) + "\n")
        self._fh.flush()

    def columns(self) -> list:
        cols = dict.fromkeys(FIRST_COLUMNS)
        for row in self.rows.values():
            cols.update(dict.fromkeys(row))
        return list(cols)

    def close(self) -> None:
        """Write the table (atomically) and remove the journal (still locked: see :meth:`_release`)."""
        if self._fh is None:
            return
        self._fh.flush()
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
        self._release()


def _open_locked(journal: str, out: str) -> TextIO:
    """The journal opened for appending (created if need be) and locked for this run alone.

    Raises
    ------
    MotionViewerError
        When it is not a regular file (a FIFO blocked the run for ever) or another run holds it.
    """
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows: no advisory locks through fcntl; unlocked
        fcntl = None  # type: ignore[assignment]
    while True:
        try:  # non-blocking open: a FIFO there must not wait for a writer
            fd = os.open(journal, os.O_RDWR | os.O_CREAT | os.O_APPEND | getattr(os, "O_NONBLOCK", 0)
                         | getattr(os, "O_CLOEXEC", 0), 0o644)
        except OSError as exc:
            raise MotionViewerError(f"{journal}: cannot open the run's journal: {exc.strerror or exc}") from None
        try:
            st = os.fstat(fd)
            if not stat.S_ISREG(st.st_mode):
                raise MotionViewerError(f"{journal}: the run's journal is not a regular file (a pipe, socket or "
                                        "device); move it away")
            if getattr(os, "O_NONBLOCK", 0):
                os.set_blocking(fd, True)
            if fcntl is not None:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    raise MotionViewerError(f"{out}: another batch run is writing this table; wait for it to "
                                            "finish or choose another --out") from None
                try:  # the run we waited on may have removed the file we opened: lock the new one
                    now = os.stat(journal)
                    same = (now.st_dev, now.st_ino) == (st.st_dev, st.st_ino)
                except FileNotFoundError:
                    same = False
                if not same:
                    os.close(fd)
                    continue
            return open(fd, "a+", encoding="utf-8", closefd=True)  # noqa: SIM115 - kept open (and locked) for the run
        except BaseException:
            with contextlib.suppress(OSError):
                os.close(fd)
            raise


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
              resume: bool = True, progress: bool = True,
              pair_timeout: float | None = DEFAULT_PAIR_TIMEOUT) -> dict[str, Any]:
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
    pair_timeout : float, optional
        Seconds one pair may take; past it the pair is an error row (None: no limit).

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
        kw = {"params": params, "user_mapping": user_mapping, "save_dir": save_dir, "save_format": save_format,
              "timeout": pair_timeout}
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
                   window: int | None = None, timeout: float | None = None) -> dict[str, Any]:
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
        with time_limit(timeout, "the clip"):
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
                    window: int | None = None, timeout: float | None = None) -> list[dict[str, Any]]:
    """:func:`style_distance` of each clip of ``chunk`` to ``query`` (the unit of work sent to a worker)."""
    return [style_distance(query, c, user_mapping, window, timeout) for c in chunk]


def rank_similar(query: str, clips: Sequence[str], *, top: int | None = None,
                 user_mapping: dict[str, str] | None = None, window: int | None = None, jobs: int = 1,
                 scheduler: str | None = None, progress: bool = True,
                 timeout: float | None = DEFAULT_PAIR_TIMEOUT) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Rank ``clips`` by :func:`style_distance` to ``query``, nearest first.

    Returns
    -------
    (list of dict, list of dict)
        The ``top`` nearest (all when None), each with its ``rank`` (1-based); and the clips that
        failed, with their errors. The query itself is left out of ``clips``.

    Raises
    ------
    MotionViewerError
        When the query itself cannot be read or mapped (it was every candidate "skipped", exit 0).
    """
    clips = [c for c in dict.fromkeys(clips) if c != query]
    if not clips:
        raise MotionViewerError("no clip to compare with the query")
    try:
        with time_limit(timeout, "the query"):
            _canonical_cached(query, tuple(sorted(user_mapping.items())) if user_mapping else None)
    except MotionViewerError as exc:
        text = str(exc)
        raise MotionViewerError(text if query in text else f"the query {query}: {text}") from None
    rows = []
    with tqdm(total=len(clips), unit="clip", disable=not progress, dynamic_ncols=True) as bar:
        kw = {"query": query, "user_mapping": user_mapping, "window": window, "timeout": timeout}
        for chunk, result in execute(style_distances, chunked(clips, max(jobs, 1)), jobs=jobs, scheduler=scheduler, **kw):
            if isinstance(result, BaseException):
                result = [{"clip": c, "status": "error", "error": f"worker failed: {_error_text(result)}"} for c in chunk]
            rows.extend(result)
            bar.update(len(result))
    ok = sorted((r for r in rows if r["status"] == "ok"), key=lambda r: (r["distance_mm"], r["clip"]))
    for i, r in enumerate(ok, 1):
        r["rank"] = i
    return ok[:top] if top else ok, [r for r in rows if r["status"] != "ok"]
