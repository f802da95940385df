"""BVH reading, forward kinematics and writing.

The reader accepts any rotation order per joint (including fewer than three rotation channels),
position channels on any joint, End Sites, CRLF or LF line ends, tabs and scientific notation.
Every problem raises :class:`~motionviewer.core.errors.MotionFormatError` with the file, the line
and what was expected.

Conventions (those of the common BVH exporters): a joint's channel values are applied as
``translate(position channels, or the OFFSET where a joint has none) * rotate(channel order)``, the
rotation channels compose *intrinsically* in the order they are listed (``Zrotation Xrotation
Yrotation`` is the matrix ``Rz @ Rx @ Ry``), angles in degrees. Position channels replace the
matching OFFSET component (they do not add to it), which is what the Bandai-Namco files need: they
carry position channels equal to the offsets on every joint.
"""

from __future__ import annotations

import io
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from motionviewer.core.errors import MotionFormatError
# numpy Euler matrices: scipy.spatial.transform costs about 0.2 s of a fresh process (benchmarks/startup_cli.py)
from motionviewer.core.lite import euler_matrices
# the text helpers live in files.py (asfamc.py uses them too); re-exported for old imports
from motionviewer.core.io.files import HEAD_BYTES, check_regular_file, decode_text, memory_budget, read_file_bytes, split_lines

__all__ = ["BvhData", "read_bvh", "parse_bvh", "forward_kinematics", "joint_positions", "write_bvh", "format_bvh",
           "read_file_bytes", "decode_text", "split_lines"]

#: channel name -> (kind, which): a position channel's axis index, a rotation channel's axis letter
_CHANNELS: dict[str, tuple[str, Any]] = {
    "xposition": ("pos", 0), "yposition": ("pos", 1), "zposition": ("pos", 2),
    "xrotation": ("rot", "X"), "yrotation": ("rot", "Y"), "zrotation": ("rot", "Z"),
}
_CANON_CHANNEL = {k: k[0].upper() + k[1:] for k in _CHANNELS}
#: how many frames a declared count may promise; beyond this the file is refused rather than
#: letting a hostile header drive a huge allocation
MAX_FRAMES = 10_000_000
#: largest magnitude accepted for any number: no capture is that large (1e9 mm is 1,000 km, 1e9
#: degrees millions of turns), and beyond it forward kinematics and the decomposition's squares
#: overflow to inf, which would surface far from the file as a NaN error without a line
MAX_ABS = 1e9


@dataclass
class BvhData:
    """The contents of a BVH file.

    Attributes
    ----------
    names : list of str, length n_joints
    parents : list of int, length n_joints (-1 for the root; parents come first)
    offsets : ndarray, shape (n_joints, 3), file units
    channels : list of tuple of str
        Channel names per joint, e.g. ``("Xposition", "Yposition", "Zposition", "Zrotation", ...)``.
    end_sites : list of (int, ndarray shape (3,))
        Parent joint index and offset of each End Site.
    frame_time : float
        Seconds per frame.
    motion : ndarray, shape (n_frames, n_channels)
        Channel values, joints in file order.
    """

    names: list[str]
    parents: list[int]
    offsets: np.ndarray
    channels: list[tuple[str, ...]]
    end_sites: list[tuple[int, np.ndarray]] = field(default_factory=list)
    frame_time: float = 1 / 30
    motion: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def n_frames(self) -> int:
        return self.motion.shape[0]

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def channel_slices(self) -> np.ndarray:
        """Start index of each joint's channels in a motion row, shape (n_joints,)."""
        counts = np.array([len(c) for c in self.channels], dtype=int)
        return np.concatenate([[0], np.cumsum(counts)[:-1]])


def read_bvh(path: str | os.PathLike[str]) -> BvhData:
    """Read a BVH file.

    The frame block is streamed: it is parsed in chunks of about 4 MiB straight into the
    (n_frames, n_channels) array, so peak memory is that array plus one chunk, whatever the file's
    size; a file whose frame data would not fit in the memory available is refused up front.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    BvhData

    Raises
    ------
    MotionFormatError
        If the file cannot be opened, is not valid BVH, or its frame data would not fit in memory.
    """
    path = os.fspath(path)
    check_regular_file(path, "BVH")
    try:
        with open(path, "rb") as fh:
            return _read_stream(fh, path)
    except PermissionError:
        raise MotionFormatError("permission denied", path) from None
    except OSError as exc:
        raise MotionFormatError(f"cannot be read: {exc.strerror or exc}", path) from None


def parse_bvh(data: str | bytes | bytearray | memoryview, path: str | os.PathLike[str] | None = None) -> BvhData:
    """Parse BVH text (``str`` or ``bytes``); ``path`` only names the source in errors."""
    raw = bytes(data) if isinstance(data, (bytes, bytearray, memoryview)) else str(data).encode("utf-8", "surrogatepass")
    return _read_stream(io.BytesIO(raw), path)


