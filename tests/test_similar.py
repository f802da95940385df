"""``motionviewer similar``: clips ranked by DTW style distance to a query."""

from __future__ import annotations

import json
import shutil

from motionviewer.cli import main


def test_similar_real_clips(tmp_path, capsys, shared_data, bandai_old):
    twin = tmp_path / "twin.bvh"
    shutil.copy(bandai_old, twin)
    bad = tmp_path / "bad.bvh"
    bad.write_text("HIERARCHY\n")
    folder = shared_data / "bandai-walks"
    assert main(["similar", str(bandai_old), str(folder), str(twin), str(bad), str(shared_data / "cmu-142" / "142_08.bvh"),
                 "--top", "3", "--json", "--no-progress", "-j", "2"]) == 0
    d = json.loads(capsys.readouterr().out)
    hits = d["hits"]
    assert [h["rank"] for h in hits] == [1, 2, 3] and d["query"] == str(bandai_old)
    # the same walk under another name is at distance 0; the query itself is left out
    assert hits[0]["clip"] == str(twin) and hits[0]["distance_mm"] == 0
    assert all(h["clip"] != str(bandai_old) for h in hits)
    assert hits[1]["distance_mm"] <= hits[2]["distance_mm"] and hits[1]["n_joints"] == 18  # Bandai has no hands
    assert hits[1]["view"] == f"motionviewer view {bandai_old} {hits[1]['clip']}"
    assert [e["clip"] for e in d["errors"]] == [str(bad)]


def test_similar_text_and_errors(capsys):
    assert main(["similar", "demo:limp-left", "demo:*", "--top", "2", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("nearest in style to demo:limp-left:") and "motionviewer view demo:limp-left demo:" in out
    assert out.count(" mm  demo:") == 2
    assert main(["similar", "demo:neutral", "demo:neutral", "--no-progress"]) == 2
    assert "no clip to compare" in capsys.readouterr().err
    assert main(["similar", "demo:*", "demo:old", "--no-progress"]) == 2
    assert "the query must be one clip" in capsys.readouterr().err
