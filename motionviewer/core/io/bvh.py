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

import os
import re
from dataclasses import dataclass, field

import numpy as np

from motionviewer.core.errors import MotionFormatError
# numpy Euler matrices: scipy.spatial.transform costs about 0.2 s of a fresh process (benchmarks/startup_cli.py)
from motionviewer.core.lite import euler_matrices
# the text helpers live in files.py (asfamc.py uses them too); re-exported for old imports
from motionviewer.core.io.files import decode_text, read_file_bytes, split_lines

__all__ = ["BvhData", "read_bvh", "parse_bvh", "forward_kinematics", "write_bvh", "format_bvh",
           "read_file_bytes", "decode_text", "split_lines"]

_CHANNELS = {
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

    names: list
    parents: list
    offsets: np.ndarray
    channels: list
    end_sites: list = field(default_factory=list)
    frame_time: float = 1 / 30
    motion: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))

    @property
    def n_frames(self) -> int:
        return self.motion.shape[0]

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def channel_slices(self):
        """Start index of each joint's channels in a motion row, shape (n_joints,)."""
        counts = np.array([len(c) for c in self.channels], dtype=int)
        return np.concatenate([[0], np.cumsum(counts)[:-1]])


def read_bvh(path) -> BvhData:
    """Read a BVH file.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    BvhData

    Raises
    ------
    MotionFormatError
        If the file cannot be opened or is not valid BVH.
    """
    path = os.fspath(path)
    raw = read_file_bytes(path, "BVH")
    return parse_bvh(raw, path)


def parse_bvh(data, path=None) -> BvhData:
    """Parse BVH text (``str`` or ``bytes``); ``path`` only names the source in errors."""
    text = decode_text(bytes(data), path) if isinstance(data, (bytes, bytearray, memoryview)) else str(data)
    lines = split_lines(text)
    if not any(line.strip() for line in lines):
        raise MotionFormatError("is empty", path, 1, "the word HIERARCHY")
    parser = _HierarchyParser(lines, path)
    bvh, motion_line = parser.parse()
    bvh.frame_time, bvh.motion = _parse_motion(lines, motion_line, sum(len(c) for c in bvh.channels), path)
    return bvh


class _HierarchyParser:
    def __init__(self, lines, path):
        self.path = path
        self.lines = lines
        self.tokens = []  # (token, 1-based line)
        self.motion_line = None
        for i, line in enumerate(lines):
            parts = line.split()
            if parts and parts[0].upper() == "MOTION":
                self.motion_line = i
                break
            self.tokens.extend((t, i + 1) for t in parts)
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
        names, parents, offsets, channels, end_sites = [], [], [], [], []
        seen = {}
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
                self._open_joint(names, parents, offsets, channels, seen, current, line)
                stack.append(("joint", len(names) - 1, line))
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
        return BvhData(names, parents, np.array(offsets, dtype=float).reshape(-1, 3), channels, end_sites), self.motion_line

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
        chans = []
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


def _parse_motion(lines, motion_line, n_channels, path):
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
    rows = []
    row_lines = []
    for k in range(i, len(lines)):
        s = lines[k]
        if s.strip():
            rows.append(s)
            row_lines.append(k + 1)
    if len(rows) < n_frames:
        where = row_lines[-1] if row_lines else i
        raise MotionFormatError(
            f"declares {n_frames} frames but has {len(rows)} (truncated?)", path, where, f"{n_frames} lines of {n_channels} values")
    if len(rows) > n_frames:
        raise MotionFormatError(
            f"declares {n_frames} frames but has {len(rows)} lines of motion", path, row_lines[n_frames], f"{n_frames} lines")
    if n_channels == 0:
        return frame_time, np.zeros((n_frames, 0))
    split = [s.split() for s in rows]
    # checked per row, not only in total: a short row followed by a long one would otherwise
    # reshape silently into shifted channels
    for parts, ln in zip(split, row_lines):
        if len(parts) != n_channels:
            raise MotionFormatError(f"a frame has {len(parts)} values", path, ln, f"{n_channels} values, one per channel")
    try:
        values = np.array(split, dtype=np.float64)
    except ValueError:
        values = np.empty((n_frames, n_channels))
        for r, (parts, ln) in enumerate(zip(split, row_lines)):
            for c, t in enumerate(parts):
                try:
                    values[r, c] = float(t)
                except ValueError:
                    raise MotionFormatError(f"value {t[:30]!r} is not a number", path, ln, "numbers") from None
    bad = ~np.isfinite(values)
    if bad.any():
        r = int(np.argwhere(bad)[0, 0])
        raise MotionFormatError("a frame holds NaN or infinite values", path, row_lines[r], "finite numbers")
    big = np.abs(values) > MAX_ABS
    if big.any():
        r, c = (int(x) for x in np.argwhere(big)[0])
        raise MotionFormatError(f"a frame holds the value {values[r, c]:g}", path, row_lines[r],
                                f"a magnitude of at most {MAX_ABS:g}")
    return frame_time, values


def forward_kinematics(bvh: BvhData, frames=None):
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
    n_frames = motion.shape[0]
    n_joints = len(bvh.names)
    starts = bvh.channel_slices()
    pos = np.empty((n_frames, n_joints + len(bvh.end_sites), 3))
    rot = np.empty((n_frames, n_joints, 3, 3))
    eye = np.broadcast_to(np.eye(3), (n_frames, 3, 3))
    for j in range(n_joints):
        chans = bvh.channels[j]
        s = starts[j]
        local_t = np.broadcast_to(bvh.offsets[j], (n_frames, 3)).copy()
        axes, cols = "", []
        for c, name in enumerate(chans):
            kind, which = _CHANNELS[name.lower()]
            if kind == "pos":
                local_t[:, which] = motion[:, s + c]
            else:
                axes += which
                cols.append(s + c)
        local_r = euler_matrices(axes, motion[:, cols], degrees=True) if axes else eye
        p = bvh.parents[j]
        if p < 0:
            rot[:, j] = local_r
            pos[:, j] = local_t
        else:
            rot[:, j] = rot[:, p] @ local_r
            pos[:, j] = pos[:, p] + np.einsum("fij,fj->fi", rot[:, p], local_t)
    for e, (p, off) in enumerate(bvh.end_sites):
        pos[:, n_joints + e] = pos[:, p] + rot[:, p] @ off
    return pos, rot


def format_bvh(bvh: BvhData, precision: int = 6) -> str:
    """BVH text of ``bvh`` (tab-indented, LF line ends, one End Site per leaf joint)."""
    out = ["HIERARCHY"]
    children = {j: [] for j in range(len(bvh.names))}
    for j, p in enumerate(bvh.parents):
        if p >= 0:
            children[p].append(j)
    ends = {}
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


def write_bvh(bvh: BvhData, path, precision: int = 6) -> None:
    """Write ``bvh`` to ``path`` atomically (a temporary file beside it, then a rename)."""
    from motionviewer.core.io.atomic import atomic_write_text

    atomic_write_text(path, format_bvh(bvh, precision))