#: bytes read at a time from the frame block (small enough that its temporaries are reused, not
#: freshly mapped: 256 KiB read a 3,000-frame CMU take 1.5x faster than 4 MiB)
_CHUNK = 256 * 2**10
# the MOTION line: after a line end (a leading character class lets the regex engine skip ahead,
# 2.4-3.8x faster than an alternation with \A, which is matched apart at the file's start)
_MOTION_LINE = re.compile(rb"[\r\n][ \t\f\v]*MOTION(?=\s|\Z)", re.IGNORECASE)
_MOTION_AT_START = re.compile(rb"[ \t\f\v]*MOTION(?=\s|\Z)", re.IGNORECASE)
_LINE_END_B = re.compile(rb"\r\n|\r|\n")
#: a CR that does not start a CRLF (old Mac files): one pass, where counting CRs and CRLFs took
#: two slower ones
_LONE_CR = re.compile(rb"\r(?!\n)")


def _read_head(fh, path=None):
    """Bytes up to the end of the Frame Time line (or the whole file if it ends first), and the
    bytes already read beyond it."""
    buf = bytearray()
    searched = 0  # the MOTION line is looked for in new bytes only: a 150 MB hierarchy stays linear
    m = None
    while True:
        more = fh.read(max(_CHUNK, len(buf)))
        if not buf:  # a binary file is refused from its first chunk, not after reading it whole
            nul = more.find(b"\x00", 0, HEAD_BYTES)
            if nul >= 0:
                decode_text(more[:nul + 1], path)
        buf += more
        if m is None:
            start = max(0, buf.rfind(b"\n", 0, searched), buf.rfind(b"\r", 0, searched))
            m = (_MOTION_AT_START.match(buf) if start == 0 else None) or _MOTION_LINE.search(buf, start)
            searched = len(buf)
        if m:
            # the MOTION line, then two non-blank lines (Frames, Frame Time), each complete
            pos, found = m.end(), 0
            for e in _LINE_END_B.finditer(buf, pos):
                if buf[pos:e.start()].strip():
                    found += 1
                    if found == 2:
                        return bytes(buf[:e.end()]), bytes(buf[e.end():])
                pos = e.end()
        if not more:
            return bytes(buf), b""


def _read_stream(fh, path) -> BvhData:
    head, rest = _read_head(fh, path)
    text = decode_text(head, path)
    lines = split_lines(text)
    if not any(line.strip() for line in lines) and not rest.strip() and not fh.read(1):
        raise MotionFormatError("is empty", path, 1, "the word HIERARCHY")
    parser = _HierarchyParser(lines, path)
    bvh, motion_line = parser.parse()
    n_channels = sum(len(c) for c in bvh.channels)
    n_frames, bvh.frame_time, first = _motion_header(lines, motion_line, path)
    need = n_frames * (n_channels + 3 * (len(bvh.names) + len(bvh.end_sites))) * 8
    if need > memory_budget():
        raise MotionFormatError(
            f"{n_frames} frames of {n_channels} channels need {need / 2**30:.1f} GiB with their positions", path, first,
            f"at most {memory_budget() / 2**30:.1f} GiB (half the memory available)")
    bvh.motion = _FrameBlock(path, n_frames, n_channels, len(lines) + 1).read(fh, rest, len(head))
    return bvh


class _Tokens:
    """``tokens[i]`` is ``(word, line)``, stored as two lists."""

    __slots__ = ("words", "lines")

    def __init__(self, words, lines):
        self.words, self.lines = words, lines

    def __len__(self):
        return len(self.words)

    def __getitem__(self, i):
        return self.words[i], self.lines[i]


