"""Hostile generators (issue 15): nesting up to 100,000 deep, numbers out of every range and
broken npz files, fed to each reader and entry point that takes them.

The property: every input gives a correct result (checked against the standard library's
parse, or the arrays written) or the project's one-line error (``MotionViewerError``), never
another exception, within a bounded time; a sample of the inputs that must fail, run through
the command line, exits 2 with one line on stderr. The fixed cases of the same kinds live in
``tests/data/make_bad_inputs.py`` (and ``tests/test_hostile_inputs.py``); these generate their
neighbours. Example counts are modest so the file runs in seconds;
``MOTIONVIEWER_FUZZ_EXAMPLES=2000`` for a soak run.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import struct
import subprocess
import sys
import tempfile
import tomllib
import zipfile
from pathlib import Path
from urllib.parse import unquote_plus

import numpy as np
import pytest
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st

from motionviewer.core.errors import MotionViewerError

N_EXAMPLES = int(os.environ.get("MOTIONVIEWER_FUZZ_EXAMPLES", "150"))
HOSTILE = settings(max_examples=N_EXAMPLES, deadline=None, database=None,
                   suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                          HealthCheck.function_scoped_fixture])
#: seconds one input may take before it counts as a hang: generous, so that only a hang or a
#: blow-up (a 100,000-part TOML key took minutes and 40 GB) reaches it on a loaded machine
HANG_SECONDS = 30
ROOT = Path(__file__).resolve().parents[1]
PAIR = ("demo:neutral", "demo:limp-left")


class Hang(BaseException):
    """An input took longer than :data:`HANG_SECONDS` (a BaseException, so no reader's
    ``except Exception`` can swallow it)."""


def bounded(what):
    """Run the block under a SIGALRM watchdog (batch's pair time limit), restoring
    pytest-timeout's timer afterwards."""
    from motionviewer.batch import time_limit

    return time_limit(HANG_SECONDS, what, Hang)


def outcome(fn, *args, **kwargs):
    """``("ok", result)`` or ``("error", exc)`` for a MotionViewerError; anything else propagates."""
    name = getattr(fn, "__name__", str(fn))
    with bounded(name):
        try:
            result = "ok", fn(*args, **kwargs)
        except MotionViewerError as exc:
            assert "\n" not in str(exc), f"error of more than one line: {exc}"
            result = "error", exc
    event(f"{name}: {result[0]}")  # --hypothesis-show-statistics shows how many of each
    return result


@pytest.fixture(scope="module")
def work():
    with tempfile.TemporaryDirectory(prefix="hostile-") as d:
        yield Path(d)


def _write(folder: Path, name: str, text) -> Path:
    path = folder / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


# ---- nesting ---------------------------------------------------------------------------------

DEPTHS = st.one_of(st.integers(0, 80), st.sampled_from([63, 64, 65, 1_000, 100_000]), st.integers(81, 100_000))
JSON_LEAVES = ["1", "[]", "{}", '"x"', "null", "1e400", "NaN"]


@st.composite
def json_nests(draw):
    """``(text, depth, closed, leaf)``: a JSON value nested ``depth`` containers deep (lists and
    objects in a drawn pattern), sometimes left unclosed."""
    depth = draw(DEPTHS)
    unit = draw(st.lists(st.sampled_from("[{"), min_size=1, max_size=3))
    kinds = (unit * (depth // len(unit) + 1))[:depth]
    closed = draw(st.integers(0, 4)) > 0 or depth == 0  # nothing to leave open
    leaf = draw(st.sampled_from(JSON_LEAVES))
    opens = "".join("[" if k == "[" else '{"a": ' for k in kinds)
    closes = "".join("]" if k == "[" else "}" for k in reversed(kinds))
    return opens + leaf + (closes if closed else closes[: len(closes) // 2]), depth, closed, leaf


def _json_depth(depth, leaf):
    return depth + (leaf in ("[]", "{}"))


@HOSTILE
@given(json_nests())
def test_nested_json_to_the_json_reader(nest):
    from motionviewer.core.io.files import MAX_DEPTH, loads_json

    text, depth, closed, leaf = nest
    kind, got = outcome(loads_json, text, "x.json")
    total = _json_depth(depth, leaf)
    sound = closed and leaf not in ("1e400", "NaN")
    if sound and total <= MAX_DEPTH:
        assert kind == "ok" and got == json.loads(text)
    elif total > MAX_DEPTH:
        assert kind == "error" and (not sound or "nested more than" in str(got)), got
    else:
        assert kind == "error"


@HOSTILE
@given(json_nests(), st.sampled_from(["whole", "params", "k"]))
def test_nested_json_as_params_file_and_sidecar(work, nest, where):
    from motionviewer.commands._params import load_params_file
    from motionviewer.core.io.positions import read_npz

    text = nest[0]
    doc = {"whole": text, "params": '{"params": ' + text + "}", "k": '{"params": {"k": ' + text + "}}"}[where]
    params = _write(work, "p.json", doc)
    kind, got = outcome(load_params_file, params)
    sound = nest[2] and nest[3] not in ("1e400", "NaN") and _json_depth(nest[1], nest[3]) + (where != "whole") + (where == "k") <= 64
    if kind == "ok":  # an object whose params are valid: the parameters it names, the rest default
        from motionviewer.params import Params

        assert sound and got[1] == Params.from_record(json.loads(doc).get("params", {}))
    # beside a motion the same text is a sidecar: never an error, read when it is a sound object
    clip = _good_npz(work / "side.npz")
    _write(work, "side.npz.json", doc)
    kind, motion = outcome(read_npz, clip)
    assert kind == "ok", motion
    side = motion.meta["sidecar"]
    if sound and doc.startswith("{"):
        assert side == json.loads(doc)
    else:
        assert side is None


TOML_FORMS = ["array", "inline", "mixed", "dotted", "header", "array_header", "dotted_inline"]


@st.composite
def toml_nests(draw, context="joints"):
    """``(text, depth, closed)``: a TOML file whose ``[context]`` table (``presets.p`` for the
    presets) holds something nested ``depth`` deep: inline arrays or tables, a dotted key, or a
    ``[table.a.a...]`` / ``[[table.a.a...]]`` header."""
    depth = draw(DEPTHS)
    form = draw(st.sampled_from(TOML_FORMS))
    closed = draw(st.integers(0, 4)) > 0
    head = "[presets.p]\na = \"demo:neutral\"\nb = \"demo:limp-left\"\n" if context == "presets" else f"[{context}]\n"
    table = "presets.p" if context == "presets" else context
    if form in ("array", "inline", "mixed"):
        pattern = {"array": "[", "inline": "{", "mixed": "[{"}[form]
        closed = closed or depth == 0
        kinds = (pattern * (depth // len(pattern) + 1))[:depth]
        opens = "".join("[" if k == "[" else "{a = " for k in kinds)
        closes = "".join("]" if k == "[" else "}" for k in reversed(kinds))
        body = head + "x = " + opens + "1" + (closes if closed else closes[: len(closes) // 2]) + "\n"
    elif form == "dotted":
        body = head + "x" + ".a" * depth + (" = 1\n" if closed else " =\n")
    elif form == "dotted_inline":
        body = head + "x = {" + "a." * depth + ("b = 1}\n" if closed else "b = 1\n")
    else:
        brackets = ("[", "]") if form == "header" else ("[[", "]]")
        body = head + brackets[0] + table + ".a" * depth + (brackets[1] if closed else "") + "\nb = 1\n"
    return body, depth, closed


def _tomllib(text):
    """What the standard library makes of ``text``, or ``None`` when it refuses it."""
    try:
        return tomllib.loads(text)
    except (tomllib.TOMLDecodeError, RecursionError, ValueError):
        return None


@HOSTILE
@given(toml_nests())
def test_nested_toml_to_the_toml_reader_and_mapping(work, nest):
    from motionviewer.core.io.files import loads_toml
    from motionviewer.core.skeleton import load_mapping_file

    text, depth, closed = nest
    kind, got = outcome(loads_toml, text, "m.toml")
    if depth <= 50:  # within the limit: what tomllib gives, or refused when tomllib refuses it
        expected = _tomllib(text)
        assert (kind, got) == ("ok", expected) if expected is not None else kind == "error", got
    elif depth >= 70:
        assert kind == "error" and (not closed or "nested more than" in str(got)), got
    kind, got = outcome(load_mapping_file, _write(work, "m.toml", text))
    assert kind == "error"  # a nested value is never a joint name; the point is how it fails
    if depth >= 70 and closed:
        assert "nested more than" in str(got), got


@HOSTILE
@given(toml_nests("presets"))
def test_nested_toml_as_presets(work, nest):
    from motionviewer.demos.presets import load_presets

    text, depth, closed = nest
    path = _write(work, "demos.toml", text + '[presets.good]\na = "demo:neutral"\nb = "demo:limp-left"\n')
    kind, got = outcome(load_presets, path)
    if depth >= 70:
        assert kind == "error"
    problems = {}
    kind, got = outcome(load_presets, path, problems)
    assert kind == "ok"  # a broken preset (or file) is set aside, never raised
    assert "good" in got or None in problems


# ---- numbers ---------------------------------------------------------------------------------

SPECIAL_NUMBERS = [
    "1e400", "-1e400", "1e-400", "inf", "-inf", "+inf", "nan", "-nan", "NaN", "Infinity", "-Infinity", "-0", "-0.0",
    "0", "0.0", "5e-324", "-5e-324", "2.2250738585072014e-308", "1.7976931348623157e308", "1.8e308",
    "9007199254740993", "9223372036854775807", "9223372036854775808", "18446744073709551616",
    "10000000000000000000", "1e19", "1e12", "999999999999", "1000000000000", "0.5", "1", "2", "3", "10", "100",
    "101", "2147483647", "2147483648", "1_000", "0x10", "1e", ".5", "5.", "+1", "01", "1.5e3", "true", "",
]
NUMBERS = st.one_of(
    st.sampled_from(SPECIAL_NUMBERS),
    st.integers(13, 5000).map(lambda n: "1" + "0" * (n - 1)),  # 10^12 ... 10^4999
    st.integers(1, 5000).map(lambda n: "9" * n),
    st.integers(-(10**25), 10**25).map(str),
    st.floats().map(repr),
    st.floats(-2, 300, allow_nan=False).map(lambda v: f"{v:g}"),  # in and around the ranges
    st.builds(lambda m, e: f"{m}e{e}", st.integers(-9, 9), st.integers(-400, 400)),
)
INT_PARAMS = {"k", "levels", "max_iter"}
#: parameters that have no constraint on another one (level <= levels has)
FREE_PARAMS = {"k": (1, 100), "alpha": (0.0, 1.0), "f": (0.0, 1.0), "levels": (1, 10), "max_iter": (1, 10000),
               "tol": (0.0, 0.1), "fps": (1.0, 240.0)}


def _must_accept(key, value, ranges=FREE_PARAMS, ints=INT_PARAMS):
    """Whether a parameter ``key = value`` (as parsed) is inside its documented range."""
    low, high = ranges[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    if isinstance(value, int):  # exact: 10**309 is no float
        return low <= value <= high
    return math.isfinite(value) and low <= value <= high and (key not in ints or value.is_integer())


def _json_value(text):
    """What the standard library makes of a JSON number, or ``None`` when motionviewer must refuse it
    (bad syntax, NaN/Infinity, beyond a float, more than 30 digits)."""
    try:
        v = json.loads(text)
    except ValueError:
        return None
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, int) and len(text.lstrip("-")) > 30:
        return None
    return v


@HOSTILE
@given(st.sampled_from(sorted(FREE_PARAMS)), NUMBERS)
def test_hostile_numbers_in_a_params_file(work, key, number):
    from motionviewer.commands._params import load_params_file

    path = _write(work, "n.json", '{"params": {"%s": %s}}' % (key, number))
    kind, got = outcome(load_params_file, path)
    value = _json_value(number)
    if kind == "ok":
        assert value is not None and getattr(got[1], key) == value
    if value is not None and _must_accept(key, value):
        assert kind == "ok", got


def _toml_value(text):
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, ValueError):
        return None


@HOSTILE
@given(st.sampled_from(sorted(FREE_PARAMS)), NUMBERS)
def test_hostile_numbers_in_a_preset(work, key, number):
    from motionviewer.demos.presets import load_presets

    good = '[presets.good]\na = "demo:neutral"\nb = "demo:limp-left"\n'
    path = _write(work, "demos.toml", good + f'[presets.p]\na = "demo:neutral"\nb = "demo:limp-left"\n{key} = {number}\n')
    value = _toml_value(number)
    kind, got = outcome(load_presets, path)
    if kind == "ok":
        assert value is not None and getattr(got["p"].params, key) == value
    if value is not None and _must_accept(key, value):
        assert kind == "ok", got
    problems = {}
    kind, got = outcome(load_presets, path, problems)
    assert kind == "ok"
    # one preset's number never takes the other down, unless the file itself is not TOML
    assert "good" in got or (value is None and None in problems)


@HOSTILE
@given(st.sampled_from(["seed", "speed", "step_length", "noise", "duration", "fps"]), NUMBERS)
def test_hostile_numbers_in_a_demo_spec(key, number):
    from motionviewer.core.gait import OPTION_RANGES
    from motionviewer.sources import parse_demo_spec

    kind, got = outcome(parse_demo_spec, f"demo:neutral?{key}={number}")
    low, high, _ = OPTION_RANGES[key]
    if kind == "ok":
        assert got[1][key] == float(unquote_plus(number)) and low <= got[1][key] <= high
    else:
        assert not _demo_option_ok(key, number), f"{key}={number} is in range but was refused: {got}"
        assert len(str(got)) < 400  # a 5,000-digit value is not echoed whole


def _demo_option_ok(key, number):
    """Whether ``demo:...?key=number`` names a value in the option's range."""
    from motionviewer.core.gait import OPTION_RANGES

    low, high, integer = OPTION_RANGES[key]
    try:
        value = float(unquote_plus(number))  # as the query string decodes it ('+' is a space)
    except ValueError:
        return False
    return math.isfinite(value) and low <= value <= high and (value.is_integer() or not integer)


TINY_ASF = """:units
  length 1
  angle deg
:root
  order TX TY TZ RX RY RZ
  axis XYZ
  position 0 0 0
  orientation 0 0 0
:bonedata
  begin
    id 1
    name femur
    direction 0 -1 0
    length 7
    axis 0 0 0 XYZ
    dof rx
  end
:hierarchy
  begin
    root femur
  end
"""


def _amc(first, second):
    return f":FULLY-SPECIFIED\n:DEGREES\n{first}\nroot 1 17 2 0 0 0\nfemur 10\n{second}\nroot 1 17 3 0 5 0\nfemur 11\n"


def _frame_number(text):
    """The frame number AMC text stands for, or ``None`` when the reader must refuse it."""
    if text.isdigit() and text.isascii() and len(text.lstrip("0")) <= 12:
        return int(text)
    return None


#: AMC frame numbers: the hostile ones, and plain ones (leading zeros, near the 10^12 limit)
FRAME_NUMBERS = st.one_of(NUMBERS, st.integers(0, 2 * 10**12).map(str),
                          st.builds(lambda z, n: "0" * z + str(n), st.integers(0, 20), st.integers(0, 99)))


@HOSTILE
@given(FRAME_NUMBERS, FRAME_NUMBERS)
def test_hostile_amc_frame_numbers(first, second):
    from motionviewer.core.io.asfamc import parse_amc, parse_asf

    skeleton = parse_asf(TINY_ASF)
    kind, got = outcome(parse_amc, _amc(first, second), skeleton, "x.amc")
    a, b = _frame_number(first), _frame_number(second)
    if a is not None and b is not None and a < b:
        assert kind == "ok" and got.frame_numbers.tolist() == [a, b], got
    else:
        assert kind == "error"


def _bvh(frames, frame_time, value):
    return ("HIERARCHY\nROOT hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
            "\tEnd Site\n\t{\n\t\tOFFSET 0 -40 0\n\t}\n}\n"
            f"MOTION\nFrames: {frames}\nFrame Time: {frame_time}\n0 90 0 {value} 0 0\n0 91 0 10 0 0\n")


@HOSTILE
@given(st.one_of(st.just("2"), NUMBERS), st.one_of(st.just("0.0333333"), NUMBERS), st.one_of(st.just("5"), NUMBERS))
@example("2", "2.225073858507e-311", "5")  # positive, but 1/it is inf: OverflowError in tidy_fps (found by a soak run)
def test_hostile_numbers_in_a_bvh(frames, frame_time, value):
    from motionviewer.core.io import motion_from_bvh
    from motionviewer.core.io.bvh import parse_bvh

    kind, got = outcome(parse_bvh, _bvh(frames, frame_time, value), "x.bvh")
    if kind == "ok":
        assert got.motion.shape == (2, 6) and np.isfinite(got.motion).all() and 0 < got.frame_time < math.inf
        kind, motion = outcome(motion_from_bvh, got)
        if kind == "ok":
            assert np.isfinite(motion.positions).all()


# ---- npz ---------------------------------------------------------------------------------------

#: changes to the arrays of a good npz: name -> (changes given the good arrays, verdict) where the
#: verdict is True (must load), False (must be refused) or None (either)
def _array_faults():
    def pos(f):
        return lambda a: {"positions": f(a["positions"])}

    return {
        "fps_vector": (lambda a: {"fps": np.array([30.0, 60.0])}, False),
        "fps_one_element": (lambda a: {"fps": np.array([30.0])}, True),
        "fps_int": (lambda a: {"fps": np.int16(30)}, True),
        "fps_zero": (lambda a: {"fps": np.float64(0)}, False),
        "fps_negative": (lambda a: {"fps": np.float64(-30)}, False),
        "fps_nan": (lambda a: {"fps": np.float64("nan")}, False),
        "fps_inf": (lambda a: {"fps": np.float64("inf")}, False),
        "fps_huge": (lambda a: {"fps": np.float64(1e5)}, False),
        "fps_tiny": (lambda a: {"fps": np.float64(5e-324)}, None),
        "fps_complex": (lambda a: {"fps": np.complex128(30)}, False),
        "fps_text": (lambda a: {"fps": np.array("30")}, False),
        "fps_bool": (lambda a: {"fps": np.bool_(True)}, False),
        "fps_empty": (lambda a: {"fps": np.zeros(0)}, False),
        "names_0d": (lambda a: {"joint_names": np.array("abc")}, False),
        "names_2d": (lambda a: {"joint_names": a["joint_names"][None]}, False),
        "names_int": (lambda a: {"joint_names": np.arange(len(a["joint_names"]))}, False),
        "names_bytes": (lambda a: {"joint_names": a["joint_names"].astype("S")}, True),
        "names_short": (lambda a: {"joint_names": a["joint_names"][:-1]}, False),
        "names_escape": (lambda a: {"joint_names": np.char.add(a["joint_names"], "\x1b[2J")}, True),
        "names_dup": (lambda a: {"joint_names": np.array(["j"] * len(a["joint_names"]))}, None),
        "parents_2d": (lambda a: {"parents": a["parents"][None]}, False),
        "parents_float": (lambda a: {"parents": a["parents"].astype(float)}, False),
        "parents_uint": (lambda a: {"parents": a["parents"].astype(np.uint64)}, False),  # -1 wraps to 2**64 - 1
        "parents_int8": (lambda a: {"parents": a["parents"].astype(np.int8)}, True),
        "parents_huge": (lambda a: {"parents": np.full_like(a["parents"], 2**62)}, False),
        "parents_self": (lambda a: {"parents": np.concatenate([[-1], np.arange(1, len(a["parents"]))])}, None),
        "parents_short": (lambda a: {"parents": a["parents"][:-1]}, False),
        "pos_complex": (pos(lambda p: p + 1j), False),
        "pos_nan": (pos(lambda p: np.where(p == p.max(), np.nan, p)), False),
        "pos_inf": (pos(lambda p: np.where(p == p.min(), -np.inf, p)), False),
        "pos_int": (pos(lambda p: p.astype(np.int32)), True),
        "pos_float32": (pos(lambda p: p.astype(np.float32)), True),
        "pos_float16": (pos(lambda p: p.astype(np.float16)), True),
        "pos_big_endian": (pos(lambda p: p.astype(">f8")), True),
        "pos_fortran": (pos(np.asfortranarray), True),
        "pos_bool": (pos(lambda p: p > 0), False),
        "pos_text": (pos(lambda p: p.astype(str)), False),
        "pos_2d": (pos(lambda p: p.reshape(p.shape[0], -1)), False),
        "pos_4d": (pos(lambda p: p[None]), False),
        "pos_last_2": (pos(lambda p: p[..., :2]), False),
        "pos_no_frames": (pos(lambda p: p[:0]), False),
        "pos_no_joints": (pos(lambda p: p[:, :0]), False),
        "pos_huge_values": (pos(lambda p: p * 1e300), None),
        "no_positions": (lambda a: {"positions": None}, False),
        "no_fps": (lambda a: {"fps": None}, False),
        "no_names": (lambda a: {"joint_names": None}, False),
        "no_parents": (lambda a: {"parents": None}, False),
        "unit_unknown": (lambda a: {"unit": np.array("furlong")}, False),
        "unit_vector": (lambda a: {"unit": np.array(["m"])}, False),
        "up_bad": (lambda a: {"up": np.array("Q")}, False),
        "end_sites_unknown": (lambda a: {"end_sites": np.array(["nope"])}, False),
        "end_sites_ints": (lambda a: {"end_sites": np.array([1, 2])}, False),
        "extra_array": (lambda a: {"weights": np.ones((50, 20))}, True),
    }


ARRAY_FAULTS = _array_faults()
#: changes to the file around the arrays, with the same verdicts
CONTAINER_FAULTS = {"none": True, "stored": True, "bz2": True, "lzma": True, "truncated": None, "flipped": None,
                    "empty": False, "garbage": None, "prefixed": None, "duplicate": False, "many_entries": False,
                    "huge_header": False, "shape_lie": False, "bomb": False, "bomb_in_range": False,
                    "corrupt_lzma": None, "object_array": False}


def _good_arrays(n_frames, n_joints, scale):
    names = np.array([f"j{i}" for i in range(n_joints)])
    parents = np.array([-1] + [i - 1 for i in range(1, n_joints)], dtype=np.int64)
    pos = (np.arange(n_frames * n_joints * 3, dtype=float).reshape(n_frames, n_joints, 3) - 5.0) * scale
    return {"positions": pos, "fps": np.float64(30.0), "joint_names": names, "parents": parents}


def _good_npz(path):
    np.savez(path, **_good_arrays(3, 2, 0.1))
    return path


def _npy(array) -> bytes:
    array = np.asanyarray(array)
    buf = io.BytesIO()
    np.lib.format.write_array(buf, array, allow_pickle=array.dtype == object)
    return buf.getvalue()


def _npy_header(shape, descr="<f8", pad=0) -> bytes:
    hdr = f"{{'descr': '{descr}', 'fortran_order': False, 'shape': {tuple(shape)}, }}" + " " * pad
    hdr += " " * (63 - (len(hdr) + 10) % 64) + "\n"
    if len(hdr) < 65536:
        return b"\x93NUMPY\x01\x00" + len(hdr).to_bytes(2, "little") + hdr.encode()
    return b"\x93NUMPY\x02\x00" + len(hdr).to_bytes(4, "little") + hdr.encode()


def _zip_bytes(members: dict, method=zipfile.ZIP_DEFLATED) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", method) as zf:
        for name, data in members:
            if callable(data):  # streamed: large entries are written piece by piece
                with zf.open(name, "w", force_zip64=True) as fh:
                    data(fh)
            else:
                zf.writestr(name, data)
    return buf.getvalue()


def _container(draw, fault, arrays) -> bytes:
    """The npz file's bytes for ``arrays`` with the container ``fault``."""
    members = [(k + ".npy", _npy(v)) for k, v in arrays.items()]
    method = {"stored": zipfile.ZIP_STORED, "bz2": zipfile.ZIP_BZIP2, "lzma": zipfile.ZIP_LZMA,
              "corrupt_lzma": zipfile.ZIP_LZMA}.get(fault, zipfile.ZIP_DEFLATED)
    pos_i = next((i for i, (n, _) in enumerate(members) if n == "positions.npy"), None)
    if fault == "empty":
        return b""
    if fault == "garbage":
        return draw(st.binary(min_size=1, max_size=200))
    if fault == "duplicate" and pos_i is not None:
        # a small positions first, then many others, then a second positions declaring more frames
        members += [(f"junk{i}.npy", _npy(np.zeros(1))) for i in range(draw(st.integers(0, 70)))]
        members.append(("positions.npy", _npy_header((2_000_000, 3, 3)) + bytes(8 * 9)))
    elif fault == "many_entries":
        members += [(f"junk{i}.npy", _npy(np.zeros(1))) for i in range(draw(st.integers(64, 300)))]
    elif fault == "object_array":
        members.append(("joint_names.npy", _npy(np.array([1, "x"], dtype=object))))
        members = list(dict(members).items())
    elif pos_i is not None and fault in ("huge_header", "shape_lie", "bomb", "bomb_in_range"):
        members[pos_i] = ("positions.npy", _positions_fault(draw, fault, arrays["positions"]))
    data = _zip_bytes(members, method)
    if fault == "truncated":
        return data[: draw(st.integers(0, len(data) - 1))]
    if fault in ("flipped", "corrupt_lzma"):
        raw = bytearray(data)
        for _ in range(draw(st.integers(1, 8))):
            raw[draw(st.integers(0, len(raw) - 1))] ^= draw(st.integers(1, 255))
        return bytes(raw)
    if fault == "prefixed":
        return draw(st.binary(min_size=1, max_size=64)) + data
    return data


def _positions_fault(draw, fault, pos):
    if fault == "huge_header":  # numpy refuses headers beyond 10,000 bytes: a slow-parse attack
        return _npy_header(pos.shape, pad=draw(st.sampled_from([10_000, 100_000, 1_000_000]))) + pos.tobytes()
    if fault == "shape_lie":  # declares more data than the entry holds
        return _npy_header((draw(st.integers(pos.shape[0] + 1, 10**6)),) + pos.shape[1:]) + pos.tobytes()
    if fault == "bomb":  # declares more frames or joints than any reader accepts, little data behind it
        shape = draw(st.sampled_from([(10**7, 3, 3), (10, 10**5, 3), (10**12, 1, 3), (2**62, 2, 3)]))
        return _npy_header(shape) + bytes(draw(st.integers(0, 2**16)))

    def zeros(fh, n_bytes=draw(st.integers(1, 4)) * 2**20):  # in range but a lie: up to 4 MB of zeros
        fh.write(_npy_header((10**6, pos.shape[1], 3)))
        for _ in range(n_bytes // 2**20):
            fh.write(bytes(2**20))

    return zeros


def _fault_array(name):
    return {"no_positions": "pos", "no_fps": "fps", "no_names": "names", "no_parents": "parents"}.get(name, name.split("_")[0])


@st.composite
def npz_cases(draw):
    """``(bytes, arrays as written or None, verdict, description)`` of a drawn npz."""
    arrays = _good_arrays(draw(st.integers(1, 4)), draw(st.integers(1, 4)), draw(st.sampled_from([1e-3, 0.1, 7.0])))
    # at most one change per array (two could undo each other: complex, then cast to int)
    faults = draw(st.one_of(st.just([]), st.lists(st.sampled_from(sorted(ARRAY_FAULTS)), min_size=1, max_size=2,
                                                   unique_by=_fault_array)))
    verdict = True
    for name in faults:
        change, v = ARRAY_FAULTS[name]
        arrays.update(change(arrays))
        verdict = v if verdict is True else (False if v is False or verdict is False else None)
    arrays = {k: v for k, v in arrays.items() if v is not None}
    if "names_dup" in faults and len(arrays.get("joint_names", ())) < 2:
        verdict = None
    container = draw(st.one_of(st.just("none"), st.sampled_from(sorted(CONTAINER_FAULTS))))
    if container in ("bomb", "bomb_in_range", "huge_header", "shape_lie", "duplicate") and "positions" not in arrays:
        container = "none"
    c = CONTAINER_FAULTS[container]
    verdict = verdict if c is True else (False if c is False or verdict is False else None)
    return _container(draw, container, arrays), arrays, verdict, f"{'+'.join(faults) or 'good'} in {container}"


def _check_npz(path, arrays, verdict, what):
    from motionviewer.core.io.positions import read_npz

    kind, got = outcome(read_npz, str(path))
    if verdict is True:
        assert kind == "ok", f"{what}: {got}"
    elif verdict is False:
        assert kind == "error", f"{what} was accepted"
    if kind == "ok":
        assert got.positions.dtype == np.float64 and np.isfinite(got.positions).all()
        assert got.positions.shape == (got.n_frames, len(got.joint_names), 3) and got.n_frames >= 1
        if verdict is True and "unit" not in arrays:
            np.testing.assert_allclose(got.positions, np.asarray(arrays["positions"], dtype=np.float64), err_msg=what)
    return kind, got


@HOSTILE
@given(npz_cases())
def test_hostile_npz(work, case):
    data, arrays, verdict, what = case
    _check_npz(_write(work, "x.npz", data), arrays, verdict, what)


# ---- the command line --------------------------------------------------------------------------

def run_in_process(*args):
    """(exit status, stderr) of ``motionviewer ARGS`` run in this process."""
    from motionviewer.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), bounded(" ".join(map(str, args))):
        rc = main([str(a) for a in args])
    return rc, err.getvalue()


def assert_one_line(rc, err, what):
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err, f"{what}: exit {rc}, stderr {err!r}"


@st.composite
def cli_cases(draw, folder):
    """``(args, description)``: one command line whose input must be refused."""
    form = draw(st.sampled_from(["npz", "params_deep", "params_number", "mapping_deep", "seed", "amc"]))
    if form == "npz":
        data, arrays, verdict, what = draw(npz_cases().filter(lambda c: c[2] is False))
        return ["info", _write(folder, "c.npz", data)], what
    if form == "params_deep":
        text, depth, closed, leaf = draw(json_nests().filter(lambda n: _json_depth(n[1], n[3]) > 64))
        return ["synth", *PAIR, "--params", _write(folder, "c.json", '{"params": ' + text + "}")], f"JSON {depth} deep"
    if form == "params_number":
        key, number = draw(st.sampled_from(sorted(FREE_PARAMS))), draw(NUMBERS)
        value = _json_value(number)
        if value is not None and _must_accept(key, value):
            number = "1e400"
        return ["synth", *PAIR, "--params", _write(folder, "c.json", '{"params": {"%s": %s}}' % (key, number))], number[:40]
    if form == "mapping_deep":
        text, depth, closed = draw(toml_nests().filter(lambda n: n[1] >= 70))
        return ["info", "demo:neutral", "--mapping", _write(folder, "c.toml", text)], f"TOML {depth} deep"
    if form == "seed":
        number = draw(NUMBERS.filter(lambda s: not _demo_option_ok("seed", s)))
        return ["info", f"demo:neutral?seed={number}"], number[:40]
    first, second = draw(NUMBERS), draw(NUMBERS)
    if _frame_number(first) is not None and _frame_number(second) is not None and _frame_number(first) < _frame_number(second):
        second = "1" + "0" * 19
    _write(folder, "c.asf", TINY_ASF)
    return ["info", _write(folder, "c_01.amc", _amc(first, second))], f"AMC frames {first[:20]}, {second[:20]}"


@settings(HOSTILE, max_examples=max(20, N_EXAMPLES // 3))
@given(st.data())
def test_cli_refuses_hostile_inputs_in_one_line(work, data):
    args, what = data.draw(cli_cases(work))
    assert_one_line(*run_in_process(*args), what)


@settings(HOSTILE, max_examples=max(4, N_EXAMPLES // 25))
@given(st.data())
def test_cli_subprocess_sample(work, data):
    """The same through a real process: exit status 2, one line, no traceback."""
    args, what = data.draw(cli_cases(work))
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-m", "motionviewer", *map(str, args)], capture_output=True, text=True,
                       env=env, timeout=120)
    assert_one_line(r.returncode, r.stderr, what)


def test_preset_cli_with_hostile_numbers_and_nesting(work, monkeypatch):
    """``demo NAME --check`` on presets broken by a number or by nesting: one line, exit 2; the
    guided demos still work."""
    from motionviewer.demos import presets as presets_module

    path = work / "cli-demos.toml"
    monkeypatch.setattr(presets_module, "presets_path", lambda: path)
    for bad in ["k = 1e400", "alpha = nan", "levels = " + "9" * 5000, "x" + ".a" * 100_000 + " = 1",
                "k = " + "[" * 100_000 + "]" * 100_000]:
        path.write_text('[presets.p]\na = "demo:neutral"\nb = "demo:limp-left"\n' + bad + "\n")
        assert_one_line(*run_in_process("demo", "p", "--check"), bad[:30])
        assert run_in_process("demo", "dtw", "--check")[0] == 0


# ---- issue 22: glTF, .npy, joint layouts, the batch journal and pairs files -------------------

#: values a hostile glTF puts where an index, offset, stride, count or vector belongs
GLTF_VALUES = [-1, -4096, 0, 1, 3, 4, 7, 252, 253, 2**31, 2**63, 10**6, 5_000_000, 1.5, 1e308, -1e308, True, None,
               "x", "", [], {}, [1], [0, 0, 0], [1e308, 0, 0], [0, 0, 0, 0], ["a"], {"a": 1}]


def _gltf_fields(doc):
    """``(container, key)`` of every field the reader looks at in the builder's document."""
    out = [(doc, k) for k in ("nodes", "skins", "accessors", "bufferViews", "animations")]
    for acc in doc["accessors"]:
        out += [(acc, k) for k in ("bufferView", "componentType", "count", "type", "byteOffset", "sparse")]
    for view in doc["bufferViews"]:
        out += [(view, k) for k in ("buffer", "byteOffset", "byteLength", "byteStride")]
    for node in doc["nodes"]:
        out += [(node, k) for k in ("children", "translation", "rotation", "name")]
    anim = doc["animations"][0]
    out += [(doc["skins"][0], "joints"), (anim, "channels"), (anim, "samplers")]
    out += [(anim["samplers"][0], k) for k in ("input", "output", "interpolation")]
    out += [(anim["channels"][0], "sampler"), (anim["channels"][0], "target"), (anim["channels"][0]["target"], "node"),
            (anim["channels"][0]["target"], "path")]
    return out


@st.composite
def gltf_cases(draw):
    """``(bytes, description)``: the builder's GLB with up to 3 fields set to hostile values, a
    joint list reordered or grown, and sometimes bytes flipped."""
    from test_hostile_gltf import chain, glb_bytes

    doc, binary = chain(n_joints=draw(st.integers(1, 5)), n_frames=draw(st.integers(1, 6)))
    what = []
    fields = _gltf_fields(doc)
    skin = doc["skins"][0]
    for _ in range(draw(st.integers(0, 3))):
        container, key = fields[draw(st.integers(0, len(fields) - 1))]
        value = draw(st.sampled_from(GLTF_VALUES))
        container[key] = value
        what.append(f"{key}={value!r}"[:40])
    if draw(st.booleans()):
        joints = skin.get("joints")
        if isinstance(joints, list):
            skin["joints"] = draw(st.permutations(joints)) + draw(st.lists(st.integers(-2, 8), max_size=3))
            what.append(f"joints={skin['joints']}")
    data = bytearray(glb_bytes(doc, binary))
    for _ in range(draw(st.sampled_from([0, 0, 0, 1, 4]))):
        data[draw(st.integers(0, len(data) - 1))] ^= draw(st.integers(1, 255))
        what.append("flipped")
    return bytes(data), ", ".join(what) or "good"


def _check_motion(got, what):
    from motionviewer.core.io.positions import MAX_FRAMES, MAX_JOINTS

    assert got.positions.dtype == np.float64 and np.isfinite(got.positions).all(), what
    assert 1 <= got.n_frames <= MAX_FRAMES and 1 <= got.n_joints <= MAX_JOINTS, what
    assert len(set(got.joint_names)) == got.n_joints and got.parents[0] == -1, what
    assert all(-1 <= p < j for j, p in enumerate(got.parents)), what


@HOSTILE
@given(gltf_cases())
def test_hostile_gltf(work, case):
    from motionviewer.core.io import load_motion

    data, what = case
    kind, got = outcome(load_motion, str(_write(work, "x.glb", data)))
    if what == "good":
        assert kind == "ok", got
    if kind == "ok":
        _check_motion(got, what)


NPY_DESCRS = ["<f8", "<f4", ">f8", "<i4", "|u1", "|b1", "<c16", "|O", "<U3", "[('a', '<f8')]", "'<f8'", "<f16", "x"]
NPY_SHAPES = ["(2, 22, 3)", "(1, 22, 3)", "(0, 22, 3)", "(2, 21, 3)", "(2, 22)", "(2, 22, 3, 1)", "(-2, 22, 3)",
              "(10**7, 22, 3)", "(2**62, 22, 3)", "(2, 1001, 3)", "()", "(2.5, 22, 3)", "'x'", "(2, 22, 3"]


@st.composite
def npy_cases(draw):
    """``(bytes, description)``: a .npy whose header's dtype, order and shape are drawn, with the
    data of a good (2, 22, 3) float64 array or cut short."""
    descr, shape = draw(st.sampled_from(NPY_DESCRS)), draw(st.sampled_from(NPY_SHAPES))
    fortran = draw(st.sampled_from(["False", "True", "None", "1"]))
    quoted = descr if descr.startswith(("[", "'")) or descr == "x" else repr(descr)
    header = "{'descr': %s, 'fortran_order': %s, 'shape': %s, }" % (quoted, fortran, shape)
    changed = draw(st.integers(0, 5)) == 0
    if changed:  # a character of the header changed
        i = draw(st.integers(0, len(header) - 1))
        header = header[:i] + draw(st.sampled_from("(){}[]',:#\\ \x00é")) + header[i + 1:]
    head = header.encode("utf-8") + b" " * (-(len(header.encode()) + 11) % 64) + b"\n"
    data = np.random.default_rng(0).normal(size=(2, 22, 3)).tobytes()
    data = data[: draw(st.sampled_from([len(data), len(data), 0, 7, len(data) - 8]))]
    good = (descr, shape, fortran) == ("<f8", "(2, 22, 3)", "False") and len(data) == 2 * 22 * 3 * 8 and not changed
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(head)) + head + data, good, f"{header[:80]} + {len(data)} bytes"


@HOSTILE
@given(npy_cases())
def test_hostile_npy(work, case):
    from motionviewer.core.io import load_motion

    data, good, what = case
    kind, got = outcome(load_motion, str(_write(work, "x.npy", data)), joints="humanml3d")
    if good:
        assert kind == "ok", f"{what}: {got}"
    if kind == "ok":
        _check_motion(got, what)


LAYOUT_VALUES = ['["a", "b"]', '["a", "a"]', "[]", '["a", ""]', "[1, 2]", '"a"', "[-1, 0]", "[-1, 1]", "[0, 0]",
                 "[-1, 5]", '[-1, "a"]', '[-1, "z"]', "[-1, true]", "[-1, 0.5]", "[-1, 99999999999999999999]", "30",
                 "0", "-1", "inf", "nan", "1e400", '"30"', "true", '"m"', '"furlong"', '"y"', '"q"', '"+z"', '"sideways"',
                 '"humanml3d"', '"t2m"', '"nope"', "{a = 1}"]


@st.composite
def layout_cases(draw):
    """``(TOML text, description)``: a layout of two joints with drawn values for drawn keys."""
    entries = {"joints": '["a", "b"]', "parents": "[-1, 0]"}
    for _ in range(draw(st.integers(0, 4))):
        key = draw(st.sampled_from(["joints", "parents", "fps", "unit", "up", "forward", "layout", "extra",
                                    '"\\u001b[2J"']))
        entries[key] = draw(st.sampled_from(LAYOUT_VALUES))
    text = "".join(f"{k} = {v}\n" for k, v in entries.items())
    return text, entries == {"joints": '["a", "b"]', "parents": "[-1, 0]"}


@HOSTILE
@given(layout_cases())
def test_hostile_layouts(work, case):
    from motionviewer.core.io import load_motion

    text, good = case
    arr = work / "two.npy"
    if not arr.exists():
        np.save(arr, np.random.default_rng(0).normal(size=(3, 2, 3)))
    kind, got = outcome(load_motion, str(arr), joints=str(_write(work, "lay.toml", text)))
    if good:
        assert kind == "ok", got
    if kind == "ok":
        _check_motion(got, text)


JOURNAL_LINES = st.one_of(
    st.builds(lambda a, b: json.dumps({"a": a, "b": b, "status": "ok", "error": None}), st.text(max_size=8),
              st.text(max_size=8)),
    st.sampled_from(["[1, 2]", "1", "null", '"x"', '{"a": 1, "b": "x"}', '{"a": "x"}', '{"a": "x", "b": "y", "v": 1e400}',
                     '{"a": "x", "b": "y", "v": NaN}', '{"a": "cut by a cra', "", "\x00", "{" * 70 + "}" * 70]),
    json_nests().map(lambda n: n[0]),
)


@HOSTILE
@given(st.lists(JOURNAL_LINES, max_size=6), st.booleans())
def test_hostile_journals(work, lines, last_newline):
    from motionviewer.batch import ResultStore

    out = work / "j.csv"
    with contextlib.suppress(FileNotFoundError):
        out.unlink()
    Path(str(out) + ".part.jsonl").write_text("\n".join(lines) + ("\n" if last_newline else ""), encoding="utf-8")
    kind, store = outcome(ResultStore, out)
    if kind == "ok":
        assert all(isinstance(a, str) and isinstance(b, str) for a, b in store.rows)
        store.close()
        assert out.exists() and not Path(str(out) + ".part.jsonl").exists()


PAIR_CELLS = st.one_of(st.sampled_from(["demo:neutral", "demo:old", "a", "b", "", " ", '"', '""', '"a,b"', "\x00",
                                        "x" * 200_000, "demo:*", "no/such/file.bvh"]),
                       st.text(max_size=12))


@HOSTILE
@given(st.lists(st.lists(PAIR_CELLS, max_size=4), max_size=5), st.sampled_from(["\n", "\r\n", "\r"]))
def test_hostile_pairs_files(work, rows, newline):
    from motionviewer.batch import read_pairs_csv

    text = newline.join(",".join(r) for r in rows)
    kind, got = outcome(read_pairs_csv, _write(work, "pairs.csv", text.encode("utf-8", "surrogatepass")))
    if kind == "ok":
        assert got and all(isinstance(a, str) and isinstance(b, str) and a and b for a, b in got)
