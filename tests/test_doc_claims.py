"""The README's and the guide's option and default claims agree with the code (issue 24: the docs
gave three different default DTW signals, a synth --help with the wrong defaults, ...).

Checked where a claim has a form a test can read: every ``--option`` the two documents name exists;
each command row of the README's command table names options of that command, with choices the
parser takes (all of them where the row does not end the list with ``...``); the defaults and
ranges written in prose are those of the parameter table (:data:`motionviewer.params.TABLE`).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from motionviewer.cli import build_parser
from motionviewer.core.decomposition import EXACT_MAX_K
from motionviewer.params import SPECS

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
GUIDE = (ROOT / "docs" / "guide.md").read_text(encoding="utf-8")
OPTION = r"(?<![\w-])--[a-z][a-z0-9-]*"

#: options the documents name that are not motionviewer's: deliberate typos (the CLI's
#: did-you-mean habit), the benchmark scripts' own, and other tools' (python -m build)
NOT_OURS = {"--alph", "--alpah", "--quick", "--sdist"}


def _commands():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a.choices, dict))  # noqa: SLF001 - argparse's only handle
    return parser, sub.choices


def _actions(parser):
    return {s: a for a in parser._actions for s in a.option_strings}  # noqa: SLF001


def _nested(parser):
    """``parser`` and every parser below it (``data fetch`` is a command of a command)."""
    yield parser
    for a in parser._actions:  # noqa: SLF001
        if isinstance(a.choices, dict):
            for sub in a.choices.values():
                yield from _nested(sub)


def test_every_option_the_docs_name_exists():
    known = {s for p in _nested(build_parser()) for s in _actions(p)}
    for name, text in (("README.md", README), ("docs/guide.md", GUIDE)):
        unknown = set(re.findall(OPTION, text)) - known - NOT_OURS
        assert not unknown, f"{name} names options no command has: {sorted(unknown)}"


def _rows():
    for line in README.splitlines():
        m = re.match(r"\| `motionviewer (\w+) ([^`]*)`", line)
        if m:
            yield m.group(1), m.group(2)


def test_the_command_table_names_each_commands_own_options_and_choices():
    _, commands = _commands()
    rows = list(_rows())
    assert {"synth", "decompose", "convert", "batch", "similar"} <= {c for c, _ in rows}
    for cmd, usage in rows:
        actions = _actions(commands[cmd])
        for opt, values in re.findall(r"(" + OPTION + r"|(?<![\w-])-[a-z])(?: ([\w.+\\|-]+(?:\\\|\.\.\.)?))?", usage):
            assert opt in actions, f"README's {cmd} row: {opt} is not an option of {cmd}"
            choices = actions[opt].choices
            if not values or "\\|" not in values or choices is None:
                continue
            listed = [v for v in values.split("\\|") if v != "..."]
            assert set(listed) <= set(choices), f"README's {cmd} row: {opt} {listed} against {list(choices)}"
            if not values.endswith("..."):
                assert set(listed) == set(choices), f"README's {cmd} row lists {listed} of {opt}'s {list(choices)}"


def _claims():
    """(text, what it claims, the table's value) for the prose claims of defaults and ranges."""
    m = re.search(r"by default \(`--synthesis (\w+)`\)", README)
    yield "README: the default synthesis form", m and m.group(1), SPECS["synthesis"].default
    m = re.search(r"`--feet (\w+)`, default", README)
    yield "README: the default feet", m and m.group(1), SPECS["feet"].default
    m = re.search(r"reading of eq\. 5 \(\*(\w+)\*: [^;]*, the default;", README)
    yield "README: the default reading", m and m.group(1), SPECS["reading"].default
    m = re.search(r"signal DTW aligns \(by default `([\w-]+)`", README)
    yield "README: the default DTW signal", m and m.group(1), SPECS["dtw_feature"].default
    m = re.search(r"by default on both ankles' heights, each standardised over its clip, `--dtw-feature ([\w-]+)`", GUIDE)
    yield "guide: the default DTW signal", m and m.group(1), SPECS["dtw_feature"].default
    m = re.search(r"\(and is used above k = (\d+)\)", README)
    yield "README: where auto leaves the exact solver", m and int(m.group(1)), EXACT_MAX_K
    ranges = dict((n, (float(lo), float(hi))) for n, lo, hi in re.findall(r"`(\w+)` in\s+\[([\d.]+), ([\d.]+)\]", README))
    assert {"alpha", "k", "f", "levels"} <= set(ranges), ranges
    for name, rng in ranges.items():
        yield f"README: the range of {name}", rng, (SPECS[name].low, SPECS[name].high)


@pytest.mark.parametrize("what, claimed, actual", list(_claims()), ids=lambda v: v if isinstance(v, str) else "")
def test_defaults_and_ranges_in_prose_are_the_tables(what, claimed, actual):
    assert claimed is not None, f"{what}: the sentence this test reads is gone; update the test with the text"
    assert claimed == actual, f"{what}: the document says {claimed!r}, the parameter table {actual!r}"


def test_help_texts_take_their_defaults_from_the_table(capsys):
    for cmd in ("synth", "decompose"):
        with pytest.raises(SystemExit):
            build_parser(cmd).parse_args([cmd, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert "the paper's f=0.1" not in text  # the old group title, wrong for half the defaults
        assert f"(0-1; default {SPECS['f'].default:g})" in text and f"(1-100; default {SPECS['k'].default})" in text
        if cmd == "decompose":  # one clip: nothing of the blend or of a second clip
            assert "--alpha" not in text and "both clips" not in text
