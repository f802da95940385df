"""Command-line habits: no silent abbreviations, suggestions for typos, errors that name the
sub-command, shell completion, and a lean install (no GUI stack) that runs every windowless
command and says in one line what to install for the others."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from motionviewer.cli import main

ROOT = Path(__file__).resolve().parents[1]

# a Python that cannot import the `gui` extra's modules: what `pip install .` alone gives
BLOCK_GUI = """
import sys, importlib.abc
from motionviewer.cli import GUI_MODULES
class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in GUI_MODULES | {"pyarrow"}:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
sys.meta_path.insert(0, Block())
from motionviewer.cli import main
sys.exit(main(sys.argv[1:]))
"""


def run_lean(*args, cwd=None):
    env = {**os.environ, "PYTHONPATH": str(ROOT), "DISPLAY": os.environ.get("DISPLAY", ":0")}
    return subprocess.run([sys.executable, "-c", BLOCK_GUI, *args], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=300)


@pytest.mark.parametrize("argv,want", [
    (["synth", "demo:neutral", "demo:old", "--alpah", "0.5"],
     "motionviewer synth: error: unrecognized arguments: --alpah 0.5 (did you mean --alpha?)"),
    (["synth", "demo:neutral", "demo:old", "--alph", "0.3"],  # an abbreviation is not accepted silently
     "motionviewer synth: error: unrecognized arguments: --alph 0.3 (did you mean --alpha?)"),
    (["synht", "a", "b"], "(did you mean synth?)"),
    (["synth", "a", "b", "--mode", "blnd"], "motionviewer synth: error: argument --mode: invalid choice"),
    (["convert", "a.bvh", "b.bvh", "--unit", "inch"], "motionviewer convert: error: argument --unit"),
])
def test_bad_arguments_are_one_line_naming_the_command_with_a_suggestion(argv, want, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and want in err and err.count("\n") == 1


@pytest.mark.skipif(not shutil.which("bash"), reason="bash is not installed")
def test_bash_completion_completes_commands_options_and_choices(tmp_path, capsys):
    assert main(["completion", "bash"]) == 0
    (tmp_path / "c.sh").write_text(capsys.readouterr().out)
    probe = """source {f}
    complete_words() {{ COMP_WORDS=("$@"); COMP_CWORD=$(( $# - 1 )); _motionviewer; echo "${{COMPREPLY[*]}}"; }}
    complete_words motionviewer syn
    complete_words motionviewer synth a b --alp
    complete_words motionviewer synth --mode ''
    complete_words motionviewer convert x --un
    """.format(f=tmp_path / "c.sh")
    out = subprocess.run(["bash", "-c", probe], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.splitlines() == ["synth", "--alpha", "blend exchange", "--unit"]
    assert main(["completion", "zsh"]) == 0 and "bashcompinit" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [
    ["view"], [], ["video", "demo:neutral", "demo:old", "--out", "x.mp4"],
    ["sweep", "demo:neutral", "demo:old", "--param", "f", "--values", "0.1,0.2", "--plot", "p.png"],
    ["demo", "paper"],
])
def test_windowed_commands_without_the_gui_extra_say_what_to_install(argv, tmp_path):
    out = run_lean(*argv, cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    assert out.stderr.count("\n") == 1 and 'pip install "motionviewer[gui]"' in out.stderr
    assert "Traceback" not in out.stderr and not list(tmp_path.iterdir())


@pytest.mark.parametrize("argv", [
    ["info", "demo:neutral?duration=2"],
    ["synth", "demo:neutral?duration=3", "demo:old?duration=3", "--out", "w.glb"],
    ["decompose", "demo:neutral?duration=3", "-k", "3", "--out", "r.npz"],
    ["convert", "demo:happy?duration=2", "h.bvh"],
    ["demo", "paper", "--check"], ["demo", "--bvh", "demo:sad?duration=2", "s.bvh"],
    ["data", "list"], ["completion", "bash"],
    ["batch", "--reference", "demo:neutral", "demo:old", "--out", "t.csv", "-k", "3"],
])
def test_every_windowless_command_runs_without_the_gui_extra(argv, tmp_path):
    # (nor pyarrow: the core install has no Parquet)
    out = run_lean(*argv, cwd=tmp_path)
    assert out.returncode == 0, out.stderr


def test_parquet_without_pyarrow_fails_before_the_batch(tmp_path):
    out = run_lean("batch", "--reference", "demo:neutral", "demo:old", "--out", "t.parquet",
                   cwd=tmp_path)
    assert out.returncode == 2 and 'pip install "motionviewer[parquet]"' in out.stderr
    assert out.stderr.count("\n") == 1 and not list(tmp_path.iterdir())


def test_core_and_cli_import_nothing_of_the_gui_extra():
    code = ("import sys; import motionviewer.cli as c; c.build_parser(); import motionviewer.core.io.gltf, "
            "motionviewer.core.pipeline; bad = sorted(m for m in sys.modules if m.split('.')[0] in c.GUI_MODULES); "
            "print(bad); sys.exit(bool(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0, out.stdout + out.stderr
