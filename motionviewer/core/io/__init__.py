"""Readers and writers, one module per format; :func:`load_motion` picks the reader.

The readers form a registry (:func:`register_reader`, :func:`readers`, :func:`find_reader`): one
place that maps a file's suffix, or for a file whose suffix no reader claims its first bytes, to
the function that reads it. Other packages add readers through the ``motionviewer.readers``
entry-point group, the way napari finds its plugins: in their ``pyproject.toml``::

    [project.entry-points."motionviewer.readers"]
    c3d = "mypackage.c3d:READER"      # a Reader, or a function returning one

Entry points are loaded once, on the first look-up (a quick look for the group's name in the
installed distributions' ``entry_points.txt`` first spares the full scan when none has it); one
that fails to load is logged and skipped, so a broken plugin cannot stop motionviewer from
reading its own formats. A plugin's reader replaces a built-in one for the same suffix only if it
says ``replace=True``.

Built-in readers: BVH, CMU ASF/AMC, and everything motionviewer writes: npz, CSV (both with their
``.json`` sidecar, when present, in ``meta["sidecar"]``), glTF binary (``.glb``), and plain joint
arrays (``.npy``, see :mod:`motionviewer.core.io.arrays`).

Units: BVH does not say its unit. :func:`guess_scale` picks metres per file unit among
metres, centimetres, millimetres, inches and CMU's ASF unit (1/0.45 inch) by which one makes the
figure's standing height closest to 1.6 m; pass ``scale=`` to override it. npz and CSV files say
their unit and up axis, and are read back in metres, Y up.
"""

from __future__ import annotations

import inspect
import logging
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Callable

import numpy as np
import numpy.typing as npt

from motionviewer.core.errors import MotionFormatError, MotionViewerError
from motionviewer.core.motion import Motion
# the decomposition file of ``decompose --out X.npz``: numpy only, so it costs the readers nothing
from motionviewer.core.io.decomposition_file import DecompositionFile, load_decomposition

if TYPE_CHECKING:  # for annotations only: imported where used, to keep start-up short
    from motionviewer.core.io.bvh import BvhData

__all__ = ["load_motion", "motion_from_bvh", "guess_scale", "SUFFIXES", "Reader", "register_reader",
           "readers", "find_reader", "ENTRY_POINT_GROUP", "read_suffixes", "load_decomposition", "DecompositionFile"]

log = logging.getLogger(__name__)

#: metres per file unit, by name
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254, "cmu": 0.0254 / 0.45}
#: the entry-point group other packages register readers in
ENTRY_POINT_GROUP = "motionviewer.readers"
#: bytes of a file's start handed to the readers' ``sniff`` functions
SNIFF_BYTES = 512


@dataclass(frozen=True)
class Reader:
    """A motion file reader in the registry.

    Attributes
    ----------
    name : str
        Short name (``"bvh"``, ``"npz"`` ...), shown in errors and ``info``.
    suffixes : tuple of str
        Lower-case suffixes with the dot (``(".bvh",)``).
    read : callable
        ``read(path, **options) -> Motion``; raises :class:`MotionFormatError` on a bad file.
        The options it takes are those of its signature (``scale``, ``asf``, ``joints`` ...).
    sniff : callable, optional
        ``sniff(head: bytes) -> bool`` on the file's first :data:`SNIFF_BYTES` bytes, used for a
        file whose suffix no reader claims.
    description : str
        One line for the format tables.
    """

    name: str
    suffixes: tuple
    read: Callable[..., Motion]
    sniff: Callable[[bytes], bool] | None = None
    description: str = ""
    options: tuple = field(default=(), compare=False)

    def accepts(self) -> tuple:
        """Names of the keyword options :attr:`read` takes."""
        if self.options:
            return tuple(self.options)
        try:
            params = inspect.signature(self.read).parameters.values()
        except (TypeError, ValueError):
            return ()
        return tuple(p.name for p in params if p.kind is p.KEYWORD_ONLY)


_READERS: list = []
_plugins_loaded = False


