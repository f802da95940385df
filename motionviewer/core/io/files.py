"""Reading input files safely: bytes, text, JSON and TOML, each with limits.

Every reader here (the motion readers' text helpers included) opens regular files only: a FIFO
would block ``open`` forever and a device such as ``/dev/zero`` would stream until memory runs
out, so they are refused from their ``stat`` before any read. Sizes are capped from ``stat`` and
again while reading (a file that grows is cut off), nesting depth and numbers are bounded, and
every failure is a :class:`~motionviewer.core.errors.MotionFormatError` naming the file (one line
on the CLI, a dialog in the viewer).
"""

from __future__ import annotations

import math
import os
import sys
import re
import stat
from typing import Any, Callable

from motionviewer.core.errors import MotionFormatError

__all__ = ["read_file_bytes", "decode_text", "split_lines", "check_regular_file", "read_text_file",
           "load_json_file", "loads_json", "load_toml_file", "loads_toml", "memory_budget",
           "MAX_DEPTH", "MAX_CONFIG_BYTES", "HEAD_BYTES"]

#: deepest nesting accepted in a JSON or TOML file; the files motionviewer writes are 3 deep
MAX_DEPTH = 64
#: size cap of the small configuration files (sidecars, mappings, presets, settings)
MAX_CONFIG_BYTES = 16 * 2**20
#: bytes of a file's start a reader may check before the rest is read (the NUL check of text files)
HEAD_BYTES = 4096
#: longest integer literal accepted in JSON (a 5,000-digit number is no parameter)
MAX_INT_DIGITS = 30
_LINE_END = re.compile(r"\r\n|\r|\n")
# a TOML key (at a line's start, in a [table] header or after { or , of an inline table) of more
# than MAX_DEPTH dotted parts, bare or quoted (atomic groups keep the scan linear): tomllib's
# time, and for `a.a.a... = 1` its memory, grow with the square of a key's length (a 200 KB key
# of 100,000 parts took over 40 GB), so such keys are refused before parsing
_KEY_PART = r"""(?>[A-Za-z0-9_-]+|"[^"\\\n]*"|'[^'\n]*')"""
_DEEP_KEY = re.compile(r"(?:^[ \t]*\[{0,2}|[{,])[ \t]*%s(?:[ \t]*\.[ \t]*%s){%d}" % (_KEY_PART, _KEY_PART, MAX_DEPTH))


def check_regular_file(path: str | os.PathLike[str], kind: str = "motion",
                       limit: int | None = None) -> os.stat_result:
    """``stat`` of ``path`` if it is a regular file of at most ``limit`` bytes.

    Raises
    ------
    MotionFormatError
        Missing, a broken link, a directory, a FIFO, socket or device, unreadable, or too large.
    """
    try:
        st = os.stat(path)
    except FileNotFoundError:
        msg = "is a broken symbolic link" if os.path.islink(path) else "no such file"
        raise MotionFormatError(msg, path) from None
    except PermissionError:
        raise MotionFormatError("permission denied", path) from None
    except (OSError, ValueError) as exc:
        raise MotionFormatError(f"cannot be read: {getattr(exc, 'strerror', None) or exc}", path) from None
    if stat.S_ISDIR(st.st_mode):
        raise MotionFormatError(f"is a directory, not a {kind} file", path)
    if not stat.S_ISREG(st.st_mode):
        raise MotionFormatError(f"is not a regular file (a pipe, socket or device), not a {kind} file", path)
    if limit is not None and st.st_size > limit:
        raise MotionFormatError(f"is {_size(st.st_size)}, larger than a {kind} file can be", path, None,
                                f"at most {_size(limit)}")
    return st


def _size(n) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1024
    return str(n)


def read_file_bytes(path: str | os.PathLike[str], kind: str = "motion", limit: int | None = None,
                    check_head: Callable[[bytes], None] | None = None) -> bytes:
    """The bytes of a file, with every way of failing turned into a MotionFormatError.

    Parameters
    ----------
    path : str
    kind : str
        Format name for the messages ("BVH", "ASF" ...).
    limit : int, optional
        Largest size accepted, in bytes (checked from ``stat`` and while reading).
    check_head : callable, optional
        Called on the first :data:`HEAD_BYTES` bytes before the rest is read; the
        :class:`MotionFormatError` it raises (a wrong magic number) is given the path, so a
        1 GB file that is not of the kind is refused after 4 KiB, not read whole.
    """
    check_regular_file(path, kind, limit)
    try:
        with open(path, "rb") as fh:
            data = fh.read(HEAD_BYTES)
            if check_head is not None:
                try:
                    check_head(data)
                except MotionFormatError as exc:
                    raise MotionFormatError(exc.message, path, exc.line, exc.expected) from None
            if len(data) == HEAD_BYTES:
                data += fh.read() if limit is None else fh.read(limit + 1 - len(data))
    except IsADirectoryError:
        raise MotionFormatError(f"is a directory, not a {kind} file", path) from None
    except PermissionError:
        raise MotionFormatError("permission denied", path) from None
    except FileNotFoundError:
        raise MotionFormatError("no such file", path) from None
    except OSError as exc:
        raise MotionFormatError(f"cannot be read: {exc.strerror or exc}", path) from None
    if limit is not None and len(data) > limit:
        raise MotionFormatError(f"grew beyond {_size(limit)} while being read", path)
    return data


