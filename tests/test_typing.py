"""Every public function and method of the package is annotated (issue 11: public functions typed).

mypy (``.ci/run``) checks the annotations that are there, but by default it skips a function with
none, so a new unannotated function would pass it silently; this test is what fails then. Public
means a name without a leading underscore (``__init__`` included: its parameters are the class's),
at module level or in a public class, in any module of ``motionviewer/`` (private modules too: their
functions are called across the package).
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "motionviewer"

#: files left out of the check, with the reason (none: every module of the package is annotated;
#: a file being annotated by its owner may be listed here meanwhile)
PENDING: set[str] = set()


def _params(fn: ast.FunctionDef | ast.AsyncFunctionDef, method: bool) -> list[ast.arg]:
    a = fn.args
    params = a.posonlyargs + a.args + a.kwonlyargs + [x for x in (a.vararg, a.kwarg) if x is not None]
    static = any(isinstance(d, ast.Name) and d.id == "staticmethod" for d in fn.decorator_list)
    if method and not static and params and params[0].arg in ("self", "cls"):
        params = params[1:]
    return params


def unannotated(source: str) -> list[str]:
    """``"name (line N): what is missing"`` for each public function of ``source`` not fully annotated."""
    problems = []

    def walk(node: ast.AST, prefix: str, method: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.ClassDef) and not child.name.startswith("_"):
                walk(child, f"{prefix}{child.name}.", True)
            elif isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                if child.name.startswith("_") and child.name != "__init__":
                    continue
                missing = [p.arg for p in _params(child, method) if p.annotation is None]
                if child.returns is None:
                    missing.append("return")
                if missing:
                    problems.append(f"{prefix}{child.name} (line {child.lineno}): {', '.join(missing)}")
            elif isinstance(child, (ast.If, ast.Try)):  # definitions under `if TYPE_CHECKING` / `try`
                walk(child, prefix, method)

    walk(ast.parse(source), "", False)
    return problems


def _modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(ROOT)))
def test_public_functions_are_annotated(path: Path) -> None:
    rel = str(path.relative_to(ROOT))
    if rel in PENDING:
        pytest.skip(f"{rel}: its owner is annotating it (PENDING in tests/test_typing.py)")
    problems = unannotated(path.read_text(encoding="utf-8"))
    assert not problems, f"{rel}: public functions without annotations:\n  " + "\n  ".join(problems)


def test_the_check_finds_what_is_missing() -> None:
    source = '''
def ok(a: int, *args: str, b: float = 1.0, **kw: object) -> None: ...
def no_return(a: int): ...
def no_param(a, b: int) -> int: ...
def _private(a): ...
class Public:
    def __init__(self, x): ...
    def method(self, y: int) -> int: ...
    @staticmethod
    def static(self) -> None: ...
    @classmethod
    def make(cls) -> "Public": ...
class _Hidden:
    def method(self, y): ...
'''
    assert unannotated(source) == [
        "no_return (line 3): return",
        "no_param (line 4): a",
        "Public.__init__ (line 7): x, return",
        "Public.static (line 10): self",
    ]


def test_every_module_is_checked() -> None:
    # the walk sees the whole package (a wrong root would make the test above pass on nothing)
    rels = {str(p.relative_to(ROOT)) for p in _modules()}
    assert {"motionviewer/cli.py", "motionviewer/core/pipeline.py", "motionviewer/gui/main_window.py"} <= rels
    assert PENDING <= rels, f"PENDING names files that do not exist: {sorted(PENDING - rels)}"


def test_mypy_passes(pinned) -> None:
    pinned("mypy")
    # the same check as .ci/run's mypy step, with the same cache (so CI's step runs warm, under a
    # second, after this): a change that breaks it fails the test suite before it reaches main
    cache = os.environ.get("MYPY_CACHE_DIR") or str(Path.home() / ".cache" / "motionviewer-ci" / "mypy")
    run = subprocess.run([sys.executable, "-m", "mypy", "--cache-dir", cache, "motionviewer"], cwd=ROOT,
                         capture_output=True, text=True)
    assert run.returncode == 0, f"mypy found problems (python3 -m mypy motionviewer):\n{run.stdout}{run.stderr}"


def test_gating_tools_are_pinned() -> None:
    # every checker .ci/run gates on is an exact pin in the dev extra, and no other extra pulls an
    # unpinned copy of one into the test environment (mypy>=1.10 in `test` broke fresh clones)
    import re
    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["optional-dependencies"]
    assert all(re.fullmatch(r"[A-Za-z0-9_.-]+==\S+", d) for d in extras["dev"]), extras["dev"]
    names = {re.split(r"[=<>\[; ]", d)[0].lower() for d in extras["dev"]}
    assert {"mypy", "import-linter", "pdoc"} <= names
    for extra, deps in extras.items():
        if extra != "dev":
            loose = [d for d in deps if re.split(r"[=<>\[; ]", d)[0].lower() in names - {"pdoc"}]
            assert not loose, f"the {extra} extra pulls a gating checker unpinned: {loose}"
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert '".[dev]"' in ci, ".ci/run must install the pinned checkers"
