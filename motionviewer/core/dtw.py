"""Dynamic Time Warping of two clips on a foot signal.

DTW here is the classical one: squared-difference local cost, symmetric step pattern
``(i-1, j), (i, j-1), (i-1, j-1)`` with unit weights, optional Sakoe-Chiba window, and on the way
back ties broken diagonal, then up ``(i-1, j)``, then left ``(i, j-1)``.

Kernel choice, by measurement (``benchmarks/dtw.py``): :mod:`motionviewer.core.dtw_kernel`, an
exact anti-diagonal C kernel built with the package, gives the numpy oracle's paths, ties included
(dtaidistance's C code breaks ties its own way on 53 of 1,000 integer-valued pairs), at about
1 ns per cell with 1 byte per cell for the path. Where it is not built, :func:`align` uses
:func:`dtw_numpy`, a short vectorised numpy version (a min-plus prefix scan per row) that is also
the test oracle. :func:`dtw_c` (dtaidistance, the ``bench`` extra) is kept for comparison.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from motionviewer.core import dtw_kernel
from motionviewer.core.errors import MotionViewerError, ParameterError
from motionviewer.core.svd import svd

__all__ = ["Alignment", "align", "reduce_pair", "dtw_numpy", "dtw_c", "warp_index", "smooth_index", "warp", "foot_signal", "FEATURES"]

FEATURES = ("height", "height+velocity", "feet", "feet-z", "position", "pose")

#: principal axes the ``pose`` feature is reduced to before DTW (see :func:`reduce_pair`): on the
#: 13 benchmark pairs 12 axes gave the same style and timing as all 60 coordinates, 8 lost two pairs
POSE_DIMS = 12

#: the largest DTW without a window (cells): 15,800 x 15,800 frames (almost 9 minutes at 30 fps),
#: about a second with the kernel; beyond it a window is asked for rather than minutes of work
MAX_FULL_CELLS = 2.5e8


@dataclass(frozen=True)
class Alignment:
    """Result of aligning clip B onto clip A.

    Attributes
    ----------
    cost : float
        Accumulated squared-difference cost along the path.
    path : ndarray, shape (n_steps, 2), int
        Matched frame pairs ``(i in A, j in B)``, from ``(0, 0)`` to ``(F1 - 1, F2 - 1)``.
    signal_a : ndarray, shape (F1,) or (F1, d)
    signal_b : ndarray, shape (F2,) or (F2, d)
    index_b : ndarray, shape (F1,)
        Fractional frame of B matched to each frame of A (mean of the path's ``j`` for that ``i``).
    """

    cost: float
    path: np.ndarray
    signal_a: np.ndarray
    signal_b: np.ndarray
    index_b: np.ndarray

    @property
    def signal_b_warped(self) -> np.ndarray:
        """B's signal in A's timing, shape like ``signal_a``."""
        return warp(self.signal_b, self.index_b)


def _as_2d(s):
    s = np.ascontiguousarray(s, dtype=np.float64)
    return s[:, None] if s.ndim == 1 else s


def _check(a, b, window):
    if a.shape[0] < 2 or b.shape[0] < 2:
        raise MotionViewerError(f"DTW needs at least 2 frames per clip, got {a.shape[0]} and {b.shape[0]}")
    if a.ndim != b.ndim or (a.ndim == 2 and a.shape[1] != b.shape[1]):
        raise MotionViewerError("the two DTW signals have different dimensions")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise MotionViewerError("a DTW signal holds NaN or infinite values")
    if window is not None:
        if int(window) != window or window < 1:
            raise ParameterError(f"dtw window must be a whole number of frames >= 1, got {window!r}")


def dtw_c(a: npt.ArrayLike, b: npt.ArrayLike, window: int | None = None) -> tuple[float, npt.NDArray[np.intp]]:
    """DTW cost and path with dtaidistance's compiled kernel.

    Parameters
    ----------
    a : ndarray, shape (F1,) or (F1, d)
    b : ndarray, shape (F2,) or (F2, d)
    window : int, optional
        Sakoe-Chiba half-width in frames (dtaidistance's definition: measured from the diagonal
        extended by the length difference).

    Returns
    -------
    cost : float
    path : ndarray, shape (n_steps, 2), int
    """
    try:  # the `bench` extra: a baseline, not a dependency of the core
        from dtaidistance import dtw as dd_dtw, dtw_ndim
    except ImportError:
        raise MotionViewerError('align(method="c") needs dtaidistance (the DTW baseline): '
                                'pip install "motionviewer[bench]"') from None

    # check the compiled module directly: dtaidistance's own try_import_c() imports matplotlib
    # (a quarter of a second of start-up, and a plotting library the core must not pull in)
    try:
        from dtaidistance import dtw_cc  # noqa: F401
    except ImportError:
        raise MotionViewerError("dtaidistance's compiled C module is missing; reinstall dtaidistance") from None
    kw: dict[str, bool | int] = {"use_c": True, "include_distance": True}
    if window is not None:
        kw["window"] = int(window)
    a = np.ascontiguousarray(a, dtype=np.float64)
    b = np.ascontiguousarray(b, dtype=np.float64)
    if a.ndim == 1:
        path, dist = dd_dtw.warping_path(a, b, **kw)
    else:
        path, dist = dtw_ndim.warping_path(a, b, **kw)
    return float(dist) ** 2, np.asarray(path, dtype=np.int64)


def dtw_numpy(a: npt.ArrayLike, b: npt.ArrayLike, window: int | None = None,
              open_end: bool = False) -> tuple[float, npt.NDArray[np.intp]]:
    """The same DTW in plain numpy (test oracle; ~30x slower than :func:`dtw_c`).

    Same parameters and returns as :func:`dtw_c`; ``open_end`` frees B's first and last matched
    frames (the path covers all of A; the cheapest end, the earliest on a tie; at A's first frame a
    fresh start beats a step left on a tie), as :func:`motionviewer.core.dtw_kernel.dtw_path` does.
    """
    a2, b2 = _as_2d(a), _as_2d(b)
    r, c = len(a2), len(b2)
    cost = ((a2[:, None, :] - b2[None, :, :]) ** 2).sum(-1)
    w = max(r, c) if window is None else int(window)
    D = np.full((r + 1, c + 1), np.inf)
    D[0, 0] = 0.0
    if open_end:
        D[0, :] = 0.0
    for i in range(r):
        lo = max(0, i - max(0, r - c) - w + 1)
        hi = min(c, i + max(0, c - r) + w)
        if hi <= lo:
            continue
        ci = cost[i, lo:hi]
        # diagonal and up come from the previous row; left is a min-plus prefix scan in this row
        t = ci + np.minimum(D[i, lo:hi], D[i, lo + 1:hi + 1])
        S = np.cumsum(ci)
        D[i + 1, lo + 1:hi + 1] = S + np.minimum.accumulate(t - S)
    j = int(np.argmin(D[r, 1:])) + 1 if open_end else c
    if not np.isfinite(D[r, j]):
        raise MotionViewerError("the DTW window is too narrow to join the two clips' ends")
    total = float(D[r, j])
    i = r
    path = [(i - 1, j - 1)]
    while i > 1 or (j > 1 and not open_end):
        if i == 1:
            j -= 1
        elif j == 1:
            i -= 1
        else:
            k = int(np.argmin([D[i - 1, j - 1], D[i - 1, j], D[i, j - 1]]))
            if k == 0:
                i, j = i - 1, j - 1
            elif k == 1:
                i -= 1
            else:
                j -= 1
        path.append((i - 1, j - 1))
    return total, np.array(path[::-1], dtype=np.int64)


def warp_index(path: npt.NDArray[np.intp], n_a: int) -> np.ndarray:
    """Fractional frame of B for each frame of A: the mean ``j`` of the path's pairs ``(i, j)``, shape (n_a,)."""
    counts = np.bincount(path[:, 0], minlength=n_a)
    return np.bincount(path[:, 0], weights=path[:, 1], minlength=n_a) / np.maximum(counts, 1)


def smooth_index(index: npt.NDArray[np.float64], sigma: float = 2.0) -> np.ndarray:
    """A warp index without stair steps, shape like ``index`` (n_a,).

    A DTW path holds B's frame for several of A's frames where B is faster (a plateau), then
    jumps: warped motion stops and starts, which shows as jitter. A Gaussian of ``sigma`` frames
    smooths the index; it stays non-decreasing and keeps both ends, so no frame of B is reversed.
    """
    from motionviewer.core.lite import gaussian_filter1d

    index = np.asarray(index, dtype=float)
    if len(index) < 3 or sigma <= 0:
        return index.copy()
    # smooth the departure from the straight line between the ends, so that a straight warp
    # (two equal clips) stays exactly straight, ends included
    line = np.linspace(index[0], index[-1], len(index))
    out = line + gaussian_filter1d(index - line, sigma, mode="nearest")
    out = np.maximum.accumulate(np.clip(out, index.min(), index.max()))
    out[0], out[-1] = index[0], index[-1]
    return np.maximum.accumulate(out)


def warp(x: npt.ArrayLike, index: npt.NDArray[np.float64]) -> np.ndarray:
    """``x`` (shape (F2, ...)) at fractional frames ``index`` (shape (F1,)), linearly interpolated."""
    x = np.asarray(x, dtype=float)
    lo = np.clip(np.floor(index).astype(int), 0, len(x) - 1)
    hi = np.minimum(lo + 1, len(x) - 1)
    w = (index - lo).reshape((-1,) + (1,) * (x.ndim - 1))
    return x[lo] * (1 - w) + x[hi] * w


def foot_signal(local: npt.NDArray[np.float64], joint_names: Sequence[str], joint: str = "l_ankle",
                feature: str = "height", fps: float = 30.0) -> np.ndarray:
    """The signal DTW aligns on.

    Parameters
    ----------
    local : ndarray, shape (n_frames, n_joints, 3)
        Root-relative positions (Y up).
    joint : str
        Canonical joint (default the left ankle, as in the paper).
    feature : {"height", "height+velocity", "feet", "feet-z", "position", "pose"}
        ``height``: the joint's height; ``feet``: both ankles' heights (``joint`` is ignored);
        ``feet-z``: both ankles' heights, each standardised over its clip (zero mean, unit
        deviation: the stride's phase, not its amplitude); ``height+velocity``: height and its vertical velocity
        (m/s scaled by 0.1 s so both are in metres); ``position``: its 3 coordinates; ``pose``:
        every joint's coordinates.

    Returns
    -------
    ndarray, shape (n_frames,) or (n_frames, d)
    """
    if feature not in FEATURES:
        raise ParameterError(f"dtw feature must be one of {', '.join(FEATURES)}, got {feature!r}")
    if feature == "pose":
        return local.reshape(local.shape[0], -1)
    if feature in ("feet", "feet-z"):
        missing = [n for n in ("l_ankle", "r_ankle") if n not in joint_names]
        if missing:
            raise ParameterError(f"dtw feature {feature!r} needs both ankles; the clips lack {', '.join(missing)}")
        feet = np.column_stack([local[:, joint_names.index(n), 1] for n in ("l_ankle", "r_ankle")])
        if feature == "feet":
            return feet
        # z-normalised, as time-series search does: a high-stepping style and a shuffling one then
        # align on the stride's phase. On raw amplitudes (or on the whole pose) DTW matched a walk
        # to a held frame of the other clip's standing start (CMU 142_08 vs 142_02: 602 of A's 759
        # frames on one frame of B, whose "walk" in A's timing stood still). The floor of the
        # deviation (1 mm) keeps a foot that never moves from dividing by zero.
        return (feet - feet.mean(axis=0)) / np.maximum(feet.std(axis=0), 1e-3)
    if joint not in joint_names:
        raise ParameterError(f"dtw joint {joint!r} is not among the clips' joints ({', '.join(joint_names)})")
    p = local[:, joint_names.index(joint)]
    if feature == "height":
        return p[:, 1].copy()
    if feature == "position":
        return p.copy()
    vel = np.gradient(p[:, 1]) * fps * 0.1
    return np.column_stack([p[:, 1], vel])


def reduce_pair(signal_a: npt.NDArray[np.float64], signal_b: npt.NDArray[np.float64],
                n_dims: int = POSE_DIMS) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Both signals projected on the ``n_dims`` principal axes of the two pooled, shape (F, n_dims).

    Squared distances between frames are what DTW adds up; projecting on the leading principal
    axes keeps nearly all of them (the axes left out carry the least variance) while the kernel's
    cost per cell falls with the dimension (600 x 600 frames: 11.7 ms at 60 dimensions, 1.7 ms at
    12). Signals of ``n_dims`` dimensions or fewer are returned as they are.
    """
    a = np.asarray(signal_a, dtype=float)
    b = np.asarray(signal_b, dtype=float)
    if a.ndim == 1 or a.shape[1] <= n_dims:
        return a, b
    both = np.vstack([a, b])
    mean = both.mean(axis=0)
    _, _, vt = svd(both - mean, full_matrices=False)
    basis = vt[:n_dims].T
    return (a - mean) @ basis, (b - mean) @ basis


def align(signal_a: npt.ArrayLike, signal_b: npt.ArrayLike, window: int | None = None, method: str = "auto",
          open_end: bool = False) -> Alignment:
    """Align clip B onto clip A by DTW of their signals.

    Parameters
    ----------
    signal_a : ndarray, shape (F1,) or (F1, d)
    signal_b : ndarray, shape (F2,) or (F2, d)
    window : int, optional
        Sakoe-Chiba half-width in frames.
    method : {"auto", "kernel", "c", "numpy"}
        Kernel: ``auto`` (default) is the exact anti-diagonal kernel of
        :mod:`motionviewer.core.dtw_kernel` where it is built, else the numpy oracle (same
        paths); ``c`` is dtaidistance's C code (breaks ties its own way; kept for comparison).
    open_end : bool
        Open begin and end in B: the path covers every frame of A but may start and end anywhere
        in B (for clips that start or stop at another phase of the stride). Not with ``c``.

    Returns
    -------
    Alignment
    """
    a = np.asarray(signal_a, dtype=float)
    b = np.asarray(signal_b, dtype=float)
    _check(a, b, window)
    cells = float(len(a)) * float(len(b))
    if window is None and cells > MAX_FULL_CELLS:
        # a full DTW of two long takes fits in memory (1 byte a cell) but takes minutes: say so at once
        raise ParameterError(
            f"DTW of {len(a):,} x {len(b):,} frames ({cells:.2g} cells) would take minutes; give a Sakoe-Chiba "
            f"window (--dtw-window N frames, e.g. {max(30, int(abs(len(a) - len(b))) + 300)}) or shorter clips")
    if method == "auto":
        method = "kernel" if dtw_kernel.available() else "numpy"
    if method == "kernel":
        cost, path = dtw_kernel.dtw_path(a, b, window, open_end=open_end)
    elif method == "c":
        if open_end:
            raise ParameterError("open begin and end needs the exact kernel or the numpy oracle, not method 'c'")
        cost, path = dtw_c(a, b, window)
    elif method == "numpy":
        cost, path = dtw_numpy(a, b, window, open_end=open_end)
    else:
        raise ParameterError(f"dtw method must be 'auto', 'kernel', 'c' or 'numpy', got {method!r}")
    ends = (path[0][0] == 0 and path[-1][0] == len(a) - 1) if open_end else \
        (tuple(path[0]) == (0, 0) and tuple(path[-1]) == (len(a) - 1, len(b) - 1))
    if len(path) == 0 or not ends:
        raise MotionViewerError("DTW found no path joining both clips' ends (is the window too narrow?)")
    return Alignment(cost, path, a, b, warp_index(path, len(a)))
