"""Light stand-ins for the few scipy functions the command line's path needs, so a command does
not import scipy.ndimage, scipy.optimize and scipy.spatial.

Why (measured by ``benchmarks/startup_cli.py``, after ``import numpy, scipy.linalg``):
``scipy.ndimage`` adds 100-250 ms, ``scipy.optimize`` 300-460 ms and ``scipy.spatial.transform``
75-200 ms to a fresh process, each more than the whole computation of ``synth`` on two 30 fps
clips. Each was imported for one small function: a Gaussian smoothing of a few signals, two 1-D binary
morphology steps, the matching of k x k components, Euler angles to matrices when reading BVH,
and rotation vectors to matrices and matrices to Euler angles when writing it. Each function here
gives scipy's results (tests check it against scipy on random inputs, ties included for the
assignment, gimbal lock and its warning for the Euler angles).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import numpy.typing as npt

__all__ = ["gaussian_filter1d", "binary_opening", "binary_closing", "linear_sum_assignment", "euler_matrices",
           "rotvec_matrices", "matrices_euler", "euler_quats"]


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


def _euler_angles(seq, angles, degrees):
    """``angles`` as (n, len(seq)) radians and whether one set was given, after checking ``seq``
    (1-3 axes from xyz, all upper or all lower case) the way :func:`euler_matrices` and
    :func:`euler_quats` both need."""
    if not seq or len(seq) > 3 or not (seq.isupper() or seq.islower()) or set(seq.lower()) - set("xyz"):
        raise ValueError(f"expected 1-3 axes from xyz, all upper or all lower case, got {seq!r}")
    a = np.asarray(angles, dtype=np.float64)
    single = a.ndim <= 1
    a = a.reshape(-1, len(seq))
    return (np.deg2rad(a) if degrees else a), single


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
    a, single = _euler_angles(seq, angles, degrees)
    mats = [_axis_rotation(ax, a[:, k]) for k, ax in enumerate(seq.lower())]
    if seq.islower():
        mats = mats[::-1]
    out = mats[0]
    for m in mats[1:]:
        out = out @ m
    return out[0] if single else out


def rotvec_matrices(rotvec: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """scipy's ``Rotation.from_rotvec(rotvec).as_matrix()``, in numpy (by the same quaternion).

    Parameters
    ----------
    rotvec : ndarray, shape (n, 3) or (3,)
        Rotation axes scaled by their angles in radians.

    Returns
    -------
    ndarray, shape (n, 3, 3), or (3, 3) for one vector
    """
    v = np.asarray(rotvec, dtype=np.float64)
    single = v.ndim == 1
    v = v.reshape(-1, 3)
    angle = np.linalg.norm(v, axis=-1, keepdims=True)
    # sin(angle / 2) / angle, by its Taylor series near 0 as scipy takes it (no 0 / 0)
    a2 = angle ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(angle <= 1e-3, 0.5 - a2 / 48 + a2 ** 2 / 3840, np.sin(angle / 2) / angle)
    out = _quat_matrices(np.concatenate([v * scale, np.cos(angle / 2)], axis=-1))
    return out[0] if single else out


def euler_quats(seq: str, angles: npt.ArrayLike, degrees: bool = False) -> npt.NDArray[np.float64]:
    """scipy's ``Rotation.from_euler(seq, angles, degrees).as_quat()``, in numpy: the product of
    the axes' quaternions in scipy's order, so each quaternion has scipy's sign too.

    Parameters
    ----------
    seq : str
        1-3 axes, all upper case (intrinsic) or all lower case (extrinsic), as :func:`euler_matrices`.
    angles : ndarray, shape (n, len(seq)) or (len(seq),)
    degrees : bool

    Returns
    -------
    ndarray, shape (n, 4), or (4,) for one set of angles
        x, y, z, w (scalar last).
    """
    a, single = _euler_angles(seq, angles, degrees)
    out = None
    for k, axis in enumerate(seq.lower()):
        q = np.zeros((len(a), 4))
        q[:, 3] = np.cos(a[:, k] / 2)
        q[:, "xyz".index(axis)] = np.sin(a[:, k] / 2)
        out = q if out is None else _compose_quats(out, q) if seq.isupper() else _compose_quats(q, out)
    assert out is not None
    return out[0] if single else out


def _compose_quats(p, q):
    """Quaternion products ``p q`` (n, 4), scalar last, as scipy composes them."""
    cross = np.cross(p[:, :3], q[:, :3])
    return np.stack([p[:, 3] * q[:, 0] + q[:, 3] * p[:, 0] + cross[:, 0],
                     p[:, 3] * q[:, 1] + q[:, 3] * p[:, 1] + cross[:, 1],
                     p[:, 3] * q[:, 2] + q[:, 3] * p[:, 2] + cross[:, 2],
                     p[:, 3] * q[:, 3] - p[:, 0] * q[:, 0] - p[:, 1] * q[:, 1] - p[:, 2] * q[:, 2]], axis=-1)


def _quat_matrices(q):
    """Rotation matrices (n, 3, 3) of unit quaternions (n, 4), scalar last (scipy's ``as_matrix``)."""
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    x2, y2, z2, w2 = x * x, y * y, z * z, w * w
    xy, zw, xz, yw, yz, xw = x * y, z * w, x * z, y * w, y * z, x * w
    return np.stack([x2 - y2 - z2 + w2, 2 * (xy - zw), 2 * (xz + yw),
                     2 * (xy + zw), -x2 + y2 - z2 + w2, 2 * (yz - xw),
                     2 * (xz - yw), 2 * (yz + xw), -x2 - y2 + z2 + w2], axis=-1).reshape(-1, 3, 3)


def _matrix_quats(m):
    """Unit quaternions (n, 4), scalar last, of rotation matrices (n, 3, 3), as scipy's
    ``from_matrix`` makes them: the formula of the largest of the diagonal and the trace (the
    quaternion's sign follows from that choice), after the nearest rotation (SVD) is taken for a
    matrix that is not orthogonal to 1e-12."""
    det = np.linalg.det(m)
    if np.any(det <= 0):
        i = int(np.nonzero(det <= 0)[0][0])
        raise ValueError(f"Non-positive determinant (left-handed or null coordinate frame) in rotation matrix {i}: "
                         f"{m[i]}.")
    gram = m @ np.swapaxes(m, -1, -2)
    bad = ~np.all(np.isclose(gram, np.eye(3), atol=1e-12), axis=(-2, -1))
    if np.any(bad):
        m = m.copy()
        u, _, vt = np.linalg.svd(m[bad], full_matrices=False)
        m[bad] = u @ vt
    trace = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    choice = np.argmax(np.stack([m[:, 0, 0], m[:, 1, 1], m[:, 2, 2], trace], axis=-1), axis=-1)
    cases = [
        (1 - trace + 2 * m[:, 0, 0], m[:, 1, 0] + m[:, 0, 1], m[:, 2, 0] + m[:, 0, 2], m[:, 2, 1] - m[:, 1, 2]),
        (m[:, 1, 0] + m[:, 0, 1], 1 - trace + 2 * m[:, 1, 1], m[:, 2, 1] + m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0]),
        (m[:, 2, 0] + m[:, 0, 2], m[:, 2, 1] + m[:, 1, 2], 1 - trace + 2 * m[:, 2, 2], m[:, 1, 0] - m[:, 0, 1]),
        (m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1], 1 + trace),
    ]
    q = np.empty((len(m), 4))
    for k, case in enumerate(cases):
        q[choice == k] = np.stack(case, axis=-1)[choice == k]
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def matrices_euler(seq: str, matrices: npt.ArrayLike, degrees: bool = False) -> npt.NDArray[np.float64]:
    """scipy's ``Rotation.from_matrix(matrices).as_euler(seq, degrees)``, in numpy.

    The angles come from the quaternion as scipy computes them (Bernardes and Viollet's method):
    the first and third in [-pi, pi], the second in [-pi/2, pi/2] for Tait-Bryan sequences
    (``"ZXY"``), in [0, pi] for proper Euler ones (``"ZXZ"``); at gimbal lock (the second angle
    within 1e-7 of its limit) the third angle is 0 and scipy's warning is given.

    Parameters
    ----------
    seq : str
        Three axes, all upper case (intrinsic) or all lower case (extrinsic), no axis twice in a row.
    matrices : ndarray, shape (n, 3, 3) or (3, 3)
        Rotation matrices (one that is not orthogonal is replaced by the nearest rotation).
    degrees : bool

    Returns
    -------
    ndarray, shape (n, 3), or (3,) for one matrix

    Raises
    ------
    ValueError
        For a bad ``seq`` or a matrix whose determinant is not positive.
    """
    # scipy's checks and messages
    if len(seq) != 3:
        raise ValueError(f"Expected 3 axes, got {seq}.")
    if not (seq.isupper() or seq.islower()) or set(seq.lower()) - set("xyz"):
        raise ValueError(f"Expected axes from `seq` to be from ['x', 'y', 'z'] or ['X', 'Y', 'Z'], got {seq}")
    if seq[0] == seq[1] or seq[1] == seq[2]:
        raise ValueError(f"Expected consecutive axes to be different, got {seq}")
    m = np.asarray(matrices, dtype=np.float64)
    single = m.ndim == 2
    q = _matrix_quats(m.reshape(-1, 3, 3))
    extrinsic = seq.islower()
    axes = ["xyz".index(c) for c in seq.lower()]
    i, j, k = axes if extrinsic else axes[::-1]
    symmetric = i == k
    if symmetric:
        k = 3 - i - j
    sign = (i - j) * (j - k) * (k - i) // 2  # +1 for a cyclic (i, j, k), -1 otherwise
    if symmetric:
        a, b, c, d = q[:, 3], q[:, i], q[:, j], q[:, k] * sign
    else:
        a, b, c, d = q[:, 3] - q[:, j], q[:, i] + q[:, k] * sign, q[:, j] + q[:, 3], q[:, k] * sign - q[:, i]
    angles = _euler_from_abcd(a, b, c, d, extrinsic, symmetric, sign)
    if degrees:
        angles = np.rad2deg(angles)
    return angles[0] if single else angles


