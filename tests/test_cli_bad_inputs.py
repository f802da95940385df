"""``motionviewer info BAD`` prints one line on stderr naming the file and line, and exits 2."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from motionviewer.cli import main

BAD = Path(__file__).resolve().parent / "data" / "bad"
MANIFEST = json.loads((BAD / "manifest.json").read_text())
ERRORS = sorted(k for k, v in MANIFEST.items() if "error" in v)
OKS = sorted(k for k, v in MANIFEST.items() if v.get("ok"))


def _one_error_line(err: str, name: str, line) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    text = lines[0]
    assert text.startswith("motionviewer info: error: "), text
    assert "Traceback" not in err
    return text


@pytest.mark.parametrize("name", ERRORS)
def test_info_on_bad_file_is_one_line_exit_2(name, capsys):
    expect = MANIFEST[name]
    rc = main(["info", str(BAD / name)])
    out, err = capsys.readouterr()
    assert rc == 2
    assert out == ""
    text = _one_error_line(err, name, expect["line"])
    assert expect["error"] in text
    if expect["line"] is not None:
        assert f":{expect['line']}: " in text


@pytest.mark.parametrize("name", OKS)
def test_info_on_extreme_valid_file_succeeds(name, capsys):
    assert main(["info", "--json", str(BAD / name)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["n_frames"] == MANIFEST[name]["n_frames"]


def test_info_on_directory_fifo_and_missing(tmp_path, capsys):
    d = tmp_path / "clips.bvh"
    d.mkdir()
    fifo = tmp_path / "pipe.bvh"
    os.mkfifo(fifo)
    link = tmp_path / "link.bvh"
    link.symlink_to(tmp_path / "gone.bvh")
    for path, words in ((d, "is a directory"), (fifo, "not a regular file"), (tmp_path / "none.bvh", "no such file"),
                        (link, "no such file")):
        assert main(["info", str(path)]) == 2
        _, err = capsys.readouterr()
        assert words in _one_error_line(err, path.name, None)


@pytest.mark.parametrize("name", ["binary_garbage.bvh", "tiny_wrong_dof_count.amc", "asf_cyclic_ring.asf"])
def test_info_subprocess(name):
    """The installed entry point behaves the same in a fresh process (no traceback, exit 2)."""
    proc = subprocess.run([sys.executable, "-m", "motionviewer", "info", str(BAD / name)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    text = _one_error_line(proc.stderr, name, MANIFEST[name]["line"])
    assert f"{name}:{MANIFEST[name]['line']}: " in text


@pytest.mark.parametrize("name", ["nan_value.bvh", "motion_half.bvh", "tiny_wrong_dof_count.amc", "not_utf8.bvh",
                                  "frames_zero.bvh"])
def test_synth_decompose_convert_on_bad_file(name, bandai_normal, tmp_path, capsys):
    """The other commands that read files give the same one line, whichever argument is bad."""
    bad = str(BAD / name)
    good = str(bandai_normal)
    out = tmp_path / "out.npz"
    for argv in (["synth", bad, good], ["synth", good, bad, "--out", str(out)], ["decompose", bad],
                 ["convert", bad, str(out)]):
        rc = main(argv)
        _, err = capsys.readouterr()
        assert rc == 2, argv
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"motionviewer {argv[0]}: error: "), err
        assert f"{name}:{MANIFEST[name]['line']}: {MANIFEST[name]['error']}" in lines[0] or MANIFEST[name]["error"] in lines[0]
        assert not out.exists()  # nothing half written
