"""The import rules (.importlinter) hold, the package ships its type marker, and no function in
the code the viewer helper owns is longer than 80 lines (docstring aside)."""

from __future__ import annotations

import ast
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_import_contracts_hold(pinned):
    pinned("import-linter")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run(["lint-imports", "--config", str(ROOT / ".importlinter")], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-2000:]
    assert "broken" in proc.stdout and "0 broken" in proc.stdout


def test_py_typed_ships():
    assert (ROOT / "motionviewer" / "py.typed").is_file()
    import tomllib

    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "py.typed" in data["tool"]["setuptools"]["package-data"]["motionviewer"]


def _long_functions(path: Path, limit: int = 80):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            first = node.body[0]
            start = first.lineno
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
                start = first.end_lineno + 1
            if node.end_lineno - start + 1 > limit:
                yield node.name, node.end_lineno - start + 1


@pytest.mark.parametrize("name", ["core", "commands", "demos", "export", "render", "gui", "viewer.py", "sources.py",
                                  "params.py", "cli.py", "batch.py", "datasets.py"])
def test_no_function_over_80_lines(name):
    target = ROOT / "motionviewer" / name
    files = sorted(target.rglob("*.py")) if target.is_dir() else [target]
    long = [(f.name, fn, n) for f in files for fn, n in _long_functions(f)]
    assert not long, long


def test_main_window_is_wiring():
    n = len((ROOT / "motionviewer" / "gui" / "main_window.py").read_text().splitlines())
    assert n <= 470, f"main_window.py has {n} lines: rules belong in motionviewer/viewer.py"
