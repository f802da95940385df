"""Exact DTW near the machine's limit: anti-diagonal order, one byte per cell, no JIT.

The DTW is :mod:`motionviewer.core.dtw`'s: squared Euclidean local cost over the signal's
dimensions, steps ``(i-1, j-1)``, ``(i-1, j)``, ``(i, j-1)`` with unit weights, the same
Sakoe-Chiba window, and on the way back ties broken diagonal, then up, then left, so the path is
the numpy oracle's (:func:`~motionviewer.core.dtw.dtw_numpy`) on every input tested, ties included
(dtaidistance's C code breaks ties its own way: 53 of 1,000 integer-valued pairs differ).

How it is fast (``benchmarks/dtw.py`` measures it): cells on one anti-diagonal ``i + j = k`` are
independent, so the C loop over a diagonal has no carried dependency and is vectorised (AVX2 where
the CPU has it, picked at load time); a row-by-row loop is bound by the latency of ``D[i][j-1]``.
The path needs one ``uint8`` direction per cell of the band (``n * m`` bytes without a window,
against 8 for a float64 cost matrix) and three diagonals of costs; :func:`dtw_cost` keeps only the
diagonals (``O(n + m)`` memory) for search.

Why a compiled extension (``motionviewer/core/_dtw.c``, built by ``pip install``): it imports in
about a millisecond in a fresh process, where numba costs ~0.5 s of import and JIT or cache
loading per process (and ~200 MB installed). Every buffer is allocated here by numpy after a
size check, so the C code never allocates: too large a problem is a :class:`MotionViewerError`
naming the sizes and the memory needed, never a killed process. Where the extension was not built
(a checkout used without ``pip install``), :func:`available` is False and
:mod:`motionviewer.core.dtw` falls back to its numpy oracle (same paths, ~30x slower).
"""

from __future__ import annotations

import os
import threading

import numpy as np
import numpy.typing as npt

from motionviewer.core.errors import MotionViewerError, ParameterError

__all__ = ["dtw_path", "dtw_cost", "available", "memory_needed", "band", "release", "KEEP_BYTES"]

try:
    from motionviewer.core import _dtw
except ImportError:  # not built: see the module docstring
    _dtw = None  # type: ignore[assignment]  # callers check available() / _dtw is None first

#: refuse problems whose buffers would need more than this share of the available memory
MEMORY_SHARE = 0.8

#: direction buffers up to this size are kept for the next call of the same thread: on this
#: machine (a VM) the first touch of fresh pages costs 1.4-3.5 ns per byte, more than the whole
#: DTW (0.7-1.4 ns per cell) when the buffer is reused (benchmarks/dtw.py)
KEEP_BYTES = 256 * 2**20

_scratch = threading.local()  # per thread: the viewer aligns in a worker thread, Dask in several


def _directions(cells):
    """A uint8 buffer of ``cells`` bytes, the thread's kept one when it is large enough."""
    buf = getattr(_scratch, "dirs", None)
    if buf is not None and len(buf) >= cells:
        return buf[:cells]
    buf = np.empty(cells, np.uint8)
    _scratch.dirs = buf if cells <= KEEP_BYTES else None
    return buf


def release() -> None:
    """Free this thread's kept direction buffer (see :data:`KEEP_BYTES`)."""
    _scratch.dirs = None


def available() -> bool:
    """True when the compiled kernel is importable."""
    return _dtw is not None


def band(n: int, m: int, window: int | None = None) -> tuple[int, int]:
    """The window as a band of ``j - i``: ``(lo, hi)`` inclusive.

    The Sakoe-Chiba half-width ``window`` is measured from the diagonal extended by the length
    difference (dtaidistance's definition, and :func:`~motionviewer.core.dtw.dtw_numpy`'s): row
    ``i`` may match ``j`` in ``[i - max(0, n - m) - window + 1, i + max(0, m - n) + window - 1]``.
    """
    if window is None:
        return -(n - 1), m - 1
    w = int(window)
    return -(max(0, n - m) + w - 1), max(0, m - n) + w - 1