def _euler_from_abcd(a, b, c, d, extrinsic, symmetric, sign):
    """The three angles (n, 3) from the permuted quaternion (scipy's ``_get_angles``)."""
    half_sum, half_diff = np.arctan2(b, a), np.arctan2(d, c)
    angles = np.zeros((len(a), 3))
    angles[:, 1] = 2 * np.arctan2(np.hypot(c, d), np.hypot(a, b))
    first, third = (0, 2) if extrinsic else (2, 0)
    near_0 = np.abs(angles[:, 1]) <= 1e-7
    near_pi = np.abs(angles[:, 1] - np.pi) <= 1e-7
    regular = ~(near_0 | near_pi)
    if not np.all(regular):
        import warnings

        warnings.warn("Gimbal lock detected. Setting third angle to zero since it is not possible to uniquely "
                      "determine all angles.", stacklevel=3)
    # at gimbal lock one angle takes the whole turn, written into angle 0 (the third stays 0)
    angles[:, 0] = np.where(near_0, 2 * half_sum, 2 * half_diff * (-1 if extrinsic else 1))
    angles[:, first] = np.where(regular, half_sum - half_diff, angles[:, first])
    a3 = np.where(regular, half_sum + half_diff, angles[:, third])
    if not symmetric:
        a3 = a3 * sign
        angles[:, 1] -= np.pi / 2
    angles[:, third] = a3
    # into [-pi, pi] as scipy's compiled version does (pi stays pi)
    angles[angles < -np.pi] += 2 * np.pi
    angles[angles > np.pi] -= 2 * np.pi
    return angles
