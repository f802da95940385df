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
    from motionviewer.core.gait import load_presets, presets_path

    assert presets_path().is_file() and "paper" in load_presets()
