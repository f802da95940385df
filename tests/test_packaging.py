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