def _diagonals(n, m, lo_d, hi_d):
    k = np.arange(n + m - 1, dtype=np.int64)
    ilo = np.maximum(np.maximum(0, k - (m - 1)), -((hi_d - k) // 2))  # ceil((k - hi_d) / 2)
    ihi = np.minimum(np.minimum(n - 1, k), (k - lo_d) // 2)
    count = np.maximum(ihi - ilo + 1, 0)
    off = np.zeros_like(k)
    np.cumsum(count[:-1], out=off[1:])
    return ilo, ihi, off, int(count.sum())


def memory_needed(n: int, m: int, d: int = 1, window: int | None = None, path: bool = True) -> int:
    """Bytes the kernel allocates for ``n x m`` frames of ``d`` dimensions (directions, diagonals,
    the transposed signals and the path)."""
    lo_d, hi_d = band(n, m, window)
    cells = _diagonals(n, m, lo_d, hi_d)[3] if path else 0
    return cells + 8 * (3 * (n + m) + 4 * (n + 2) + d * (n + m)) + (16 * (n + m) if path else 0)


def _available_bytes():
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")
    except (ValueError, OSError, AttributeError):  # not on this system: let numpy's MemoryError speak
        return None


def _prepare(a, b, window, path):
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    a2 = a[:, None] if a.ndim == 1 else a
    b2 = b[:, None] if b.ndim == 1 else b
    if a2.ndim != 2 or b2.ndim != 2 or a2.shape[1] != b2.shape[1]:
        raise MotionViewerError(f"DTW signals must be (F,) or (F, d) of the same d, got {a.shape} and {b.shape}")
    n, m = len(a2), len(b2)
    if n < 1 or m < 1:
        raise MotionViewerError(f"DTW needs at least 1 frame per signal, got {n} and {m}")
    if window is not None and (int(window) != window or window < 1):
        raise ParameterError(f"dtw window must be a whole number of frames >= 1, got {window!r}")
    need = memory_needed(n, m, a2.shape[1], window, path)
    avail = _available_bytes()
    if avail is not None and need > MEMORY_SHARE * avail:
        raise MotionViewerError(
            f"DTW of {n} x {m} frames needs {need / 2**20:,.0f} MiB ({'1 byte per cell for the path' if path else 'diagonals only'}),"
            f" more than the {MEMORY_SHARE * avail / 2**20:,.0f} MiB this machine can spare; shorten the clips or set a window")
    if _dtw is None:
        raise MotionViewerError("the compiled DTW kernel is not built (pip install -e . builds it)")
    lo_d, hi_d = band(n, m, window)
    ilo, ihi, off, cells = _diagonals(n, m, lo_d, hi_d)
    try:
        bufs = (np.ascontiguousarray(a2.T), np.ascontiguousarray(b2[::-1].T), ilo, ihi, off,
                np.empty(3 * (n + 2)), np.empty(n), _directions(cells) if path else None,
                np.empty((n + m, 2), np.int64) if path else None)
    except MemoryError:
        raise MotionViewerError(f"DTW of {n} x {m} frames: out of memory allocating {need / 2**20:,.0f} MiB") from None
    return n, m, a2.shape[1], bufs


def dtw_path(a: npt.ArrayLike, b: npt.ArrayLike, window: int | None = None,
             open_end: bool = False) -> tuple[float, npt.NDArray[np.int64]]:
    """Exact DTW cost and path.

    Parameters
    ----------
    a : ndarray, shape (F1,) or (F1, d)
    b : ndarray, shape (F2,) or (F2, d)
    window : int, optional
        Sakoe-Chiba half-width in frames (see :func:`band`).
    open_end : bool
        Open begin and end in B: the path covers all of A but may start and end anywhere in B
        (the cheapest end; on a tie the earliest). At A's first frame a fresh start beats a
        step left on a tie.

    Returns
    -------
    cost : float
        Accumulated squared-difference cost along the path.
    path : ndarray, shape (n_steps, 2), int64
        Matched ``(i, j)`` from A's first frame to its last.

    Raises
    ------
    MotionViewerError
        Mismatched or empty signals, a window too narrow to join the ends, a problem too large
        for the memory available (naming sizes and memory), or the kernel not built.
    """
    n, m, d, bufs = _prepare(a, b, window, True)
    cost, jend, steps = _dtw.run(*bufs[:2], n, m, d, *bufs[2:5], bool(open_end), *bufs[5:])
    if not np.isfinite(cost) or steps <= 0:
        raise MotionViewerError("the DTW window is too narrow to join the two clips' ends")
    return float(cost), bufs[8][:steps].copy()


def dtw_cost(a: npt.ArrayLike, b: npt.ArrayLike, window: int | None = None, open_end: bool = False) -> float:
    """The cost of :func:`dtw_path` without the path: ``O(F1 + F2)`` memory, for search.

    Same parameters and errors as :func:`dtw_path`; returns the cost (float).
    """
    n, m, d, bufs = _prepare(a, b, window, False)
    cost, _, _ = _dtw.run(*bufs[:2], n, m, d, *bufs[2:5], bool(open_end), *bufs[5:])
    if not np.isfinite(cost):
        raise MotionViewerError("the DTW window is too narrow to join the two clips' ends")
    return float(cost)