def register_reader(reader: Reader, *, replace: bool = False) -> Reader:
    """Add ``reader`` to the registry.

    Parameters
    ----------
    reader : Reader
    replace : bool
        Take over suffixes another reader already claims (otherwise the first one keeps them).

    Returns
    -------
    Reader
        ``reader``, so the call can be used as an expression.
    """
    if not isinstance(reader, Reader):
        raise TypeError(f"register_reader needs a Reader, got {type(reader).__name__}")
    suffixes = tuple(s.lower() if s.startswith(".") else "." + s.lower() for s in reader.suffixes)
    if suffixes != reader.suffixes:
        reader = Reader(reader.name, suffixes, reader.read, reader.sniff, reader.description, reader.options)
    if replace:
        _READERS.insert(0, reader)
    else:
        _READERS.append(reader)
    return reader


def _group_may_be_declared(group: str) -> bool:
    """False only when no distribution importlib.metadata would find can declare an entry point in
    ``group``; True when one may (then :func:`importlib.metadata.entry_points` decides).

    Why: ``entry_points(group=...)`` parses every installed distribution's ``entry_points.txt``
    into entry points (168 of them here: 7-12 ms of every ``synth``), where looking for the
    group's name in the raw files takes 1.5 ms. It looks where importlib.metadata looks: the
    ``*.dist-info`` and ``*.egg-info`` folders (and an ``.egg``'s ``EGG-INFO``) of each
    :data:`sys.path` folder. Anything it does not read that way (a zip file on the path, a
    meta-path finder with its own ``find_distributions``, a folder it cannot list) answers True,
    so the answer is never a wrong "no".
    """
    import importlib.machinery

    for finder in sys.meta_path:
        if finder is not importlib.machinery.PathFinder and getattr(finder, "find_distributions", None):
            return True
    needle = group.encode("utf-8")
    for entry in sys.path:
        try:
            root = os.fspath(entry) or "."
            children = os.listdir(root)
        except Exception:  # noqa: BLE001 - importlib.metadata reads what it cannot list as a zip (or skips it)
            if not isinstance(entry, (str, os.PathLike)) or os.path.exists(entry):
                return True
            continue  # a path entry that does not exist holds no distribution
        egg = os.path.basename(root).lower().endswith(".egg")
        for child in children:
            low = child.lower()
            if low.endswith((".dist-info", ".egg-info")) or (egg and low == "egg-info"):
                try:
                    with open(os.path.join(root, child, "entry_points.txt"), "rb") as fh:
                        if needle in fh.read():
                            return True
                except OSError:  # no entry_points.txt (or a single-file .egg-info): no entry points
                    continue
    return False


def _load_plugins() -> None:
    global _plugins_loaded
    if _plugins_loaded:
        return
    _plugins_loaded = True
    if not _group_may_be_declared(ENTRY_POINT_GROUP):
        return
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            obj = ep.load()
            if callable(obj) and not isinstance(obj, Reader):
                obj = obj()
            register_reader(obj, replace=bool(getattr(obj, "replace", False)))
        except Exception as exc:  # noqa: BLE001 - a broken plugin must not stop the built-in readers
            log.warning("motion reader plugin %r (%s) could not be loaded: %s", ep.name, ep.value, exc)


def readers() -> tuple:
    """Every registered reader, plugins included, in look-up order."""
    _load_plugins()
    return tuple(_READERS)


def read_suffixes() -> tuple:
    """Every suffix some reader claims, e.g. for a file dialog's filter."""
    out: list[str] = []
    for r in readers():
        out.extend(s for s in r.suffixes if s not in out)
    return tuple(out)


