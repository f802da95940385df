"""CMU / Acclaim ASF (skeleton) and AMC (motion) reading and forward kinematics.

The ASF names the bones, their rest directions and lengths, their local axes and degrees of
freedom, and the hierarchy; an AMC gives, per frame, the value of every degree of freedom.

Conventions (those of CMU's own ASF/AMC viewer, which made the files):

- A bone's local frame is ``C``, the rotation of its ``axis`` angles composed in the ``axis``
  order (``XYZ``: about X first, then Y, then Z, about fixed axes, i.e. ``C = Rz @ Ry @ Rx``).
- A frame's rotation ``M`` composes the bone's rotation dofs in the order the ``dof`` line lists
  them, the same way (``dof rx ry rz`` is ``Rz @ Ry @ Rx``, which is what CMU's viewer always
  does; other dof orders are read as the order of application, the natural generalisation).
  The local rotation is ``L = C @ M @ C^-1``, the world rotation ``R = R_parent @ L``.
- The bone's tip is ``start + R @ (direction * length)``; the start is its parent's tip (the root's
  position for the bones that hang from the root). A ``tx ty tz`` dof moves the tip by
  ``R_parent @ C @ t``, an ``l`` dof adds to the length.
- The root: translation from the AMC's ``tx ty tz`` (the ASF ``position`` where a component has no
  dof), rotation ``C_root @ M @ C_root^-1`` with ``C_root`` from ``orientation`` in the ``axis`` order,
  ``M`` from the rotation entries of ``order`` in their listed order.
- ``limits`` are read and checked for count, but not applied: CMU takes exceed them now and then,
  and clamping would change the recorded motion.

Joints of the returned :class:`~motionviewer.core.motion.Motion`: a CMU bone's *end* is the next
joint (``lfemur`` ends at the knee), so each joint is named after the bone that **starts** there:
``root`` at the root, ``lfemur`` at the hip, ``ltibia`` at the knee, ``lfoot`` at the ankle,
``ltoes`` at the ball of the foot, ``lhumerus`` at the shoulder, ``lradius`` at the elbow,
``lwrist`` at the wrist. This is exactly the layout of the CMU BVH conversions (``LeftUpLeg`` sits
where ``lfemur`` starts), so the canonical mapping reads both alike. The tip of each leaf bone
(``ltoes``, ``lfingers``, ``lthumb``, ``head`` ...) becomes an end site named ``<bone>_End``.

Units: the ASF says its unit, so nothing is guessed: ``:units length 0.45`` means the file's
lengths divided by 0.45 are inches, so metres per file unit is ``0.0254 / 0.45``.
"""

from __future__ import annotations

import logging
import os
import re
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.spatial.transform import Rotation

from motionviewer.core.errors import MotionFormatError
from motionviewer.core.io.bvh import MAX_ABS
from motionviewer.core.io.files import decode_text, read_file_bytes, split_lines
from motionviewer.core.motion import Motion

__all__ = [
    "AsfBone", "AsfSkeleton", "AmcData", "read_asf", "parse_asf", "read_amc", "parse_amc",
    "forward_kinematics", "load_asf_amc", "find_asf", "CMU_ASF_MAPPING", "DEFAULT_FPS",
]

log = logging.getLogger(__name__)

