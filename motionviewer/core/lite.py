"""Light stand-ins for the few scipy functions the command line's path needs, so a command does
not import scipy.ndimage and scipy.optimize.

Why (measured by ``benchmarks/startup_cli.py``, after ``import numpy, scipy.linalg``):
``scipy.ndimage`` adds 100-250 ms, ``scipy.optimize`` 300-460 ms and ``scipy.spatial.transform``
about 200 ms to a fresh process, more than the whole computation of ``synth`` on two 30 fps
clips. Each was imported for one small function: a Gaussian smoothing of a few signals, two 1-D
binary morphology steps, the matching of k x k components, and Euler angles to matrices when
reading BVH. Each function here gives scipy's results (tests check it against
scipy on random inputs, ties included for the assignment).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import numpy.typing as npt

__all__ = ["gaussian_filter1d", "binary_opening", "binary_closing", "linear_sum_assignment", "euler_matrices"]


def gaussian_filter1d(x: npt.ArrayLike, sigma: float, axis: int = -1, mode: str = "nearest",
                      truncate: float = 4.0) -> npt.NDArray[np.float64]:
    """scipy.ndimage's ``gaussian_filter1d`` (order 0) for ``mode`` ``"nearest"`` or ``"wrap"``.

    Parameters
    ----------
    x : ndarray, any shape
    sigma : float
        Standard deviation in samples; the kernel has radius ``int(truncate * sigma + 0.5)``.
    axis : int
    mode : {"nearest", "wrap"}
        Edge handling: repeat the edge sample, or wrap around.

    Returns
    -------
    ndarray, float64, shape of ``x``
    """
    x = np.asarray(x, dtype=np.float64)
    radius = int(truncate * float(sigma) + 0.5)
    if radius == 0 or x.shape[axis] == 0:
        return x.copy()
    t = np.arange(-radius, radius + 1)
    w = np.exp(-0.5 / (float(sigma) ** 2) * t ** 2)
    w /= w.sum()
    xm = np.moveaxis(x, axis, 0)
    n = xm.shape[0]
    pads: dict[str, Literal["edge", "wrap"]] = {"nearest": "edge", "wrap": "wrap"}
    p = np.pad(xm, [(radius, radius)] + [(0, 0)] * (xm.ndim - 1), mode=pads[mode])
    # symmetric kernel, summed as ndimage does: the centre, then each pair of mirrored taps
    out = p[radius:radius + n] * w[radius]
    for k in range(1, radius + 1):
        out = out + (p[radius + k:radius + k + n] + p[radius - k:radius - k + n]) * w[radius + k]
    return np.moveaxis(out, 0, axis)


def _window(x, length, origin, reduce):
    """``reduce`` over ``x[i + k - origin]`` for k < ``length`` (False outside), 1-D bool."""
    n = len(x)
    padded = np.zeros(n + length, dtype=bool)
    padded[origin:origin + n] = x
    out = padded[:n].copy()
    for k in range(1, length):
        out = reduce(out, padded[k:k + n])
    return out


def binary_closing(x: npt.ArrayLike, structure: npt.ArrayLike, border_value: int = 0) -> npt.NDArray[np.bool_]:
    """scipy.ndimage's ``binary_closing`` of a 1-D bool array by a run of ``len(structure)`` ones
    (``border_value=0``): a dilation, then an erosion."""
    return _erode(_dilate(x, structure), structure)


def binary_opening(x: npt.ArrayLike, structure: npt.ArrayLike, border_value: int = 0) -> npt.NDArray[np.bool_]:
    """scipy.ndimage's ``binary_opening`` (1-D, a run of ones, ``border_value=0``): an erosion, then a dilation."""
    return _dilate(_erode(x, structure), structure)


def _check_structure(x, structure):
    x = np.asarray(x, dtype=bool)
    s = np.asarray(structure, dtype=bool)
    if x.ndim != 1 or s.ndim != 1 or not s.all() or len(s) == 0:
        raise ValueError("lite morphology handles 1-D inputs and a run of ones as structure")
    return x, len(s)