def split_lines(text: str) -> list:
    """Lines split at CRLF, CR or LF only (``str.splitlines`` also splits at form feeds and
    Unicode separators, which would make the reported line numbers disagree with editors)."""
    lines = _LINE_END.split(text)
    if lines and lines[-1] == "":
        lines.pop()
    return lines


def decode_text(raw: bytes, path: str | os.PathLike[str] | None, kind: str = "BVH",
                expected: str = "the word HIERARCHY") -> str:
    """UTF-8 text of ``raw`` (a BOM is dropped).

    Raises
    ------
    MotionFormatError
        For binary data (a NUL byte in the first 4 KiB) or bytes that are not UTF-8, with the line.
    """
    nul = raw.find(b"\x00", 0, HEAD_BYTES)
    if nul >= 0:
        line = raw[:nul].count(b"\n") + 1
        raise MotionFormatError(f"is a binary file (NUL byte at offset {nul}), not {kind} text", path, line, expected)
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise MotionFormatError(
            f"is not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start})", path, line, f"UTF-8 {kind} text"
        ) from None


def read_text_file(path: str | os.PathLike[str], kind: str, limit: int = MAX_CONFIG_BYTES,
                   expected: str | None = None) -> str:
    """UTF-8 text of a small file (see :func:`read_file_bytes` and :func:`decode_text`)."""
    return decode_text(read_file_bytes(path, kind, limit), path, kind, expected or f"UTF-8 {kind} text")


def _depth(obj) -> int:
    """Nesting depth of lists and dicts, without recursion."""
    deepest, stack = 0, [(obj, 1)]
    while stack:
        o, d = stack.pop()
        if isinstance(o, dict):
            o = list(o.values())
        if isinstance(o, list):
            deepest = max(deepest, d)
            if d > MAX_DEPTH:
                break
            stack.extend((v, d + 1) for v in o if isinstance(v, (list, dict)))
    return deepest


def _too_deep(path, kind):
    return MotionFormatError(f"is nested more than {MAX_DEPTH} levels deep", path, None, f"a flat {kind} file")


def loads_json(text: str | bytes, path: str | os.PathLike[str] | None = None, kind: str = "JSON") -> Any:
    """Parse JSON text; numbers must be finite and integers short, nesting at most :data:`MAX_DEPTH`.

    Raises
    ------
    MotionFormatError
        With the line for syntax errors, or what is out of range.
    """
    import json

    def bad_constant(name):
        raise MotionFormatError(f"holds {name}, which is not a number JSON allows", path, None, "finite numbers")

    def finite_float(s):
        v = float(s)
        if not math.isfinite(v):
            raise MotionFormatError(f"holds the number {s[:40]}, beyond the range of a float", path, None,
                                    "a magnitude below 1.8e308")
        return v

    def short_int(s):
        if len(s.lstrip("-")) > MAX_INT_DIGITS:
            raise MotionFormatError(f"holds a {len(s)}-digit integer", path, None, f"at most {MAX_INT_DIGITS} digits")
        return int(s)

    try:
        data = json.loads(text, parse_constant=bad_constant, parse_float=finite_float, parse_int=short_int)
    except json.JSONDecodeError as exc:
        raise MotionFormatError(f"not valid {kind}: {exc.msg}", path, exc.lineno) from None
    except RecursionError:
        raise _too_deep(path, kind) from None
    if _depth(data) > MAX_DEPTH:
        raise _too_deep(path, kind)
    return data


def load_json_file(path: str | os.PathLike[str], kind: str = "JSON", limit: int = MAX_CONFIG_BYTES) -> Any:
    """:func:`loads_json` of a file read with :func:`read_text_file`."""
    return loads_json(read_text_file(path, kind, limit), path, kind)


def loads_toml(text: str, path: str | os.PathLike[str] | None = None, kind: str = "TOML") -> dict[str, Any]:
    """Parse TOML text, nesting at most :data:`MAX_DEPTH` (``inf``/``nan`` are left to the
    validators, which name the key).

    Raises
    ------
    MotionFormatError
    """
    if sys.version_info >= (3, 11):
        import tomllib
    else:  # Python 3.10, which pyproject.toml supports: the same parser, from PyPI
        import tomli as tomllib

    for n, line in enumerate(split_lines(text), 1):
        if line.count(".") >= MAX_DEPTH and _DEEP_KEY.search(line):
            raise MotionFormatError(f"has a key nested more than {MAX_DEPTH} levels deep", path, n, f"a flat {kind} file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MotionFormatError(f"not valid TOML: {exc}", path) from None
    except RecursionError:
        raise _too_deep(path, kind) from None
    except ValueError as exc:  # e.g. an integer of more than 4,300 digits
        raise MotionFormatError(f"not valid TOML: {exc}", path) from None
    if _depth(data) > MAX_DEPTH:
        raise _too_deep(path, kind)
    return data


def load_toml_file(path: str | os.PathLike[str], kind: str = "TOML", limit: int = MAX_CONFIG_BYTES) -> dict[str, Any]:
    """:func:`loads_toml` of a file read with :func:`read_text_file`."""
    return loads_toml(read_text_file(path, kind, limit), path, kind)


def memory_budget() -> int:
    """Bytes one input may take once decoded: half the memory available now (``MemAvailable``),
    at least 256 MiB; 4 GiB where it cannot be read."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return max(256 * 2**20, int(line.split()[1]) * 1024 // 2)
    except (OSError, ValueError, IndexError):
        pass
    return 4 * 2**30