def find_reader(path: str | os.PathLike[str]) -> Reader:
    """The reader for ``path``: by suffix, else by sniffing the file's first bytes.

    Raises
    ------
    MotionFormatError
        When no reader claims the file.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    for r in readers():
        if ext in r.suffixes:
            return r
    head = b""
    if os.path.isfile(path):  # a regular file: a FIFO would block this open
        try:
            with open(path, "rb") as fh:
                head = fh.read(SNIFF_BYTES)
        except OSError:
            head = b""
    for r in readers():
        if r.sniff is not None and head:
            try:
                if r.sniff(head):
                    return r
            except Exception:  # noqa: BLE001 - a plugin's sniffer is not trusted to be careful
                continue
    raise MotionFormatError(f"unknown file type {ext or '(no suffix)'!r}", path, None,
                            "one of " + ", ".join(read_suffixes()))


def guess_scale(positions: npt.NDArray[np.float64], parents: Sequence[int]) -> float:
    """Metres per file unit for a clip whose height in file units is in ``positions``.

    Parameters
    ----------
    positions : ndarray, shape (n_frames, n_joints, 3)
    parents : sequence of int

    Returns
    -------
    float
        One of the values of ``UNITS``.
    """
    n = positions.shape[0]
    sample = positions[:: max(1, n // 50)]
    extent = float(np.median(np.ptp(sample, axis=1).max(axis=1)))
    if not np.isfinite(extent) or extent <= 0:
        return 1.0
    return min(UNITS.values(), key=lambda s: abs(np.log(extent * s / 1.6)))


def tidy_fps(fps: float) -> float:
    """Round a rate read from a frame time (``0.0333333`` s -> 30.00003 fps) to the whole number
    it stands for, when it is within 0.1% of one."""
    r = round(fps)
    return float(r) if r > 0 and abs(fps - r) <= 1e-3 * fps else float(fps)


def motion_from_bvh(bvh: BvhData, name: str = "motion", source: str | None = None,
                    scale: float | None = None) -> Motion:
    """Forward kinematics of a :class:`~motionviewer.core.io.bvh.BvhData` into a :class:`Motion`.

    End Sites with a non-zero offset become joints named ``<parent>_End`` (listed in
    ``meta["end_sites"]``); zero-offset End Sites coincide with their joint and are dropped.
    """
    from motionviewer.core.io.bvh import joint_positions

    names = list(bvh.names)
    parents = list(bvh.parents)
    keep = []  # End Sites kept
    end_names = []
    taken = set(names)
    for e, (p, off) in enumerate(bvh.end_sites):
        if np.linalg.norm(off) <= 1e-9:
            continue
        nm = f"{names[p]}_End"
        k = 2
        while nm in taken:
            nm = f"{names[p]}_End{k}"
            k += 1
        taken.add(nm)
        names.append(nm)
        parents.append(p)
        end_names.append(nm)
        keep.append(e)
    # only the kept End Sites, and scaled in place: no second copy of the positions (issue 15)
    pos = joint_positions(bvh, keep)
    if scale is None:
        scale = guess_scale(pos, parents)
    elif not (np.isfinite(scale) and scale > 0):
        raise MotionFormatError(f"scale must be a positive number of metres per file unit, got {scale!r}", source)
    pos *= scale
    if not np.isfinite(bvh.fps):  # a subnormal frame time (2e-311 s) is positive, but 1/it is inf
        raise MotionFormatError(f"frame time {bvh.frame_time!r} gives an infinite frame rate", source, None,
                                "a frame time in seconds, e.g. 0.0333333")
    meta = {"format": "bvh", "end_sites": tuple(end_names), "scale": scale,
            "n_channels": int(bvh.motion.shape[1]), "source_fps": bvh.fps}
    return Motion(pos, tidy_fps(bvh.fps), tuple(names), tuple(parents), name, source, meta)


def _read_bvh(path, *, scale=None) -> Motion:
    from motionviewer.core.io.bvh import read_bvh

    return motion_from_bvh(read_bvh(path), os.path.splitext(os.path.basename(path))[0], path, scale)


def _read_amc(path, *, scale=None, asf=None) -> Motion:
    from motionviewer.core.io import asfamc

    return asfamc.load_asf_amc(path, asf=asf, scale=scale)


def _read_npz(path) -> Motion:
    from motionviewer.core.io.positions import read_npz

    return read_npz(path)


def _read_csv(path) -> Motion:
    from motionviewer.core.io.positions import read_csv

    return read_csv(path)


def _read_npy(path, *, joints=None, scale=None) -> Motion:
    from motionviewer.core.io.arrays import read_npy

    return read_npy(path, joints=joints, scale=scale)


def _read_glb(path) -> Motion:
    from motionviewer.core.io.gltf import read_gltf

    return read_gltf(path)


register_reader(Reader("bvh", (".bvh",), _read_bvh, lambda h: h.lstrip().upper().startswith(b"HIERARCHY"),
                       "Biovision hierarchy (any rotation order, End Sites, position channels)"))
register_reader(Reader("asf/amc", (".amc", ".asf"), _read_amc, None,
                       "CMU Acclaim skeleton and motion (the .asf beside the .amc)"))
register_reader(Reader("npz", (".npz",), _read_npz, lambda h: h.startswith(b"PK\x03\x04"),
                       "motionviewer's joint positions (numpy archive)"))
register_reader(Reader("csv", (".csv",), _read_csv, lambda h: h.startswith(b"# fps="),
                       "motionviewer's joint positions (one row a frame)"))
register_reader(Reader("npy", (".npy",), _read_npy, lambda h: h.startswith(b"\x93NUMPY"),
                       "plain joint arrays (frames, joints, 3) with a joint layout"))
register_reader(Reader("gltf", (".glb",), _read_glb, lambda h: h.startswith(b"glTF"),
                       "glTF binary: a skin's joints under its first animation"))

#: suffixes of the built-in readers (see :func:`read_suffixes` for plugins too)
SUFFIXES = tuple(s for r in _READERS for s in r.suffixes)


def _check_options(reader: Reader, path, options: dict) -> dict:
    given = {k: v for k, v in options.items() if v is not None}
    takes = reader.accepts()
    unknown = [k for k in given if k not in takes]
    if unknown:
        raise MotionViewerError(f"{path}: a {reader.name} file takes no {', '.join(unknown)} option")
    return given


def load_motion(path: str | os.PathLike[str], *, scale: float | None = None,
                asf: str | os.PathLike[str] | None = None, joints: str | None = None) -> Motion:
    """Read a motion file into a :class:`Motion` (joint positions in metres, Y up).

    Parameters
    ----------
    path : str or os.PathLike
        Any file a registered reader claims (see :func:`readers`): ``.bvh``, ``.amc`` (its
        skeleton ``.asf`` is ``asf`` or, by default, the ``.asf`` beside it whose name is the AMC's
        subject prefix, e.g. ``01.asf`` for ``01_01.amc``), ``.npz``, ``.csv``, ``.glb``, ``.npy``.
    scale : float, optional
        Metres per file unit (BVH, AMC, npy); guessed for BVH by default (see :func:`guess_scale`).
    asf : path, optional
        Skeleton file for an AMC.
    joints : str or path, optional
        Joint layout of a ``.npy`` (a layout name such as ``humanml3d`` or a TOML file).

    Raises
    ------
    MotionFormatError
        For an unknown format, a missing file or any format error, naming the file.
    MotionViewerError
        For an option the file's reader does not take.
    """
    path = os.fspath(path)
    if os.path.isdir(path):
        raise MotionFormatError("is a directory, not a motion file", path)
    reader = find_reader(path)
    given = _check_options(reader, path, {"scale": scale, "asf": asf, "joints": joints})
    from motionviewer.core.io.files import check_regular_file

    # the front door for every reader, plugins' included: a FIFO would block a reader's open for
    # ever and a device stream until memory runs out, whichever reader it is given to
    check_regular_file(path, reader.name)
    try:
        motion = reader.read(path, **given)
    except MotionViewerError:
        raise
    except Exception as exc:  # noqa: BLE001 - KeyboardInterrupt and SystemExit are not Exceptions
        # a reader (a plugin's, above all) that let any exception through (RuntimeError,
        # AttributeError, RecursionError were tracebacks): still one line naming the file
        log.debug("the %s reader failed on %s", reader.name, path, exc_info=True)
        first = str(exc).splitlines()[0][:300] if str(exc).strip() else type(exc).__name__
        raise MotionFormatError(f"not a readable {reader.name} file: {first}", path) from None
    if not isinstance(motion, Motion):
        raise MotionFormatError(f"the {reader.name} reader returned {type(motion).__name__}, not a Motion", path)
    return motion