class _HierarchyParser:
    def __init__(self, lines, path):
        self.path = path
        self.lines = lines
        self.motion_line = None
        words, where = [], []  # tokens and their 1-based lines, flat: 100,000 joints parse in seconds
        for i, line in enumerate(lines):
            parts = line.split()
            if not parts:
                continue
            if parts[0].upper() == "MOTION":
                self.motion_line = i
                break
            words.extend(parts)
            where.extend([i + 1] * len(parts))
        self.tokens = _Tokens(words, where)
        self.pos = 0

    def error(self, message, expected=None, line=None):
        if line is None:
            line = self.tokens[self.pos][1] if self.pos < len(self.tokens) else (
                (self.motion_line + 1) if self.motion_line is not None else len(self.lines))
        raise MotionFormatError(message, self.path, line, expected)

    def next(self, expected):
        if self.pos >= len(self.tokens):
            self.error("the hierarchy ends early", expected)
        tok = self.tokens[self.pos]
        self.pos += 1
        return tok

    def expect(self, word):
        tok, line = self.next(repr(word))
        if tok.upper() != word.upper():
            self.error(f"found {tok!r}", repr(word), line)
        return line

    def number(self, what):
        tok, line = self.next(what)
        try:
            v = float(tok)
        except ValueError:
            self.error(f"found {tok!r}", what, line)
        if not np.isfinite(v):
            self.error(f"{what} is {tok}", "a finite number", line)
        if abs(v) > MAX_ABS:
            self.error(f"{what} is {tok}", f"a magnitude of at most {MAX_ABS:g}", line)
        return v

    def parse(self):
        tok, line = self.next("the word HIERARCHY")
        if tok.upper() != "HIERARCHY":
            self.error(f"does not start with HIERARCHY but {tok[:40]!r}", "the word HIERARCHY", line)
        names: list[str] = []
        parents: list[int] = []
        offsets: list[Any] = []
        channels: list[tuple[str, ...]] = []
        end_sites: list[Any] = []
        seen: dict[str, int] = {}
        tok, line = self.next("ROOT")
        if tok.upper() != "ROOT":
            self.error(f"found {tok!r}", "ROOT", line)
        # explicit stack rather than recursion: a deep hierarchy must not hit Python's limit
        stack = [("joint", -1, line)]
        kind, parent, _ = stack[-1]
        self._open_joint(names, parents, offsets, channels, seen, parent, line)
        stack[-1] = ("joint", len(names) - 1, line)
        while stack:
            tok, line = self.next("JOINT, End Site or '}'")
            up = tok.upper()
            if up == "}":
                stack.pop()
                continue
            current = stack[-1][1]
            if stack[-1][0] == "end":
                self.error(f"found {tok!r} inside an End Site", "'}'", line)
            if up == "JOINT":
                if not self._open_joint_fast(names, parents, offsets, channels, seen, current):
                    self._open_joint(names, parents, offsets, channels, seen, current, line)
                stack.append(("joint", len(names) - 1, line))
            elif up == "END" and self._end_site_fast(end_sites, current):
                stack.append(("end", current, line))
            elif up == "END":
                word, wline = self.next("Site")
                if word.upper() != "SITE":
                    self.error(f"found {word!r}", "'Site' after 'End'", wline)
                self.expect("{")
                self.expect("OFFSET")
                off = np.array([self.number("an OFFSET value") for _ in range(3)])
                end_sites.append((current, off))
                stack.append(("end", current, line))
            elif up == "ROOT":
                self.error("a second ROOT is not supported", "one skeleton per file", line)
            else:
                self.error(f"found {tok!r}", "JOINT, End Site or '}'", line)
        if self.pos < len(self.tokens):
            tok, line = self.tokens[self.pos]
            self.error(f"found {tok!r} after the hierarchy closed", "MOTION", line)
        if self.motion_line is None:
            raise MotionFormatError("has no MOTION section", self.path, len(self.lines), "MOTION after the hierarchy")
        return BvhData(names, parents, np.array(offsets, dtype=np.float64).reshape(-1, 3), channels, end_sites), self.motion_line

    def _floats(self, p, n=3):
        """``n`` numbers from token ``p`` on, or None if one is not a number in range (the slow
        path then names it)."""
        try:
            vals = [float(t) for t in self.tokens.words[p:p + n]]
        except ValueError:
            return None
        # NaN fails the comparison and inf the range, as number() refuses them
        return vals if len(vals) == n and all(-MAX_ABS <= v <= MAX_ABS for v in vals) else None

    def _open_joint_fast(self, names, parents, offsets, channels, seen, parent) -> bool:
        """The common joint block (a one-word name, '{', OFFSET x y z, CHANNELS n names) taken in
        one step; False with nothing consumed for anything else, which _open_joint then parses
        (and words the error). Method calls per token made 100,000 joints take seconds."""
        w, p = self.tokens.words, self.pos
        head = w[p:p + 8]
        if len(head) < 8:
            return False
        name, brace, off_kw, _, _, _, ch_kw, count_tok = head
        if name == "{" or brace != "{" or name in seen or off_kw.upper() != "OFFSET" or ch_kw.upper() != "CHANNELS":
            return False
        off = self._floats(p + 3)
        if off is None or not (count_tok.isascii() and count_tok.isdigit()) or int(count_tok) > 6:
            return False
        count = int(count_tok)
        chans = [_CANON_CHANNEL.get(t.lower()) for t in w[p + 8:p + 8 + count]]
        if len(chans) < count or None in chans or len(set(chans)) < count:
            return False
        seen[name] = self.tokens.lines[p]
        offsets.append(off)
        names.append(name)
        parents.append(parent)
        channels.append(tuple(chans))
        self.pos = p + 8 + count
        return True

    def _end_site_fast(self, end_sites, parent) -> bool:
        """``Site { OFFSET x y z`` after END in one step, like _open_joint_fast."""
        w, p = self.tokens.words, self.pos
        head = w[p:p + 3]
        if len(head) < 3 or head[0].upper() != "SITE" or head[1] != "{" or head[2].upper() != "OFFSET":
            return False
        off = self._floats(p + 3)
        if off is None:
            return False
        end_sites.append((parent, np.array(off)))
        self.pos = p + 6
        return True

    def _open_joint(self, names, parents, offsets, channels, seen, parent, line):
        name_tok, nline = self.next("a joint name")
        if name_tok == "{":
            self.error("the joint has no name", "a joint name", nline)
        # names may contain spaces in some exporters: join the tokens up to '{' on that line
        name_parts = [name_tok]
        while self.pos < len(self.tokens) and self.tokens[self.pos][1] == nline and self.tokens[self.pos][0] != "{":
            name_parts.append(self.tokens[self.pos][0])
            self.pos += 1
        name = " ".join(name_parts)
        if name in seen:
            self.error(f"joint name {name!r} appears twice (first on line {seen[name]})", "unique joint names", nline)
        seen[name] = nline
        self.expect("{")
        self.expect("OFFSET")
        offsets.append([self.number("an OFFSET value") for _ in range(3)])
        tok, cline = self.next("CHANNELS")
        if tok.upper() != "CHANNELS":
            self.error(f"found {tok!r}", "CHANNELS", cline)
        count_tok, cline = self.next("a channel count")
        try:
            count = int(count_tok)
        except ValueError:
            self.error(f"channel count {count_tok!r} is not a whole number", "0 to 6 channels", cline)
        if not 0 <= count <= 6:
            self.error(f"channel count {count}", "0 to 6 channels", cline)
        chans: list[str] = []
        for _ in range(count):
            ctok, cl = self.next(f"{count} channel names")
            key = ctok.lower()
            if key not in _CHANNELS and ctok.upper() in ("JOINT", "END", "}", "{", "OFFSET", "CHANNELS", "MOTION"):
                self.error(f"CHANNELS declares {count} channels but names {len(chans)}", f"{count} channel names", cl)
            if key not in _CHANNELS:
                self.error(f"unknown channel {ctok!r}", "Xposition, Yposition, Zposition, Xrotation, Yrotation or Zrotation", cl)
            if _CANON_CHANNEL[key] in chans:
                self.error(f"channel {ctok!r} is listed twice", "each channel once", cl)
            chans.append(_CANON_CHANNEL[key])
        names.append(name)
        parents.append(parent)
        channels.append(tuple(chans))


