"""The decomposition of one clip as an npz file (``decompose --out X.npz``), and its loader.

The file is a motionviewer npz (:func:`motionviewer.core.io.positions.write_npz`: ``positions``
of the reconstruction, ``fps``, ``joint_names``, ``parents``, so ``view``, ``info`` and
``convert`` open it as a motion) with the decomposition itself beside it, every array plain
(``np.load(path, allow_pickle=False)`` reads it; numpy, MATLAB or R need nothing of motionviewer).
The m levels (basic motions) share K, so each quantity is one array with the level first:

========================  ====================  ==================================================
array                     shape                 what
========================  ====================  ==================================================
``format``                ()                    ``"motionviewer-decomposition"``
``format_version``        ()                    1
``W``                     (m, F, K)             weight curves of each basic motion
``C``                     (m, K, 3N)            sparse components
``core``                  (m, K, K)             core components ``Kc = U S`` (``C = Kc @ basis``)
``basis``                 (m, K, 3N)            ``V^T`` of the thin SVD ``C = U S V^T``
``energy``                (m, E)                ``||X_i - W C||^2`` after the initialisation and
                                                each iteration (NaN after a level's last one)
``n_iter``                (m,)                  iterations each level ran
``converged``             (m,)                  True where the energy change fell below ``tol``
``energy_share``          (m,)                  share of ``||X||^2`` each level removed
``residual``              (F, 3N)               ``X - sum_i W_i C_i`` (normalised units)
``mean_pose``             (3N,)                 the normaliser's mean pose (metres)
``std``                   ()                    its one global standard deviation (metres)
``decomposition_joints``  (N,)                  the joints of the columns, 3 each (x, y, z)
``decomposition_fps``     ()                    the working frame rate of the F frames
``params_json``           ()                    the parameters, as JSON text
========================  ====================  ==================================================

``X`` is the working clip: root-relative joint positions in metres, Y up, resampled to
``decomposition_fps``, flattened joint-major (``x, y, z`` of each joint in turn) and normalised,
``X = (positions - mean_pose) / std``; so ``mean_pose + std * sum_i W[i] @ C[i]`` is the
reconstruction before bone lengths are restored (:meth:`DecompositionFile.local_positions`). The
``positions`` array is the final reconstruction (root path added back, bone lengths restored) in
the file's unit and axes.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from motionviewer.core.errors import MotionFormatError
from motionviewer.core.motion import Motion

__all__ = ["FORMAT", "FORMAT_VERSION", "DecompositionFile", "save_decomposition", "load_decomposition"]

#: the ``format`` array of a decomposition file
FORMAT = "motionviewer-decomposition"
#: the layout's version (the ``format_version`` array)
FORMAT_VERSION = 1
#: (name, number of dimensions) of the arrays a decomposition file must hold, besides the motion's
_ARRAYS = {"W": 3, "C": 3, "core": 3, "basis": 3, "energy": 2, "n_iter": 1, "converged": 1, "energy_share": 1,
           "residual": 2, "mean_pose": 1, "std": 0, "decomposition_joints": 1, "decomposition_fps": 0,
           "params_json": 0, "format": 0, "format_version": 0}
_KINDS = {"converged": "b", "decomposition_joints": "U", "params_json": "U", "format": "U", "n_iter": "iu",
          "format_version": "iu"}


@dataclass(frozen=True)
class DecompositionFile:
    """What a decomposition file holds (the module docstring gives each array).

    Attributes
    ----------
    W : ndarray, shape (m, F, K)
    C : ndarray, shape (m, K, 3N)
    core : ndarray, shape (m, K, K)
    basis : ndarray, shape (m, K, 3N)
    energy : ndarray, shape (m, E)
        NaN after each level's last iteration.
    n_iter : ndarray, shape (m,), int
    converged : ndarray, shape (m,), bool
    energy_share : ndarray, shape (m,)
    residual : ndarray, shape (F, 3N)
    mean_pose : ndarray, shape (3N,)
    std : float
    joint_names : tuple of str, length N
    fps : float
        Working frame rate of the F frames.
    params : dict
        The parameters the decomposition ran with.
    """

    W: np.ndarray
    C: np.ndarray
    core: np.ndarray
    basis: np.ndarray
    energy: np.ndarray = field(repr=False)
    n_iter: np.ndarray
    converged: np.ndarray
    energy_share: np.ndarray
    residual: np.ndarray = field(repr=False)
    mean_pose: np.ndarray = field(repr=False)
    std: float
    joint_names: tuple[str, ...]
    fps: float
    params: dict[str, Any]

    def local_positions(self) -> npt.NDArray[np.float64]:
        """``mean_pose + std * sum_i W[i] @ C[i]`` as root-relative positions, shape (F, N, 3), metres, Y up."""
        X = np.einsum("lfk,lkd->fd", self.W, self.C)
        return (self.mean_pose + self.std * X).reshape(len(X), -1, 3)

    def arrays(self) -> dict[str, np.ndarray]:
        """The file's arrays (names as in the module docstring), without the motion's."""
        return {"format": np.array(FORMAT), "format_version": np.int64(FORMAT_VERSION),
                "W": self.W, "C": self.C, "core": self.core, "basis": self.basis, "energy": self.energy,
                "n_iter": np.asarray(self.n_iter, dtype=np.int64), "converged": np.asarray(self.converged, dtype=bool),
                "energy_share": self.energy_share, "residual": self.residual, "mean_pose": self.mean_pose,
                "std": np.float64(self.std), "decomposition_joints": np.array(list(self.joint_names), dtype=str),
                "decomposition_fps": np.float64(self.fps),
                "params_json": np.array(json.dumps(self.params, sort_keys=True))}


def save_decomposition(path: str | os.PathLike[str], data: DecompositionFile, reconstruction: Motion, *,
                       sidecar: Mapping[str, Any] | None = None, unit: str = "m", up: str = "y",
                       forward: str = "z") -> None:
    """Write ``data`` and the reconstructed motion as one npz, and its sidecar (atomically, together).

    Parameters
    ----------
    path : str or os.PathLike
        Ends in ``.npz``.
    data : DecompositionFile
    reconstruction : Motion
        Stored as the file's motion (``positions`` ...), in ``unit`` and axes ``up``/``forward``.
    sidecar : dict, optional
        Written as JSON to ``path + ".json"``; the two files are replaced together or not at all.
    unit, up, forward : str
        As :func:`motionviewer.core.io.positions.write_npz`; the decomposition stays in metres, Y up.
    """
    from motionviewer.core.io.atomic import atomic_paths
    from motionviewer.core.io.export import sidecar_path, to_jsonable
    from motionviewer.core.io.positions import write_npz

    targets = [path] if sidecar is None else [path, sidecar_path(path)]
    with atomic_paths(targets) as tmps:
        write_npz(reconstruction, tmps[0], unit=unit, up=up, forward=forward, **data.arrays())
        if sidecar is not None:
            with open(tmps[1], "w", encoding="utf-8") as fh:
                fh.write(json.dumps(to_jsonable(sidecar), indent=2) + "\n")


def _check_shapes(path: str, a: dict[str, np.ndarray]) -> None:
    m, F, K = a["W"].shape
    D = a["residual"].shape[1]
    want = {"C": (m, K, D), "core": (m, K, K), "basis": (m, K, D), "n_iter": (m,), "converged": (m,),
            "energy_share": (m,), "residual": (F, D), "mean_pose": (D,), "decomposition_joints": (D // 3,)}
    for key, shape in want.items():
        if a[key].shape != shape:
            raise MotionFormatError(f"array {key!r} has shape {a[key].shape}, W {a['W'].shape} and residual "
                                    f"{a['residual'].shape} make it {shape}", path)
    if D % 3 or a["energy"].shape[0] != m:
        raise MotionFormatError(f"{D} columns and energy of shape {a['energy'].shape} for {m} levels", path)


def load_decomposition(path: str | os.PathLike[str]) -> DecompositionFile:
    """Read the decomposition written by ``motionviewer decompose --out X.npz``.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    DecompositionFile
        The motion in the same file is read by :func:`motionviewer.core.io.load_motion`.

    Raises
    ------
    MotionFormatError
        Naming the file, unless it is a decomposition file whose arrays agree in shape.
    """
    from motionviewer.core.io.files import check_regular_file
    from motionviewer.core.io.positions import _NPZ_ERRORS, _array_headers

    path = os.fspath(path)
    check_regular_file(path, "npz")  # a FIFO would block zipfile's open
    headers = _array_headers(path)  # a regular file, few entries, every array's size capped, before reading
    missing = [k for k in _ARRAYS if k not in headers]
    if missing:
        raise MotionFormatError(f"not a decomposition file: no {', '.join(missing)} array", path, None,
                                "an npz written by motionviewer decompose --out X.npz")
    try:
        with np.load(path, allow_pickle=False) as npz:
            a = {k: npz[k] for k in _ARRAYS}
    except _NPZ_ERRORS as exc:
        raise MotionFormatError(f"not a readable npz: {type(exc).__name__}", path) from None
    for key, ndim in _ARRAYS.items():
        if a[key].ndim != ndim or a[key].dtype.kind not in _KINDS.get(key, "fiu"):
            raise MotionFormatError(f"array {key!r} has dtype {a[key].dtype} and shape {a[key].shape}", path)
    if str(a["format"]) != FORMAT or int(a["format_version"]) > FORMAT_VERSION:
        raise MotionFormatError(f"format {str(a['format'])!r} version {int(a['format_version'])}", path, None,
                                f"{FORMAT!r} version {FORMAT_VERSION} or older")
    _check_shapes(path, a)
    try:
        params = json.loads(str(a["params_json"]))
    except json.JSONDecodeError:
        raise MotionFormatError("params_json is not JSON", path) from None
    f64 = {k: a[k].astype(np.float64) for k in ("W", "C", "core", "basis", "energy", "energy_share", "residual",
                                                "mean_pose")}
    return DecompositionFile(**f64, n_iter=a["n_iter"].astype(np.int64), converged=a["converged"],
                             std=float(a["std"]), joint_names=tuple(str(j) for j in a["decomposition_joints"]),
                             fps=float(a["decomposition_fps"]), params=params)
