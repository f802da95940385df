"""Packaging: every sub-package is listed in pyproject.toml, and the resources ship in the wheel."""

import tomllib
from pathlib import Path

import setuptools

ROOT = Path(__file__).resolve().parents[1]


def test_pyproject_lists_every_subpackage():
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(conf["packages"])
    found = set(setuptools.find_packages(str(ROOT), include=["motionviewer*"]))
    assert found <= listed, f"add {sorted(found - listed)} to [tool.setuptools] packages"
    assert conf["package-dir"]["motionviewer.resources"] == "resources"


def test_presets_resolve_from_the_package():
    from motionviewer.demos.presets import load_presets, presets_path

    assert presets_path().is_file() and "paper" in load_presets()


def test_metadata_licence_typing_and_a_lean_core():
    proj = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert proj["license"] == "MIT" and (ROOT / "LICENSE").read_text().startswith("MIT License")
    assert (ROOT / "motionviewer" / "py.typed").is_file() and "Typing :: Typed" in proj["classifiers"]
    deps = " ".join(proj["dependencies"])
    extras = proj["optional-dependencies"]
    for gui in ("PySide6", "pyvista", "pyqtgraph", "qtpy", "imageio", "matplotlib"):
        assert gui not in deps and any(gui in d for d in extras["gui"]), gui
    assert "pyarrow" not in deps and any("pyarrow" in d for d in extras["parquet"])
    # the README's test command installs .[test]: it must bring the GUI stack, so CI runs the GUI tests
    assert any(d.startswith("motionviewer[") and "gui" in d for d in extras["test"])
    readme = (ROOT / "README.md").read_text()
    assert 'python3 -m pip install -e ".[gui]" && motionviewer' in readme
    ci = (ROOT / ".ci" / "run").read_text()
    test_cmd = 'bash scripts/install-system-packages.sh && python3 -m pip install -q -e ".[test]" && python3 -m pytest'
    assert test_cmd in readme and test_cmd in ci


def test_core_install_pulls_neither_the_dtw_baseline_nor_a_cluster():
    """`pip install .` carries what every command needs (issue 24); checked in a fresh venv too
    (README: `pip list` there has neither dtaidistance nor distributed)."""
    proj = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    deps = " ".join(proj["dependencies"])
    extras = proj["optional-dependencies"]
    for name, extra in (("dtaidistance", "bench"), ("dask", "cluster"), ("distributed", "cluster")):
        assert name not in deps and any(name in d for d in extras[extra]), name
    # the tests use both, so the test extra pulls them
    assert any(d.startswith("motionviewer[") and "bench" in d and "cluster" in d for d in extras["test"])