def _motion_header(lines, motion_line, path):
    """``(n_frames, frame_time, line of the first frame)`` from the lines after MOTION."""
    i = motion_line + 1

    def header(label, idx):
        while idx < len(lines) and not lines[idx].strip():
            idx += 1
        if idx >= len(lines):
            raise MotionFormatError(f"the MOTION section ends before '{label}'", path, len(lines), f"'{label} <number>'")
        text = lines[idx].strip()
        m = re.match(rf"{label}\s*:?\s*(\S+)\s*$", text, re.IGNORECASE)
        if not m:
            raise MotionFormatError(f"found {text[:60]!r}", path, idx + 1, f"'{label} <number>'")
        return m.group(1), idx + 1

    frames_tok, i = header("Frames", i)
    try:
        n_frames = int(frames_tok)
    except ValueError:
        raise MotionFormatError(f"frame count {frames_tok!r} is not a whole number", path, i, "'Frames: <count>'") from None
    if n_frames <= 0:
        raise MotionFormatError(f"declares {n_frames} frames", path, i, "at least one frame")
    if n_frames > MAX_FRAMES:
        raise MotionFormatError(f"declares {n_frames} frames", path, i, f"at most {MAX_FRAMES}")
    ft_tok, i = header("Frame Time", i)
    try:
        frame_time = float(ft_tok)
    except ValueError:
        raise MotionFormatError(f"frame time {ft_tok!r} is not a number", path, i, "'Frame Time: <seconds>'") from None
    if not np.isfinite(frame_time) or frame_time <= 0:
        raise MotionFormatError(f"frame time is {ft_tok}", path, i, "a positive number of seconds")
    return n_frames, frame_time, i


