"""Safe output files: atomic writes, groups of files replaced together, and no output over an input.

* :func:`atomic_path` yields a temporary path beside the target; on success it is renamed over
  the target, on any error (``KeyboardInterrupt`` and ``SystemExit`` included) it is removed. An
  existing file is never half overwritten.
* :func:`atomic_paths` does the same for several targets (a motion and its JSON sidecar) and
  replaces them together or not at all: the old files are kept as hard links (or copies) until
  every rename has succeeded, and put back if one fails.
* Temporaries are named ``.<target>.<pid>-<random>.part<suffix>``. A run killed by SIGKILL
  cannot clean up, so the next write to the same target removes the temporaries of processes
  that no longer exist (and, for names without a pid, written by older versions, those more than
  an hour old).
* :func:`check_outputs` refuses an output that is one of the inputs: same resolved path (through
  symbolic links) or same inode (hard links, bind mounts).
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import shutil
import tempfile
import time
from collections.abc import Iterable, Iterator, Sequence

from motionviewer.core.errors import MotionViewerError

__all__ = ["atomic_path", "atomic_paths", "atomic_write_text", "atomic_write_bytes", "check_outputs",
           "same_file", "remove_stale_temporaries"]

#: age after which a temporary without a pid in its name counts as abandoned
_STALE_SECONDS = 3600
_PID = re.compile(r"^(\d+)-")


def same_file(a: str | os.PathLike[str], b: str | os.PathLike[str]) -> bool:
    """True when paths ``a`` and ``b`` name the same file: equal once symbolic links are resolved,
    or the same device and inode (a hard link). A path that does not exist matches only by name."""
    a, b = os.fspath(a), os.fspath(b)
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_outputs(outputs: Iterable[str | os.PathLike[str] | None],
                  inputs: Iterable[str | os.PathLike[str] | None]) -> None:
    """Refuse to write any of ``outputs`` over one of ``inputs`` (or over a directory).

    Parameters
    ----------
    outputs : iterable of str or os.PathLike or None
        Files about to be written (``None`` entries are skipped), e.g. ``--out`` and its sidecar.
    inputs : iterable of str or os.PathLike or None
        Files read by the command; names that are not files (``demo:...``) are skipped.

    Raises
    ------
    MotionViewerError
        ``<out>: would replace the input <in>``, or ``<out>: is a directory``.
    """
    ins = [os.fspath(i) for i in inputs if i is not None and os.path.lexists(os.fspath(i))]
    for out in outputs:
        if out is None:
            continue
        out = os.fspath(out)
        if os.path.isdir(out):
            raise MotionViewerError(f"{out}: is a directory, not a file name to write")
        for i in ins:
            if same_file(out, i):
                raise MotionViewerError(f"{out}: would replace the input {i}; choose another output name")


def _temp_prefix(path) -> str:
    return "." + os.path.basename(path) + "."


def remove_stale_temporaries(path: str | os.PathLike[str]) -> list[str]:
    """Remove the temporaries a killed write to ``path`` left beside it; returns their paths.

    Only files named like this module's temporaries for exactly this target are considered, and
    only those of processes that are gone (or, without a pid, older than an hour).
    """
    folder = os.path.dirname(os.path.abspath(path))
    prefix = _temp_prefix(path)
    removed: list[str] = []
    try:
        names = os.listdir(folder)
    except OSError:
        return removed
    for name in names:
        if not name.startswith(prefix) or ".part" not in name[len(prefix):]:
            continue
        full = os.path.join(folder, name)
        if _abandoned(name[len(prefix):], full):
            with contextlib.suppress(OSError):
                os.unlink(full)
                removed.append(full)
    return removed


def _abandoned(rest, full) -> bool:
    m = _PID.match(rest)
    if m:
        pid = int(m.group(1))
        if pid == os.getpid():
            return False  # another thread of this process may be writing it
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        except OSError:
            return False  # alive, owned by someone else
        return False
    try:
        return time.time() - os.lstat(full).st_mtime > _STALE_SECONDS
    except OSError:
        return False


def _make_temp(path, suffix):
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        # say so about the target, not about the temporary name mkstemp would report
        raise FileNotFoundError(errno.ENOENT, f"folder {folder} does not exist", path)
    if os.path.isdir(path):
        raise IsADirectoryError(errno.EISDIR, "is a directory", path)
    if suffix is None:
        suffix = os.path.splitext(path)[1]
    remove_stale_temporaries(path)
    fd, tmp = tempfile.mkstemp(prefix=f"{_temp_prefix(path)}{os.getpid()}-", suffix=".part" + suffix, dir=folder)
    os.close(fd)
    return tmp


def _publish_mode(tmp, path):
    # mkstemp makes the file private (0600); an export is meant to be shared like any file
    # written by open(): keep an existing target's mode, else 0666 minus the umask
    try:
        mode = os.stat(path).st_mode & 0o7777
    except OSError:
        mode = 0o666 & ~_umask()
    with contextlib.suppress(OSError):
        os.chmod(tmp, mode)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str | None = None) -> Iterator[str]:
    """Yield a temporary path beside ``path``; on success it replaces ``path``, on error it is removed.

    ``suffix`` defaults to the target's own suffix, so that writers that pick a format from the
    file name (imageio, numpy) see the right one.
    """
    with atomic_paths([path], None if suffix is None else [suffix]) as tmps:
        yield tmps[0]


@contextlib.contextmanager
def atomic_paths(paths: Sequence[str | os.PathLike[str]],
                 suffixes: Sequence[str | None] | None = None) -> Iterator[list[str]]:
    """Yield temporaries for several targets; on success all replace their targets, or none does.

    Parameters
    ----------
    paths : sequence of str or os.PathLike
        Targets, e.g. ``[motion, sidecar]``.
    suffixes : sequence of str, optional
        Suffix of each temporary (default: its target's).

    Notes
    -----
    Two renames cannot be one atomic step; what is guaranteed is that after an error every
    target holds its old content (or is absent, as before) and no temporary is left.
    """
    paths = [os.fspath(p) for p in paths]
    suffixes = list(suffixes) if suffixes is not None else [None] * len(paths)
    tmps = []
    try:
        for p, s in zip(paths, suffixes):
            tmps.append(_make_temp(p, s))
        yield list(tmps)
        _replace_together(tmps, paths)
    except BaseException:
        for t in tmps:
            with contextlib.suppress(OSError):
                os.unlink(t)
        raise


def _replace_together(tmps, paths):
    backups = {}
    done = []
    try:
        for p in paths:
            if os.path.lexists(p):
                backups[p] = _backup(p)
        for t, p in zip(tmps, paths):
            _publish_mode(t, p)
            os.replace(t, p)
            done.append(p)
    except BaseException:
        for p in reversed(done):  # put the old files back
            with contextlib.suppress(OSError):
                if p in backups:
                    os.replace(backups.pop(p), p)
                else:
                    os.unlink(p)
        raise
    finally:
        for b in backups.values():
            with contextlib.suppress(OSError):
                os.unlink(b)


def _backup(path) -> str:
    """A second name for ``path``'s current content (a hard link, else a copy)."""
    folder = os.path.dirname(os.path.abspath(path))
    fd, bak = tempfile.mkstemp(prefix=f"{_temp_prefix(path)}{os.getpid()}-", suffix=".part.old", dir=folder)
    os.close(fd)
    os.unlink(bak)
    try:
        os.link(path, bak, follow_symlinks=False)
    except OSError:
        try:
            if os.path.islink(path):
                os.symlink(os.readlink(path), bak)
            else:
                shutil.copy2(path, bak)
        except BaseException:
            with contextlib.suppress(OSError):
                os.unlink(bak)
            raise
    return bak


def _umask() -> int:
    # read from /proc rather than os.umask(), which changes process state other threads would see
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    return 0o022


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))