def test_scheduler_without_dask_says_what_to_install(monkeypatch, capsys, tmp_path):
    import importlib.util

    from motionviewer.cli import main

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name in ("dask", "distributed")
                        else real(name, *a))
    rc = main(["batch", "demo:neutral", "demo:limp-left", "--out", str(tmp_path / "x.csv"), "--scheduler", "local"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and 'pip install "motionviewer[cluster]"' in err, err
    assert not (tmp_path / "x.csv").exists()
    # with a Parquet table too, whose pyarrow is there: still said before the work
    rc = main(["batch", "demo:neutral", "demo:limp-left", "--out", str(tmp_path / "x.parquet"), "--scheduler", "local"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and 'pip install "motionviewer[cluster]"' in err, err


def test_align_method_c_without_dtaidistance_says_what_to_install(monkeypatch):
    import sys

    import pytest

    from motionviewer.core.dtw import align
    from motionviewer.core.errors import MotionViewerError

    monkeypatch.setitem(sys.modules, "dtaidistance", None)  # as an install without the bench extra
    with pytest.raises(MotionViewerError, match=r'pip install "motionviewer\[bench\]"'):
        align([0.0, 1.0, 2.0], [0.0, 1.0, 2.0], method="c")


def _notes(err, fragment):
    return [ln for ln in err.splitlines() if fragment in ln]


def test_without_the_kernels_synth_and_batch_say_so_once(monkeypatch, capsys, tmp_path):
    from motionviewer.cli import main
    from motionviewer.core import kernels

    assert kernels.missing() == (), "the kernels are built in the test environment"
    assert main(["synth", "demo:neutral", "demo:limp-left"]) == 0
    assert not _notes(capsys.readouterr().err, "compiled kernels")
    monkeypatch.setattr(kernels, "_missing", ("_dtw", "_sparse"))  # as an install without a C compiler
    assert main(["synth", "demo:neutral", "demo:limp-left"]) == 0
    lines = _notes(capsys.readouterr().err, "compiled kernels")
    assert len(lines) == 1 and lines[0].startswith("motionviewer synth: note:") and "pip install" in lines[0], lines
    assert f"synth {kernels.SLOWDOWN} as long" in lines[0]
    assert main(["batch", "demo:neutral", "demo:limp-left", "--out", str(tmp_path / "b.csv"), "--no-progress"]) == 0
    assert len(_notes(capsys.readouterr().err, "compiled kernels")) == 1


def test_k_above_12_says_that_the_solver_switches(capsys):
    from motionviewer.cli import main

    assert main(["decompose", "demo:neutral", "-k", "13", "--max-iter", "20"]) == 0
    lines = _notes(capsys.readouterr().err, "solver auto runs the paper's IHT")
    assert len(lines) == 1 and "k 13 is above 12" in lines[0], lines
    assert main(["decompose", "demo:neutral", "-k", "13", "--solver", "iht", "--max-iter", "20"]) == 0
    assert not _notes(capsys.readouterr().err, "IHT")  # asked for: nothing switched


def test_cibuildwheel_builds_every_platform_and_tests_the_kernels():
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["cibuildwheel"]
    assert {"linux", "macos", "windows"} <= set(conf)
    assert any("kernels" in c and "missing" in c for c in conf["test-command"])
    assert any("test_dtw_kernel.py" in c and "test_sparse_kernel.py" in c for c in conf["test-command"])


def _sdist_names(tmp_path):
    """File names (relative to the sdist's top folder) of an sdist built from this tree by the
    PEP 517 hook, in a child process (setuptools works in the current folder; 2-4 s)."""
    import subprocess
    import sys
    import tarfile

    code = f"from setuptools import build_meta; print(build_meta.build_sdist({str(tmp_path)!r}))"
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-2000:]
    with tarfile.open(tmp_path / proc.stdout.split()[-1]) as tar:
        return {n.split("/", 1)[1] for n in tar.getnames() if "/" in n and not tar.getmember(n).isdir()}


def test_sdist_ships_the_whole_test_suite(tmp_path):
    """The sdist runs its own tests (issue 24: it had no tests/core, tests/gui, tests/data or
    conftest.py). Unpacked and run by hand: `pytest tests/core ...` from the unpacked tree."""
    names = _sdist_names(tmp_path)
    skip = ("__pycache__", ".pyc", ".so", ".hypothesis", ".pytest_cache")
    on_disk = {p.relative_to(ROOT).as_posix() for p in (ROOT / "tests").rglob("*")
               if p.is_file() and not any(s in p.as_posix() for s in skip)}
    assert on_disk - names == set(), f"MANIFEST.in misses {sorted(on_disk - names)[:10]}"
    for need in ("tests/conftest.py", "tests/gui/conftest.py", "tests/data/make_bad_inputs.py",
                 "tests/data/bad/manifest.json", ".ci/run", ".importlinter", "README.md", "docs/guide.md",
                 "docs/method.md", "scripts/validate_gltf.js", "scripts/blender_positions.py",
                 "motionviewer/core/_portable.h", "motionviewer/core/_dtw.c", "motionviewer/core/_sparse.c",
                 "motionviewer/core/_dtw.pyi", "resources/demos.toml", "LICENSE", "setup.py"):
        assert need in names, need
    assert not [n for n in names if any(s in n for s in skip)], "caches or built kernels in the sdist"