class _FrameBlock:
    """Parses the frame block chunk by chunk into a preallocated (n_frames, n_channels) array.

    Each chunk goes through ``np.loadtxt`` (numpy's C parser); a chunk it rejects, or whose
    values are out of range, is parsed again line by line to report the exact line and reason.
    """

    def __init__(self, path, n_frames, n_channels, first_line):
        self.path, self.n_frames, self.n_channels = path, n_frames, n_channels
        self.values = np.empty((n_frames, n_channels))
        self.rows = 0  # frames filled
        self.line = first_line  # 1-based line number of the chunk's first line
        self.last_row_line = first_line - 1
        self.extra, self.extra_line = 0, None  # rows beyond n_frames, and where they start

    def read(self, fh, rest, offset):
        carry = rest
        while True:
            more = fh.read(_CHUNK)
            data = carry + more
            if more:
                cut = max(data.rfind(b"\n"), data.rfind(b"\r") if b"\n" not in data else -1) + 1
                if cut <= 0:
                    carry = data
                    continue
                chunk, carry = data[:cut], data[cut:]
            else:
                chunk, carry = data, b""
            self._chunk(chunk, offset)
            offset += len(chunk)
            if not more:
                break
        if self.extra_line is not None:
            raise MotionFormatError(f"declares {self.n_frames} frames but has {self.n_frames + self.extra} lines of motion",
                                    self.path, self.extra_line, f"{self.n_frames} lines")
        if self.rows < self.n_frames:
            raise MotionFormatError(f"declares {self.n_frames} frames but has {self.rows} (truncated?)", self.path,
                                    self.last_row_line, f"{self.n_frames} lines of {self.n_channels} values")
        return self.values

    def _chunk(self, chunk, offset):
        if chunk.isascii():
            # the common case, kept in bytes: np.loadtxt reads a bytes buffer about 20% faster than
            # the same text as str (benchmarks/load_bvh.py), and nothing is decoded or copied
            if b"\r" in chunk and _LONE_CR.search(chunk):
                chunk = chunk.replace(b"\r\n", b"\n").replace(b"\r", b"\n")
            n_lf = chunk.count(b"\n")
            n_lines = n_lf + (0 if chunk.endswith(b"\n") or not chunk else 1)
            if self.extra_line is None and chunk and not chunk.isspace() and self._fast(chunk, n_lf):
                self.line += n_lines
                return
        try:
            text = chunk.decode("utf-8")
        except UnicodeDecodeError as exc:
            line = self.line + len(split_lines(chunk[: exc.start].decode("utf-8", "replace"))) - (
                0 if chunk[: exc.start].endswith((b"\n", b"\r")) or exc.start == 0 else 1)
            raise MotionFormatError(f"is not UTF-8 text (byte 0x{chunk[exc.start]:02x} at offset {offset + exc.start})",
                                    self.path, line, "UTF-8 BVH text") from None
        text = _lone_cr_to_lf(text, "\r", "\n")
        n_lines = text.count("\n") + (0 if text.endswith("\n") or not text else 1)
        if self.extra_line is not None:
            self.extra += sum(1 for t in text.split("\n") if t.strip())
        elif text.strip() and (text.isascii() or not self._fast(text)):  # ASCII was tried above
            self._slow(text.split("\n"))
        self.line += n_lines

    def _fast(self, text, n_lf=None) -> bool:
        """Parse a chunk (``bytes`` with its count of LFs, or ``str``) with ``np.loadtxt``; False
        if it is not all well formed frames (then the line-by-line parser finds the error)."""
        if self.n_channels == 0:
            return False
        stream = io.BytesIO(text) if isinstance(text, bytes) else io.StringIO(text)
        try:
            arr = np.loadtxt(stream, dtype=np.float64, comments=None, ndmin=2)
        except ValueError:
            return False
        n = arr.shape[0]
        if n == 0 or arr.shape[1] != self.n_channels or self.rows + n > self.n_frames:
            return False
        # NaN fails both comparisons and inf the first: two reductions, no temporaries
        if not (arr.max() <= MAX_ABS and arr.min() >= -MAX_ABS):
            return False
        self.values[self.rows:self.rows + n] = arr
        self.rows += n
        if isinstance(text, bytes):
            # the LFs after the last value, counted in the tail only: counting the whole chunk
            # again cost as much as a third of np.loadtxt's time on CRLF files
            end = len(text.rstrip())
            self.last_row_line = self.line + n_lf - text.count(b"\n", end)
        else:
            self.last_row_line = self.line + text.rstrip().count("\n")
        return True

    def _slow(self, lines):
        """Line by line, with the old reader's messages (the chunk holds an error, or all is well
        and the fast path could not take it, e.g. zero channels)."""
        for k, s in enumerate(lines):
            if not s.strip():
                continue
            ln = self.line + k
            if self.rows >= self.n_frames:  # one row too many: count the rest for the message
                self.extra_line = self.extra_line or ln
                self.extra += 1
                continue
            parts = s.split()
            if self.n_channels == 0:  # a frame of no values (the line's content is not read)
                self.rows += 1
                self.last_row_line = ln
                continue
            if len(parts) != self.n_channels:
                raise MotionFormatError(f"a frame has {len(parts)} values", self.path, ln,
                                        f"{self.n_channels} values, one per channel")
            row = self.values[self.rows]
            for c, t in enumerate(parts):
                try:
                    row[c] = float(t)
                except ValueError:
                    raise MotionFormatError(f"value {t[:30]!r} is not a number", self.path, ln, "numbers") from None
            if not np.isfinite(row).all():
                raise MotionFormatError("a frame holds NaN or infinite values", self.path, ln, "finite numbers")
            big = np.abs(row) > MAX_ABS
            if big.any():
                raise MotionFormatError(f"a frame holds the value {row[np.argmax(big)]:g}", self.path, ln,
                                        f"a magnitude of at most {MAX_ABS:g}")
            self.rows += 1
            self.last_row_line = ln