#: AMC files carry no frame rate; CMU captured at 120 fps
DEFAULT_FPS = 120.0
#: the canonical slots where a CMU ASF skeleton has a choice, and the bone that matches the CMU
#: BVH conversions: ``thorax`` starts where BVH ``Spine1`` sits and ``lowerneck`` where ``Neck``
#: sits (checked on 01_01: every mapped bone then points the same way in both files, to 0.001
#: degrees). The built-in mapping picks the same bones; pass this as ``user=`` to
#: :func:`~motionviewer.core.skeleton.find_mapping` to pin them.
CMU_ASF_MAPPING = {
    "spine": "thorax", "neck": "lowerneck",
}
_DOFS = ("rx", "ry", "rz", "tx", "ty", "tz", "l")
_ROOT_ORDER = ("rx", "ry", "rz", "tx", "ty", "tz")
_BONE_FIELDS = ("id", "name", "direction", "length", "axis", "dof", "limits", "bodymass", "cofmass")
_LIMIT = re.compile(r"\(\s*([^\s()]+)\s+([^\s()]+)\s*\)")
_AXIS_ORDERS = {"".join(p) for p in ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")}


@dataclass
class AsfBone:
    """One bone of an ASF skeleton.

    Attributes
    ----------
    name : str
    direction : ndarray, shape (3,)
        Unit rest direction in world axes.
    length : float
        File units.
    axis : ndarray, shape (3,)
        Local-frame angles in the ASF's angle unit.
    axis_order : str
        e.g. ``"XYZ"``.
    dofs : tuple of str
        Subset of ``rx ry rz tx ty tz l`` in AMC order.
    limits : list of (float, float)
        One pair per dof (empty when the ASF gives none).
    line : int
        Line of the bone's ``begin``.
    """

    name: str
    direction: np.ndarray
    length: float
    axis: np.ndarray = field(default_factory=lambda: np.zeros(3))
    axis_order: str = "XYZ"
    dofs: tuple = ()
    limits: list = field(default_factory=list)
    line: int = 0


@dataclass
class AsfSkeleton:
    """The contents of an ASF file.

    Attributes
    ----------
    name : str
    length_unit : float
        The ``:units length`` multiplier (file length / length_unit = inches).
    degrees : bool
        Angles in degrees (``angle deg``, the default) or radians.
    root_order : tuple of str
        The root's AMC values, in order (e.g. ``("tx", "ty", "tz", "rx", "ry", "rz")``).
    root_axis_order : str
    root_position : ndarray, shape (3,)
    root_orientation : ndarray, shape (3,)
    bones : dict of str to AsfBone
        In ``:bonedata`` order.
    parent : dict of str to str
        Parent of each bone in the hierarchy (``"root"`` for the top bones).
    order : list of str
        Bones in the hierarchy, parents before children (depth first, children in listed order).
    path : str or None
    """

    name: str = "asf"
    length_unit: float = 1.0
    degrees: bool = True
    root_order: tuple = _ROOT_ORDER[3:] + _ROOT_ORDER[:3]
    root_axis_order: str = "XYZ"
    root_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    root_orientation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    bones: dict = field(default_factory=dict)
    parent: dict = field(default_factory=dict)
    order: list = field(default_factory=list)
    path: str | None = None

    @property
    def metres_per_unit(self) -> float:
        """Metres per file length unit: ``0.0254 / length_unit``."""
        return 0.0254 / self.length_unit

    def n_values(self, bone: str) -> int:
        """Values an AMC line gives for ``bone`` (``"root"`` included)."""
        return len(self.root_order) if bone == "root" else len(self.bones[bone].dofs)


@dataclass
class AmcData:
    """The contents of an AMC file.

    Attributes
    ----------
    frame_numbers : ndarray of int, shape (n_frames,)
    values : dict of str to ndarray, shape (n_frames, n_dofs)
        Per bone (``"root"`` included), in the ASF's dof order, angles as in the file.
    degrees : bool
        From ``:DEGREES`` / ``:RADIANS`` (the ASF's angle unit where the AMC says neither).
    path : str or None
    """

    frame_numbers: np.ndarray
    values: dict
    degrees: bool = True
    path: str | None = None

    @property
    def n_frames(self) -> int:
        return len(self.frame_numbers)


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


def _strip_comment(line: str) -> str:
    k = line.find("#")
    return line if k < 0 else line[:k]


def _numbers(tokens, n, what, path, line):
    if len(tokens) < n:
        raise MotionFormatError(f"{what} has {len(tokens)} values", path, line, f"{n} numbers")
    out = []
    for t in tokens[:n]:
        try:
            v = float(t)
        except ValueError:
            raise MotionFormatError(f"{what}: {t[:30]!r} is not a number", path, line, f"{n} numbers") from None
        if not np.isfinite(v):
            raise MotionFormatError(f"{what} is {t}", path, line, "finite numbers")
        if abs(v) > MAX_ABS:
            raise MotionFormatError(f"{what} is {t}", path, line, f"a magnitude of at most {MAX_ABS:g}")
        out.append(v)
    return np.array(out)


def read_asf(path: str | os.PathLike[str]) -> AsfSkeleton:
    """Read an ASF skeleton file.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    AsfSkeleton

    Raises
    ------
    MotionFormatError
        With the file, the line and what was expected, for any problem.
    """
    path = os.fspath(path)
    return parse_asf(read_file_bytes(path, "ASF"), path)


def parse_asf(data: str | bytes, path: str | os.PathLike[str] | None = None) -> AsfSkeleton:
    """Parse ASF text (``str`` or ``bytes``); ``path`` only names the source in errors."""
    if isinstance(data, (bytes, bytearray, memoryview)):
        text = decode_text(bytes(data), path, "ASF", "':version', ':units', ':root', ':bonedata', ':hierarchy'")
    else:
        text = str(data)
    lines = [(i + 1, _strip_comment(s).split()) for i, s in enumerate(split_lines(text))]
    lines = [(n, t) for n, t in lines if t]
    if not lines:
        raise MotionFormatError("is empty", path, 1, "ASF keywords (':units', ':root', ':bonedata', ':hierarchy')")
    sk = AsfSkeleton(path=None if path is None else os.fspath(path))
    sections: dict[str, tuple[int, list[str], list[tuple[int, list[str]]]]] = {}  # key: (line, words, lines)
    k = 0
    while k < len(lines):
        n, toks = lines[k]
        key = toks[0].lower()
        if not key.startswith(":"):
            raise MotionFormatError(f"found {toks[0][:40]!r} outside any section", path, n,
                                    "a keyword such as ':root' or ':bonedata'")
        end = k + 1
        while end < len(lines) and not lines[end][1][0].startswith(":"):
            end += 1
        if key in sections and key != ":documentation":
            raise MotionFormatError(f"section {toks[0]} appears twice (first on line {sections[key][0]})", path, n,
                                    "each section once")
        sections[key] = (n, toks, lines[k + 1:end])
        k = end
    for key in (":root", ":bonedata", ":hierarchy"):
        if key not in sections:
            raise MotionFormatError(f"has no {key} section", path, lines[-1][0], f"a {key} section")
    if ":name" in sections:
        toks = sections[":name"][1]
        sk.name = " ".join(toks[1:]) or sk.name
    if ":units" in sections:
        _parse_units(sk, sections[":units"], path)
    _parse_root(sk, sections[":root"], path)
    _parse_bonedata(sk, sections[":bonedata"], path)
    _parse_hierarchy(sk, sections[":hierarchy"], path)
    return sk


def _parse_units(sk, section, path):
    n0, head, body = section
    entries = ([(n0, head[1:])] if len(head) > 1 else []) + body  # ":units length 0.45" on one line too
    for n, toks in entries:
        if len(toks) < 2:
            raise MotionFormatError(f"units entry {' '.join(toks)!r} has no value", path, n, "'mass|length|angle <value>'")
        what, value = toks[0].lower(), toks[1]
        if what == "angle":
            if value.lower() not in ("deg", "rad"):
                raise MotionFormatError(f"angle unit {value!r}", path, n, "'deg' or 'rad'")
            sk.degrees = value.lower() == "deg"
        elif what in ("length", "mass"):
            v = _numbers([value], 1, f"units {what}", path, n)[0]
            if v <= 0:
                raise MotionFormatError(f"units {what} is {value}", path, n, "a positive number")
            if what == "length":
                sk.length_unit = float(v)
        else:
            log.info("%s:%d: ignoring unknown unit %r", path, n, toks[0])


def _parse_order(tokens, path, n):
    order = tuple(t.lower() for t in tokens)
    for t in order:
        if t not in _ROOT_ORDER:
            raise MotionFormatError(f"root order entry {t!r}", path, n, "TX TY TZ RX RY RZ in some order")
    if len(set(order)) != len(order):
        raise MotionFormatError("root order lists a channel twice", path, n, "each of TX TY TZ RX RY RZ at most once")
    return order


def _axis_order(token, path, n):
    order = token.upper()
    if order not in _AXIS_ORDERS:
        raise MotionFormatError(f"axis order {token!r}", path, n, "an order of X, Y and Z such as 'XYZ'")
    return order


def _parse_root(sk, section, path):
    n0, _, body = section
    seen = set()
    for n, toks in body:
        key = toks[0].lower()
        if key == "order":
            sk.root_order = _parse_order(toks[1:], path, n)
        elif key == "axis":
            if len(toks) != 2:
                raise MotionFormatError("root axis needs one order", path, n, "'axis XYZ'")
            sk.root_axis_order = _axis_order(toks[1], path, n)
        elif key == "position":
            sk.root_position = _numbers(toks[1:], 3, "root position", path, n)
        elif key == "orientation":
            sk.root_orientation = _numbers(toks[1:], 3, "root orientation", path, n)
        else:
            raise MotionFormatError(f"unknown root entry {toks[0]!r}", path, n, "order, axis, position or orientation")
        seen.add(key)
    if "order" not in seen:
        log.info("%s:%d: the root has no 'order'; assuming TX TY TZ RX RY RZ", path, n0)


def _parse_bonedata(sk, section, path):
    _, _, body = section
    k = 0
    while k < len(body):
        n, toks = body[k]
        if toks[0].lower() != "begin":
            raise MotionFormatError(f"found {toks[0][:40]!r}", path, n, "'begin' of a bone")
        begin = n
        fields: dict[str, tuple] = {}  # entry: (line, words[, lines used])
        k += 1
        while True:
            if k >= len(body):
                raise MotionFormatError("a bone is not closed", path, begin, "'end' after the bone's entries")
            n, toks = body[k]
            key = toks[0].lower()
            if key == "end":
                k += 1
                break
            if key == "begin":
                raise MotionFormatError("a bone begins inside another", path, n, f"'end' of the bone begun on line {begin}")
            if key == "limits":
                # a limits entry runs over the following lines, one "(low high)" pair each
                text = " ".join(toks[1:])
                lines_used = [n]
                while k + 1 < len(body) and body[k + 1][1][0].startswith("("):
                    k += 1
                    text += " " + " ".join(body[k][1])
                    lines_used.append(body[k][0])
                fields["limits"] = (n, text, lines_used)
            elif key in _BONE_FIELDS:
                if key in fields:
                    raise MotionFormatError(f"bone entry {toks[0]!r} appears twice", path, n, "each entry once")
                fields[key] = (n, toks[1:])
            else:
                raise MotionFormatError(f"unknown bone entry {toks[0]!r}", path, n,
                                        "id, name, direction, length, axis, dof, limits")
            k += 1
        bone = _make_bone(fields, begin, path)
        if bone.name == "root" or bone.name in sk.bones:
            first = "the root" if bone.name == "root" else f"line {sk.bones[bone.name].line}"
            raise MotionFormatError(f"bone name {bone.name!r} is used twice (first by {first})", path,
                                    fields["name"][0], "unique bone names")
        sk.bones[bone.name] = bone


def _make_bone(fields, begin, path):
    for need in ("name", "direction", "length"):
        if need not in fields:
            raise MotionFormatError(f"a bone has no {need}", path, begin, f"a '{need}' entry between begin and end")
    n, toks = fields["name"]
    if len(toks) != 1:
        raise MotionFormatError("a bone name must be one word", path, n, "'name <word>'")
    name = toks[0]
    n, toks = fields["direction"]
    direction = _numbers(toks, 3, f"direction of {name}", path, n)
    norm = float(np.linalg.norm(direction))
    n, toks = fields["length"]
    length = float(_numbers(toks, 1, f"length of {name}", path, n)[0])
    if length < 0:
        raise MotionFormatError(f"length of {name} is {length}", path, n, "a length of at least 0")
    if norm <= 1e-12:
        if length > 0:
            raise MotionFormatError(f"direction of {name} is zero", path, fields["direction"][0], "a non-zero direction")
    else:
        direction = direction / norm  # exported directions are unit to ~6 digits; make them exact
    axis, axis_order = np.zeros(3), "XYZ"
    if "axis" in fields:
        n, toks = fields["axis"]
        axis = _numbers(toks, 3, f"axis of {name}", path, n)
        if len(toks) != 4:
            raise MotionFormatError(f"axis of {name} has {len(toks)} entries", path, n, "three angles and an order, e.g. '0 0 20 XYZ'")
        axis_order = _axis_order(toks[3], path, n)
    dofs: tuple[str, ...] = ()
    if "dof" in fields:
        n, toks = fields["dof"]
        dofs = tuple(t.lower() for t in toks)
        for d in dofs:
            if d not in _DOFS:
                raise MotionFormatError(f"dof {d!r} of {name}", path, n, "rx, ry, rz, tx, ty, tz or l")
        if len(set(dofs)) != len(dofs):
            raise MotionFormatError(f"a dof of {name} is listed twice", path, n, "each dof once")
    limits = []
    if "limits" in fields:
        n, text, used = fields["limits"]
        pairs = _LIMIT.findall(text)
        rest = _LIMIT.sub("", text).strip()
        if rest or len(pairs) != len(dofs):
            raise MotionFormatError(f"limits of {name} give {_plural(len(pairs), 'pair')}"
                                    f"{' and ' + repr(rest[:30]) if rest else ''}",
                                    path, n, f"{_plural(len(dofs), 'pair')} '(low high)', one per dof")
        for lo, hi in pairs:
            try:
                limits.append((float(lo), float(hi)))
            except ValueError:
                raise MotionFormatError(f"limits of {name}: ({lo} {hi}) is not a pair of numbers", path, n,
                                        "'(low high)' numbers") from None
    return AsfBone(name, direction, length, axis, axis_order, dofs, limits, begin)


def _parse_hierarchy(sk, section, path):
    n0, _, body = section
    if not body or body[0][1][0].lower() != "begin":
        where = body[0][0] if body else n0
        raise MotionFormatError("the hierarchy does not open with 'begin'", path, where, "'begin'")
    children: dict[str, list[str]] = {"root": []}
    first_line: dict[str, int] = {}  # first hierarchy line of each parent, to point at a cycle
    closed = False
    for n, toks in body[1:]:
        if toks[0].lower() == "end":
            closed = True
            if len(toks) > 1:
                raise MotionFormatError("found words after 'end'", path, n, "'end' alone")
            continue
        if closed:
            raise MotionFormatError(f"found {toks[0][:40]!r} after the hierarchy's end", path, n, "another ':' section")
        par = toks[0]
        if par != "root" and par not in sk.bones:
            raise MotionFormatError(f"hierarchy names {par!r}, which is not a bone", path, n,
                                    "root or a bone of :bonedata")
        if len(toks) < 2:
            raise MotionFormatError(f"hierarchy line for {par!r} lists no children", path, n, "'parent child ...'")
        for child in toks[1:]:
            if child == "root":
                raise MotionFormatError("the root appears as a child", path, n, "the root at the top")
            if child not in sk.bones:
                raise MotionFormatError(f"hierarchy names {child!r}, which is not a bone", path, n,
                                        "bones of :bonedata")
            if child in sk.parent:
                raise MotionFormatError(f"bone {child!r} has two parents ({sk.parent[child]!r} and {par!r})", path, n,
                                        "one parent per bone")
            if child == par:
                raise MotionFormatError(f"bone {child!r} is its own parent", path, n, "a tree")
            sk.parent[child] = par
            children.setdefault(par, []).append(child)
            children.setdefault(child, [])
        first_line.setdefault(par, n)
    if not closed:
        raise MotionFormatError("the hierarchy is not closed", path, body[-1][0], "'end'")
    # iterative depth-first walk: a 5,000-deep chain must not hit Python's recursion limit
    order = []
    stack = list(reversed(children["root"]))
    while stack:
        b = stack.pop()
        order.append(b)
        stack.extend(reversed(children.get(b, [])))
    reached = set(order)
    cyclic = [b for b in sk.parent if b not in reached]
    if cyclic:
        line = min(first_line.get(sk.parent[b], n0) for b in cyclic)
        raise MotionFormatError(f"the hierarchy has a cycle through {', '.join(sorted(cyclic)[:6])}", path, line,
                                "a tree hanging from root")
    missing = [b for b in sk.bones if b not in reached]
    if missing:
        log.warning("%s: bones not in the hierarchy are left out: %s", path, ", ".join(missing))
    sk.order = order


def find_asf(amc_path: str | os.PathLike[str]) -> str:
    """The skeleton file of an AMC: ``<subject>.asf`` beside it (``01.asf`` for ``01_01.amc``),
    else ``<stem>.asf``, else the only ``.asf`` in its folder.

    Raises
    ------
    MotionFormatError
        Naming the files tried.
    """
    amc_path = os.fspath(amc_path)
    folder = os.path.dirname(os.path.abspath(amc_path))
    stem = os.path.splitext(os.path.basename(amc_path))[0]
    tried = []
    for cand in dict.fromkeys([stem.split("_")[0], stem]):
        for ext in (".asf", ".ASF"):
            p = os.path.join(folder, cand + ext)
            tried.append(os.path.basename(p))
            if os.path.isfile(p):
                return p
    try:
        asfs = [f for f in os.listdir(folder) if f.lower().endswith(".asf")]
    except OSError:
        asfs = []
    if len(asfs) == 1:
        return os.path.join(folder, asfs[0])
    raise MotionFormatError(f"no skeleton file beside it (tried {', '.join(tried[::2])})", amc_path, None,
                            "the subject's .asf next to the .amc, or asf=<path>")


def read_amc(path: str | os.PathLike[str], skeleton: AsfSkeleton) -> AmcData:
    """Read an AMC motion file against its skeleton.

    Parameters
    ----------
    path : str or os.PathLike
    skeleton : AsfSkeleton

    Returns
    -------
    AmcData

    Raises
    ------
    MotionFormatError
        For an unknown bone, a wrong number of values, a missing bone in a frame, non-numeric or
        non-finite values, or no frames; with the line.
    """
    path = os.fspath(path)
    return parse_amc(read_file_bytes(path, "AMC"), skeleton, path)


def _amc_values(rows, where, counts, n_frames, path) -> dict:
    """Each bone's values as a (n_frames, dofs) float array, checked: numbers, finite, bounded.

    ``rows[b]`` holds bone ``b``'s tokens per frame and ``where[b]`` their line numbers (for the
    error that names the first bad value).
    """
    values = {}
    for b in counts:
        if counts[b] == 0:
            values[b] = np.zeros((n_frames, 0))
            continue
        try:
            arr = np.array(rows[b], dtype=np.float64)
        except ValueError:
            arr = np.empty((n_frames, counts[b]))
            for r, (toks, n) in enumerate(zip(rows[b], where[b])):
                for c, t in enumerate(toks):
                    try:
                        arr[r, c] = float(t)
                    except ValueError:
                        raise MotionFormatError(f"value {t[:30]!r} of {b} is not a number", path, n, "numbers") from None
        bad = ~np.isfinite(arr)
        if bad.any():
            r = int(np.argwhere(bad)[0, 0])
            raise MotionFormatError(f"{b} holds NaN or infinite values", path, where[b][r], "finite numbers")
        big = np.abs(arr) > MAX_ABS
        if big.any():
            r, c = (int(x) for x in np.argwhere(big)[0])
            raise MotionFormatError(f"{b} holds the value {arr[r, c]:g}", path, where[b][r],
                                    f"a magnitude of at most {MAX_ABS:g}")
        values[b] = arr
    return values


def parse_amc(data: str | bytes, skeleton: AsfSkeleton, path: str | os.PathLike[str] | None = None) -> AmcData:
    """Parse AMC text (``str`` or ``bytes``) against ``skeleton``; ``path`` only names the source."""
    if isinstance(data, (bytes, bytearray, memoryview)):
        text = decode_text(bytes(data), path, "AMC", "':FULLY-SPECIFIED', ':DEGREES' and frames")
    else:
        text = str(data)
    degrees = skeleton.degrees
    counts = {"root": len(skeleton.root_order)}
    for b in skeleton.order:
        counts[b] = len(skeleton.bones[b].dofs)
    expected_bones = [b for b in counts if counts[b] > 0]
    rows: dict[str, list[list[str]]] = {b: [] for b in counts}
    where: dict[str, list[int]] = {b: [] for b in counts}
    frame_numbers: list[int] = []
    frame_lines: list[int] = []
    current: set[str] | None = None  # bones given in the current frame
    last_line = 0

    def close_frame(n):
        if current is None:
            return
        lacking = [b for b in expected_bones if b not in current]
        if lacking:
            raise MotionFormatError(f"frame {frame_numbers[-1]} gives no values for {', '.join(lacking[:5])}"
                                    f"{' ...' if len(lacking) > 5 else ''}", path, n,
                                    "a line for every bone with dofs (the file is fully specified)")

    for i, raw_line in enumerate(split_lines(text)):
        n = i + 1
        toks = _strip_comment(raw_line).split()
        if not toks:
            continue
        last_line = n
        head = toks[0]
        if head.startswith(":"):
            if frame_numbers:
                raise MotionFormatError(f"keyword {head!r} after the first frame", path, n, "a bone line or a frame number")
            up = head.upper()
            if up == ":DEGREES":
                degrees = True
            elif up == ":RADIANS":
                degrees = False
            elif up != ":FULLY-SPECIFIED":
                log.info("%s:%d: ignoring AMC keyword %s", path, n, head)
            continue
        if len(toks) == 1 and head.isdigit() and head.isascii():
            close_frame(n)
            # beyond int64 (10^19) the frame numbers cannot be stored; no capture numbers 10^12 frames
            if len(head.lstrip("0")) > 12:
                raise MotionFormatError(f"frame number {head[:20]}{'...' if len(head) > 20 else ''} is too large",
                                        path, n, "a frame number below 10^12")
            f = int(head)
            if frame_numbers and f <= frame_numbers[-1]:
                raise MotionFormatError(f"frame number {f} after frame {frame_numbers[-1]}", path, n,
                                        f"a frame number above {frame_numbers[-1]}")
            frame_numbers.append(f)
            frame_lines.append(n)
            current = set()
            continue
        if current is None:
            raise MotionFormatError(f"found {head[:40]!r} before the first frame number", path, n,
                                    "a frame number (e.g. '1') before the bone lines")
        if head not in counts:
            known = "a bone of the skeleton" + (f" {os.path.basename(skeleton.path)}" if skeleton.path else "")
            raise MotionFormatError(f"bone {head[:40]!r} is not in the skeleton", path, n, known)
        if head in current:
            raise MotionFormatError(f"bone {head!r} appears twice in frame {frame_numbers[-1]}", path, n, "each bone once per frame")
        if len(toks) - 1 != counts[head]:
            dofs = " ".join(skeleton.root_order if head == "root" else skeleton.bones[head].dofs) or "none"
            raise MotionFormatError(f"bone {head!r} has {_plural(len(toks) - 1, 'value')}", path, n,
                                    f"{_plural(counts[head], 'value')} (dof {dofs})")
        current.add(head)
        rows[head].append(toks[1:])
        where[head].append(n)
    if not frame_numbers:
        raise MotionFormatError("has no frames", path, max(last_line, 1),
                                "a frame number followed by one line per bone")
    close_frame(last_line + 1)
    values = _amc_values(rows, where, counts, len(frame_numbers), path)
    return AmcData(np.array(frame_numbers, dtype=np.int64), values, degrees, None if path is None else os.fspath(path))


def _rotations(order, angles, degrees, n_frames):
    """Rotation matrices of Euler angles composed about fixed axes in ``order``, shape (F, 3, 3)."""
    if not order:
        return np.broadcast_to(np.eye(3), (n_frames, 3, 3))
    return Rotation.from_euler(order.lower(), angles, degrees=degrees).as_matrix().reshape(n_frames, 3, 3)


def forward_kinematics(skeleton: AsfSkeleton,
                       amc: AmcData | None = None) -> tuple[npt.NDArray[np.float64], list[str], list[int]]:
    """World positions of every bone's start and of the leaf bones' tips.

    Parameters
    ----------
    skeleton : AsfSkeleton
    amc : AmcData, optional
        The motion; ``None`` gives the rest pose as one frame.

    Returns
    -------
    positions : ndarray, shape (n_frames, 1 + n_bones + n_leaves, 3)
        File units, Y up: the root, then the start of each bone of ``skeleton.order``, then the
        tip of each leaf bone in that order.
    names : list of str
        ``"root"``, the bone names, then ``"<leaf>_End"``.
    parents : list of int
    """
    n_frames = 1 if amc is None else amc.n_frames
    deg_asf = skeleton.degrees
    deg_amc = deg_asf if amc is None else amc.degrees

    def dof_values(bone, dofs):
        vals = None if amc is None else amc.values[bone]
        out = {}
        for c, d in enumerate(dofs):
            out[d] = np.zeros(n_frames) if vals is None else vals[:, c]
        return out

    # root
    rv = dof_values("root", skeleton.root_order)
    root_t = np.broadcast_to(skeleton.root_position, (n_frames, 3)).copy()
    for c, d in enumerate("xyz"):
        if f"t{d}" in rv:
            root_t[:, c] = rv[f"t{d}"]
    rot_order = "".join(d[1] for d in skeleton.root_order if d.startswith("r"))
    m = _rotations(rot_order, np.stack([rv["r" + a] for a in rot_order], axis=-1) if rot_order else None,
                   deg_amc, n_frames)
    c_root = Rotation.from_euler(skeleton.root_axis_order.lower(), skeleton.root_orientation, degrees=deg_asf).as_matrix()
    world = {"root": c_root @ m @ c_root.T}
    tip = {"root": root_t}
    start = {}
    for b in skeleton.order:
        bone = skeleton.bones[b]
        p = skeleton.parent[b]
        c = Rotation.from_euler(bone.axis_order.lower(), bone.axis, degrees=deg_asf).as_matrix()
        v = dof_values(b, bone.dofs)
        rot_dofs = "".join(d[1] for d in bone.dofs if d.startswith("r"))
        m = _rotations(rot_dofs, np.stack([v["r" + a] for a in rot_dofs], axis=-1) if rot_dofs else None,
                       deg_amc, n_frames)
        r = world[p] @ (c @ m @ c.T)
        length = bone.length + (v["l"] if "l" in v else 0.0)
        seg = np.einsum("fij,j->fi", r, bone.direction) * np.reshape(length, (-1, 1))
        if any(d in v for d in ("tx", "ty", "tz")):
            t = np.stack([v.get(d, np.zeros(n_frames)) for d in ("tx", "ty", "tz")], axis=-1)
            seg = seg + np.einsum("fij,fj->fi", world[p] @ c, t)
        start[b] = tip[p]
        tip[b] = tip[p] + seg
        world[b] = r
    names = ["root"] + list(skeleton.order)
    index = {nm: k for k, nm in enumerate(names)}
    parents = [-1] + [index[skeleton.parent[b]] for b in skeleton.order]
    has_child = {skeleton.parent[b] for b in skeleton.order}
    leaves = [b for b in skeleton.order if b not in has_child]
    pos = np.empty((n_frames, len(names) + len(leaves), 3))
    pos[:, 0] = root_t
    for k, b in enumerate(skeleton.order, start=1):
        pos[:, k] = start[b]
    for k, b in enumerate(leaves, start=len(names)):
        pos[:, k] = tip[b]
    taken = set(names)
    for b in leaves:
        nm = f"{b}_End"
        while nm in taken:
            nm += "_"
        taken.add(nm)
        names.append(nm)
        parents.append(index[b])
    return pos, names, parents


def load_asf_amc(path: str | os.PathLike[str], asf: str | os.PathLike[str] | None = None, scale: float | None = None,
                 fps: float = DEFAULT_FPS) -> Motion:
    """Read a CMU ASF/AMC take (or an ASF alone) into a :class:`Motion`.

    Parameters
    ----------
    path : str or os.PathLike
        An ``.amc`` file, or an ``.asf`` file (its rest pose as a one-frame Motion, so that a
        skeleton can be inspected; the pipeline rejects one-frame clips with its own error).
    asf : str or os.PathLike, optional
        Skeleton of an AMC; by default found with :func:`find_asf`.
    scale : float, optional
        Metres per file unit; by default ``0.0254 / length_unit`` from the ASF's ``:units``.
    fps : float, optional
        Frame rate; AMC files do not store one (CMU captured at 120 fps).

    Returns
    -------
    Motion
        Joints named after the bone that starts there (see the module notes), leaf tips as
        ``<bone>_End`` end sites, metres, Y up; ``meta`` holds ``format="asf/amc"``, ``asf``,
        ``scale``, ``end_sites``, ``frame_numbers`` (first, last) and ``rest_pose``.

    Raises
    ------
    MotionFormatError
        For any problem with either file.
    """
    path = os.fspath(path)
    try:
        fps = float(fps)
    except (TypeError, ValueError):
        raise MotionFormatError(f"frame rate {fps!r} is not a number", path, None, "a positive fps") from None
    if not np.isfinite(fps) or fps <= 0:
        raise MotionFormatError(f"frame rate {fps}", path, None, "a positive fps")
    if scale is not None:
        try:
            scale = float(scale)
        except (TypeError, ValueError):
            raise MotionFormatError(f"scale {scale!r} is not a number", path, None, "metres per file unit > 0") from None
        if not np.isfinite(scale) or scale <= 0:
            raise MotionFormatError(f"scale {scale}", path, None, "metres per file unit > 0")
    is_asf = path.lower().endswith(".asf")
    if os.path.isdir(path):
        raise MotionFormatError(f"is a directory, not an {'ASF' if is_asf else 'AMC'} file", path)
    raw_amc = None
    if is_asf:
        asf_path = path
    else:
        raw_amc = read_file_bytes(path, "AMC")  # a missing or unreadable AMC is reported as itself, first
        asf_path = os.fspath(asf) if asf is not None else find_asf(path)
    skeleton = read_asf(asf_path)
    amc = None if raw_amc is None else parse_amc(raw_amc, skeleton, path)  # None: an ASF alone
    pos, names, parents = forward_kinematics(skeleton, amc)
    if scale is None:
        scale = skeleton.metres_per_unit
    leaves = tuple(names[1 + len(skeleton.order):])
    stem = os.path.splitext(os.path.basename(path))[0]
    meta = {
        "format": "asf/amc", "asf": asf_path, "scale": float(scale), "end_sites": leaves,
        "source_fps": None, "rest_pose": amc is None, "n_bones": len(skeleton.order),
        "n_channels": sum(skeleton.n_values(b) for b in ["root", *skeleton.order]),
    }
    if amc is not None:
        meta["frame_numbers"] = (int(amc.frame_numbers[0]), int(amc.frame_numbers[-1]))
    log.info("%s: %d frames, %d bones (skeleton %s)", path, pos.shape[0], len(skeleton.order), asf_path)
    return Motion(pos * scale, fps, tuple(names), tuple(parents), stem, path, meta)