def _erode(x, structure):
    x, L = _check_structure(x, structure)
    return _window(x, L, L // 2, np.logical_and)


def _dilate(x, structure):
    x, L = _check_structure(x, structure)
    return _window(x, L, L - 1 - L // 2, np.logical_or)


def _augment(cost, u, v, row4col, i):
    """One shortest augmenting path from row ``i`` (Crouse 2016, as scipy's solver walks it)."""
    nc = cost.shape[1]
    remaining = np.arange(nc - 1, -1, -1)  # reversed: a constant matrix gives the identity
    num = nc
    spc = np.full(nc, np.inf)
    path = np.full(nc, -1)
    SR = np.zeros(cost.shape[0], dtype=bool)
    SC = np.zeros(nc, dtype=bool)
    min_val = 0.0
    while True:
        SR[i] = True
        j = remaining[:num]
        r = min_val + cost[i, j] - u[i] - v[j]
        better = r < spc[j]
        path[j[better]] = i
        spc[j[better]] = r[better]
        s = spc[j]
        lowest = s.min()
        if not np.isfinite(lowest):
            raise ValueError("cost matrix is infeasible")
        # scipy's scan keeps the first minimum, replaced by any later one that is a new sink
        tied = np.flatnonzero(s == lowest)
        free = tied[row4col[j[tied]] == -1]
        index = int(free[-1]) if len(free) else int(tied[0])
        min_val = float(lowest)
        jj = int(remaining[index])
        SC[jj] = True
        num -= 1
        remaining[index] = remaining[num]
        if row4col[jj] == -1:
            return jj, min_val, spc, path, SR, SC
        i = int(row4col[jj])


def linear_sum_assignment(cost: npt.ArrayLike) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """scipy.optimize's ``linear_sum_assignment`` (minimisation) for a small dense matrix.

    Parameters
    ----------
    cost : ndarray, shape (n_rows, n_cols), finite

    Returns
    -------
    rows, cols : ndarray of int, shape (min(n_rows, n_cols),)
        The optimal assignment, the same one scipy returns (its shortest augmenting path
        algorithm with its tie-breaking, in numpy: about 0.1 ms for 10 x 10).
    """
    c = np.array(cost, dtype=np.float64)
    if c.ndim != 2:
        raise ValueError("expected a matrix")
    if c.size == 0:
        return np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp)
    transpose = c.shape[1] < c.shape[0]
    if transpose:
        c = c.T.copy()
    c = c - c.min()
    if not np.isfinite(c).all():
        raise ValueError("cost matrix contains invalid numeric entries")
    nr, nc = c.shape
    u, v = np.zeros(nr), np.zeros(nc)
    col4row, row4col = np.full(nr, -1), np.full(nc, -1)
    for cur in range(nr):
        sink, min_val, spc, path, SR, SC = _augment(c, u, v, row4col, cur)
        u[cur] += min_val
        others = np.flatnonzero(SR)
        others = others[others != cur]
        u[others] += min_val - spc[col4row[others]]
        v[SC] -= min_val - spc[SC]
        j = sink
        while True:
            i = path[j]
            row4col[j] = i
            col4row[i], j = j, col4row[i]
            if i == cur:
                break
    if transpose:
        order = np.argsort(col4row)
        return col4row[order].astype(np.intp), order.astype(np.intp)
    return np.arange(nr, dtype=np.intp), col4row.astype(np.intp)


def _axis_rotation(axis, theta):
    """Rotation matrices about ``axis`` (``"x"``, ``"y"`` or ``"z"``) by ``theta`` radians, shape theta.shape + (3, 3)."""
    c, s = np.cos(theta), np.sin(theta)
    one, zero = np.ones_like(theta), np.zeros_like(theta)
    rows = {"x": ((one, zero, zero), (zero, c, -s), (zero, s, c)),
            "y": ((c, zero, s), (zero, one, zero), (-s, zero, c)),
            "z": ((c, -s, zero), (s, c, zero), (zero, zero, one))}[axis]
    return np.stack([np.stack(r, axis=-1) for r in rows], axis=-2)


def euler_matrices(seq: str, angles: npt.ArrayLike, degrees: bool = False) -> npt.NDArray[np.float64]:
    """scipy's ``Rotation.from_euler(seq, angles, degrees).as_matrix()`` (to rounding), in numpy.

    Parameters
    ----------
    seq : str
        1-3 axes, all upper case (intrinsic: about the rotating axes, ``R = R0 @ R1 @ R2``) or
        all lower case (extrinsic: about the fixed axes, ``R = R2 @ R1 @ R0``), as scipy reads them.
    angles : ndarray, shape (n, len(seq)) or (len(seq),)
    degrees : bool

    Returns
    -------
    ndarray, shape (n, 3, 3), or (3, 3) for one set of angles
    """
    if not seq or len(seq) > 3 or not (seq.isupper() or seq.islower()) or set(seq.lower()) - set("xyz"):
        raise ValueError(f"expected 1-3 axes from xyz, all upper or all lower case, got {seq!r}")
    a = np.asarray(angles, dtype=np.float64)
    single = a.ndim <= 1
    a = a.reshape(-1, len(seq))
    if degrees:
        a = np.deg2rad(a)
    mats = [_axis_rotation(ax, a[:, k]) for k, ax in enumerate(seq.lower())]
    if seq.islower():
        mats = mats[::-1]
    out = mats[0]
    for m in mats[1:]:
        out = out @ m
    return out[0] if single else out