def _lone_cr_to_lf(text, cr, lf):
    """``text`` with lone CRs (old Mac files) made LF; np.loadtxt takes CRLF as it is."""
    if cr in text and text.count(cr) != text.count(cr + lf):
        return text.replace(cr + lf, lf).replace(cr, lf)
    return text


def forward_kinematics(bvh: BvhData, frames: slice | np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World positions of every joint and End Site.

    Parameters
    ----------
    bvh : BvhData
    frames : slice or array of int, optional
        Frames to compute (all by default).

    Returns
    -------
    positions : ndarray, shape (n_frames, n_joints + n_end_sites, 3)
        File units; joints in file order, then End Sites in file order.
    rotations : ndarray, shape (n_frames, n_joints, 3, 3)
        World rotation matrix of each joint.
    """
    motion = bvh.motion if frames is None else bvh.motion[frames]
    plan = _FkPlan(bvh)
    n = motion.shape[0]
    pos = np.empty((n, plan.n_joints + len(bvh.end_sites), 3))
    rot = np.empty((n, plan.n_joints, 3, 3))
    for lo in range(0, n, plan.block):
        sl = slice(lo, min(n, lo + plan.block))
        p, r = plan.run(motion[sl])
        plan.store(pos[sl], p, r, range(len(bvh.end_sites)))
        rot[sl][:, plan.order] = r.transpose(3, 0, 1, 2)
    return pos, rot


def joint_positions(bvh: BvhData, end_sites: Sequence[int] = ()) -> np.ndarray:
    """World positions of the joints and the chosen End Sites, computed a block of frames at a
    time so no (n_frames, n_joints, 3, 3) rotation array is ever held.

    Parameters
    ----------
    bvh : BvhData
    end_sites : sequence of int
        Indices into ``bvh.end_sites`` to include, after the joints.

    Returns
    -------
    ndarray, shape (n_frames, n_joints + len(end_sites), 3)
        File units.
    """
    plan = _FkPlan(bvh)
    n = bvh.n_frames
    out = np.empty((n, plan.n_joints + len(end_sites), 3))
    for lo in range(0, n, plan.block):
        sl = slice(lo, min(n, lo + plan.block))
        p, r = plan.run(bvh.motion[sl])
        plan.store(out[sl], p, r, end_sites)
    return out


class _FkPlan:
    """Forward kinematics vectorised over frames and over the joints of each tree depth.

    The work arrays are joint-major with frames last, ``(J, 3, 3, F)`` and ``(J, 3, F)``, and the
    joints are renumbered by depth, so each depth is one contiguous slice: every product is a
    handful of numpy expressions over contiguous runs of frames, with a gather only for the
    parents (the frame-major (F, J, 3, 3) layout spent most of its time in strided copies and
    small batched matmuls: 2.3x faster on a CMU take, benchmarks/load_bvh.py). Local rotations
    are built for all joints sharing a rotation order at once; a wide skeleton costs a few numpy
    calls per depth, a deep chain one small step per level.
    """

    def __init__(self, bvh):
        self.bvh = bvh
        self.n_joints = nj = len(bvh.names)
        depth = np.zeros(nj, dtype=int)
        for j, p in enumerate(bvh.parents):
            depth[j] = 0 if p < 0 else depth[p] + 1
        #: file index of each work row (rows sorted by depth) and the row of each file index
        self.order = np.argsort(depth, kind="stable")
        self.row = np.empty(nj, dtype=int)
        self.row[self.order] = np.arange(nj)
        parents = np.asarray(bvh.parents, dtype=int).reshape(-1)
        bounds = np.concatenate([[0], np.flatnonzero(np.diff(depth[self.order])) + 1, [nj]]) if nj else [0]
        #: each row's parent row (-1 for the root); a depth's parents are a view of it
        self.parent_row = np.where(parents[self.order] < 0, -1, self.row[parents[self.order]]) if nj else parents
        self.n_levels = len(bounds) - 1
        # a deep tree is composed by pointer jumping and needs no list of its depths
        self.levels = [] if self.n_levels > _JUMP_DEPTH else [
            (slice(a, b), self.parent_row[a:b]) for a, b in zip(bounds[:-1], bounds[1:])]
        self._channels(bvh)
        self.offsets = np.asarray(bvh.offsets, dtype=float).reshape(-1, 3)[self.order]
        # about 8,000 joint-frames per block, the fastest of 2,000 to 1,000,000 on a CMU take: the
        # temporaries stay in cache; at least 4 frames so a deep chain (one Python step per level)
        # is walked few times
        self.block = max(4, 2**13 // max(1, nj))

    def _channels(self, bvh):
        starts = bvh.channel_slices() if self.n_joints else []
        groups: dict[str, tuple[list[int], list[list[int]]]] = {}
        pr: list[int] = []
        pc: list[int] = []
        pcol: list[int] = []
        for j, chans in enumerate(bvh.channels):
            axes, cols = "", []
            for c, name in enumerate(chans):
                kind, which = _CHANNELS[name.lower()]
                if kind == "pos":
                    pr.append(self.row[j])
                    pc.append(which)
                    pcol.append(starts[j] + c)
                else:
                    axes += which
                    cols.append(starts[j] + c)
            if axes:
                groups.setdefault(axes, ([], []))
                groups[axes][0].append(self.row[j])
                groups[axes][1].append(cols)
        self.groups = []
        for axes, (rs, cs) in groups.items():
            rows: Any = np.array(rs)  # an index array, or the slice it amounts to
            cols_a = np.array(cs)
            by_row = np.argsort(rows)  # rows in order: a group holding every joint is one slice
            rows, cols_a = rows[by_row], cols_a[by_row]
            whole = len(rows) and rows[-1] - rows[0] == len(rows) - 1
            self.groups.append((axes, slice(rows[0], rows[-1] + 1) if whole else rows, cols_a.T.copy()))
        rotated = np.zeros(self.n_joints, dtype=bool)
        for _, joints, _ in self.groups:
            rotated[joints] = True
        self.unrotated = np.flatnonzero(~rotated)
        self.pos_chan = (np.array(pr, dtype=int), np.array(pc, dtype=int), np.array(pcol, dtype=int))

    def run(self, motion):
        """Positions (J, 3, F) and world rotations (J, 3, 3, F) of one block of frames, rows in
        depth order (``self.order`` gives their file indices)."""
        f, nj = motion.shape[0], self.n_joints
        mt = np.ascontiguousarray(motion.T)  # (channels, F): each channel's frames contiguous
        local_r = np.empty((nj, 3, 3, f))
        if len(self.unrotated):
            local_r[self.unrotated] = np.eye(3)[:, :, None]
        for axes, rs, cols in self.groups:
            rad = np.deg2rad(mt[cols])  # (len(axes), joints, F)
            entries = _euler_entries(axes, np.cos(rad), np.sin(rad))
            for r in range(3):
                for c in range(3):
                    local_r[rs, r, c] = entries[r][c]
        local_t = np.empty((nj, 3, f))
        local_t[:] = self.offsets[:, :, None]
        pr, pc, pcol = self.pos_chan
        if len(pr):
            local_t[pr, pc] = mt[pcol]
        if self.n_levels > _JUMP_DEPTH:
            return _compose_by_jumping(local_r, local_t, self.parent_row)
        rot = np.empty_like(local_r)
        pos = np.empty_like(local_t)
        for sl, par in self.levels:
            if par[0] < 0:
                rot[sl], pos[sl] = local_r[sl], local_t[sl]
                continue
            rp = rot[par]
            rot[sl] = _rotate(rp, local_r[sl])
            pos[sl] = pos[par] + _apply(rp, local_t[sl])
        return pos, rot

    def store(self, out, pos, rot, which):
        """Write one block's joints (file order) and End Sites ``which`` into ``out``, shape
        (F, n_joints + len(which), 3)."""
        nj = self.n_joints
        out[:, :nj][:, self.order] = pos.transpose(2, 0, 1)
        which = list(which)
        if not which:
            return
        rows = self.row[np.array([self.bvh.end_sites[e][0] for e in which], dtype=int)]
        off = np.array([self.bvh.end_sites[e][1] for e in which], dtype=float)
        rp = rot[rows]
        ends = rp[:, :, 0] * off[:, 0, None, None]
        ends += rp[:, :, 1] * off[:, 1, None, None]
        ends += rp[:, :, 2] * off[:, 2, None, None]
        ends += pos[rows]
        out[:, nj:] = ends.transpose(2, 0, 1)


#: more tree depths than this are composed by pointer jumping (a deep chain would otherwise be one
#: Python step per level: 1.5 s for a 100,000-deep chain)
_JUMP_DEPTH = 64


def _compose_by_jumping(local_r, local_t, parent_row):
    """World rotations (J, 3, 3, F) and positions (J, 3, F) from local ones by pointer jumping:
    each round composes every joint's transform with its current ancestor's and moves the
    ancestor pointer up as far again, so ceil(log2(depth + 1)) vectorised rounds replace one step
    per level. ``parent_row`` (J,) is each row's parent row, -1 for the root."""
    rot, pos = local_r.copy(), local_t.copy()
    anc = parent_row.copy()
    live = np.flatnonzero(anc >= 0)
    while len(live):
        a = anc[live]
        ra = rot[a]  # every gather reads the previous round's values before any is written
        pos[live] = pos[a] + _apply(ra, pos[live])
        rot[live] = _rotate(ra, rot[live])
        anc[live] = anc[a]
        live = live[anc[live] >= 0]
    return pos, rot


def _rotate(a, b):
    """``a @ b`` for stacks of 3 x 3 matrices laid out (n, 3, 3, F).

    einsum is 1.5-1.9x faster than three broadcast products over long runs of frames (a depth of
    3-5 joints, 264 frames); with a few frames per joint, batched matmul is 3x faster than einsum.
    """
    if a.shape[-1] > 8:
        return np.einsum("nijf,njkf->nikf", a, b)
    return np.moveaxis(np.moveaxis(a, 3, 1) @ np.moveaxis(b, 3, 1), 1, 3)


def _apply(a, v):
    """``a @ v`` for matrices (n, 3, 3, F) and vectors (n, 3, F), as :func:`_rotate` chooses."""
    if a.shape[-1] > 8:
        return np.einsum("nijf,njf->nif", a, v)
    return np.moveaxis((np.moveaxis(a, 3, 1) @ np.moveaxis(v, 2, 1)[..., None])[..., 0], 1, 2)


_PLANE = {"X": (1, 2), "Y": (2, 0), "Z": (0, 1)}  # the columns an elementary rotation mixes


def _euler_entries(axes, cos, sin):
    """The nine entries of the intrinsic rotation ``R(axes[0]) @ R(axes[1]) @ ...``, as a 3 x 3
    nested list of arrays shaped like ``cos[k]`` (or the constants 0.0 and 1.0 where an entry
    stays one); the same matrices as ``euler_matrices(axes, ...)``.

    Each elementary rotation mixes two columns of the product so far, and the entries that are
    still 0 or 1 are folded: three axes cost about 20 array operations on contiguous runs of
    frames, 1.6x faster than mixing whole (n, 3) columns.
    """
    m = [[1.0 if r == c else 0.0 for c in range(3)] for r in range(3)]
    for k, ax in enumerate(axes):
        i, j = _PLANE[ax]
        c, s = cos[k], sin[k]
        for r in range(3):
            a, b = m[r][i], m[r][j]
            m[r][i] = _plus(_times(a, c), _times(b, s))
            m[r][j] = _plus(_times(b, c), _times(a, s), negate=True)
    return m


def _times(x, f):
    """``x * f`` for an entry ``x`` (array, 0.0 or 1.0); None for zero."""
    if isinstance(x, float):
        return None if x == 0.0 else f
    return x * f


def _plus(x, y, negate=False):
    """``x + y`` (``x - y`` with ``negate``) where None is zero; 0.0 if both are."""
    if y is None:
        return 0.0 if x is None else x
    if x is None:
        return -y if negate else y
    return x - y if negate else x + y


def format_bvh(bvh: BvhData, precision: int = 6) -> str:
    """BVH text of ``bvh`` (tab-indented, LF line ends, one End Site per leaf joint)."""
    out = ["HIERARCHY"]
    children: dict[int, list[int]] = {j: [] for j in range(len(bvh.names))}
    for j, p in enumerate(bvh.parents):
        if p >= 0:
            children[p].append(j)
    ends: dict[int, list[np.ndarray]] = {}
    for p, off in bvh.end_sites:
        ends.setdefault(p, []).append(off)
    fmt = f"{{:.{precision}f}}"

    # an explicit stack rather than recursion: a 5,000-deep chain must not hit Python's limit
    stack = [("open", 0, 0)]
    while stack:
        what, j, depth = stack.pop()
        ind = "\t" * depth
        if what == "close":
            offs = ends.get(j, [])
            if not children[j] and not offs:
                offs = [np.zeros(3)]  # every leaf carries an End Site, as readers expect
            for off in offs:
                out.append(f"{ind}\tEnd Site")
                out.append(f"{ind}\t{{")
                out.append(f"{ind}\t\tOFFSET " + " ".join(fmt.format(v) for v in off))
                out.append(f"{ind}\t}}")
            out.append(ind + "}")
            continue
        out.append(f"{ind}{'ROOT' if bvh.parents[j] < 0 else 'JOINT'} {bvh.names[j]}")
        out.append(ind + "{")
        out.append(f"{ind}\tOFFSET " + " ".join(fmt.format(v) for v in bvh.offsets[j]))
        out.append(f"{ind}\tCHANNELS {len(bvh.channels[j])} " + " ".join(bvh.channels[j]))
        stack.append(("close", j, depth))
        for c in reversed(children[j]):
            stack.append(("open", c, depth + 1))
    out.append("MOTION")
    out.append(f"Frames: {bvh.n_frames}")
    out.append(f"Frame Time: {bvh.frame_time:.8f}")
    body = np.char.mod(f"%.{precision}f", np.asarray(bvh.motion, dtype=float))
    out.extend(" ".join(row) for row in body)
    return "\n".join(out) + "\n"


def write_bvh(bvh: BvhData, path: str | os.PathLike[str], precision: int = 6) -> None:
    """Write ``bvh`` to ``path`` atomically (a temporary file beside it, then a rename)."""
    from motionviewer.core.io.atomic import atomic_write_text

    atomic_write_text(path, format_bvh(bvh, precision))
