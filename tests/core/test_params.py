"""The parameter table: one source for Params, validation, the CLI, stages and sidecars."""

from __future__ import annotations

import argparse
import dataclasses

import pytest

from motionviewer.core import decomposition, dtw, synthesis
from motionviewer.core.errors import ParameterError
from motionviewer.core.pipeline import Params as PipelineParams
from motionviewer.core.skeleton import CANONICAL_JOINTS
from motionviewer.params import PARAM_RANGES, SPECS, TABLE, Params, exchange_alpha, invalidated


def test_params_is_made_of_the_table_and_still_importable_from_the_pipeline():
    assert PipelineParams is Params
    assert [f.name for f in dataclasses.fields(Params)] == [s.name for s in TABLE]
    assert Params() == Params(**{s.name: s.default for s in TABLE})
    for name in ("alpha", "k", "f", "levels", "max_iter", "tol", "fps"):
        assert PARAM_RANGES[name] == (SPECS[name].low, SPECS[name].high)


def test_the_tables_choices_are_the_methods_own():
    """The table writes its choices out (importing them costs the CLI 0.5 s); they must agree."""
    assert SPECS["mode"].choices == synthesis.MODES
    assert SPECS["reading"].choices == synthesis.READINGS
    assert SPECS["synthesis"].choices == synthesis.SYNTHESES
    assert SPECS["feet"].choices == synthesis.FEET
    assert SPECS["thresholding"].choices == decomposition.THRESHOLDINGS
    assert SPECS["weights"].choices == decomposition.WEIGHTS
    assert SPECS["solver"].choices == decomposition.SOLVERS
    assert SPECS["step"].choices == decomposition.STEPS
    assert SPECS["init"].choices == decomposition.INITS
    assert SPECS["dtw_feature"].choices == dtw.FEATURES
    assert SPECS["dtw_joint"].choices == tuple(CANONICAL_JOINTS)
    from motionviewer.core.params import EXACT_MAX_K

    assert EXACT_MAX_K == decomposition.EXACT_MAX_K
    for s in TABLE:
        if s.labels is not None:
            assert len(s.labels) == len(s.choices), s.name


@pytest.mark.parametrize("changes, words", [
    ({"levels": 1, "level": 2}, ["must be in [1, 1] with --levels 1", "raise --levels (m) to at least 2"]),
    ({"levels": 3, "level": 0}, ["1 = the first", "[1, 3]", "got 0"]),
    ({"alpha": 1.5}, ["alpha must be in [0.0, 1.0]"]),
    ({"k": 101}, ["k must be in [1, 100]"]),
    ({"synthesis": "magic"}, ["synthesis must be one of difference, interpolate, paper"]),
    ({"dtw_open": "yes"}, ["dtw_open must be true or false"]),
    ({"solver": "exact", "k": 20}, ["needs k <= 12"]),
])
def test_validation_names_the_range(changes, words):
    with pytest.raises(ParameterError) as info:
        Params(**changes).validate()
    for w in words:
        assert w in str(info.value)


def test_levels_count_from_one_and_old_records_are_read_as_meant():
    p = Params(mode="exchange", levels=3, level=3).validate()
    assert p.level_index == 2
    rec = p.as_record()
    assert rec["level_base"] == 1 and Params.from_record(rec) == p
    # a sidecar written before the convention held a 0-based level and no level_base
    old = {k: v for k, v in p.as_dict().items()}
    old["level"] = 0
    assert Params.from_record(old).level == 1
    with pytest.raises(ParameterError, match="unknown parameters colour"):
        Params.from_dict({"colour": 1})


def test_stages_a_change_invalidates():
    p = Params().validate()
    assert invalidated(p, p) == frozenset()
    assert invalidated(p, p.replace(alpha=0.2)) == {"alpha"}
    assert invalidated(p, p.replace(mode="exchange")) == {"blend", "alpha"}
    assert invalidated(p, p.replace(k=5)) == {"decompose", "blend", "alpha"}
    assert invalidated(p, p.replace(dtw_open=not p.dtw_open)) == {"prepare", "decompose", "blend", "alpha"}
    # the cache keys agree with the stages
    assert p._decomp_key() != p.replace(f=0.2)._decomp_key()
    assert p._prep_key() == p.replace(f=0.2)._prep_key()
    assert p._blend_key() == p.replace(level=1)._blend_key()  # the level does not matter to a blend


def test_exchange_rule():
    assert exchange_alpha("blend", {"mode": "exchange"}) == {"mode": "exchange", "alpha": 1.0}
    assert exchange_alpha("blend", {"mode": "exchange", "alpha": 0.3})["alpha"] == 0.3
    assert exchange_alpha("exchange", {"mode": "exchange"}) == {"mode": "exchange"}


def test_cli_options_are_made_from_the_table():
    from motionviewer.commands._params import add_method_options, params_from_args

    parser = argparse.ArgumentParser()
    add_method_options(parser)
    flagged = [s for s in TABLE if s.flags]
    for s in flagged:
        assert any(a.dest == s.name for a in parser._actions), s.name
    text = " ".join(parser.format_help().split())
    assert "1 (the first, largest) to --levels" in text and "0-based" not in text
    args = parser.parse_args(["--mode", "exchange", "--levels", "3", "--level", "3", "--synthesis", "interpolate",
                              "--feet", "lock", "--no-dtw-open", "--dtw-feature", "feet"])
    p = params_from_args(args)
    assert (p.mode, p.alpha, p.level, p.level_index, p.synthesis, p.feet, p.dtw_open, p.dtw_feature) == \
        ("exchange", 1.0, 3, 2, "interpolate", "lock", False, "feet")
    decompose_only = argparse.ArgumentParser()
    add_method_options(decompose_only, synthesis=False)
    dests = {a.dest for a in decompose_only._actions}
    assert "k" in dests and "alpha" not in dests and "dtw_open" not in dests
