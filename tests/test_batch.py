"""``motionviewer batch``: pairs from files, folders, globs and names; one row per pair with every
metric of ``synth --json``; errors as rows; resumable; joblib and a local Dask cluster."""

from __future__ import annotations

import csv
import json

import pytest

from motionviewer import batch
from motionviewer.cli import main
from motionviewer.core.errors import MotionViewerError


def read_csv(path):
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def test_expand_clips_names_folders_globs(shared_data, tmp_path):
    assert batch.expand_clips(["demo:neutral", "demo:neutral"]) == ["demo:neutral"]
    demos = batch.expand_clips(["demo:*"])
    assert "demo:neutral" in demos and "demo:limp-left" in demos
    assert batch.expand_clips(["bandai:walk_old*"]) == ["bandai:walk_old_001"]
    assert len(batch.expand_clips(["bandai"])) == 8 and batch.expand_clips(["cmu142:"])[0] == "cmu142:142_02"
    folder = batch.expand_clips([shared_data / "bandai-walks"])
    assert len(folder) == 8 and all(p.endswith(".bvh") for p in folder)
    assert batch.expand_clips([str(shared_data / "cmu-142" / "*.bvh")])[0].endswith("142_02.bvh")
    with pytest.raises(MotionViewerError, match="no such file"):
        batch.expand_clips([tmp_path / "missing.bvh"])
    with pytest.raises(MotionViewerError, match="holds no"):
        batch.expand_clips([tmp_path])


def test_pairs():
    assert batch.make_pairs(["x", "y", "z"]) == [("x", "y"), ("x", "z"), ("y", "x"), ("y", "z"), ("z", "x"), ("z", "y")]
    assert batch.make_pairs(["x", "y", "z"], reference="y") == [("y", "x"), ("y", "z")]
    with pytest.raises(MotionViewerError, match="no pair"):
        batch.make_pairs(["x"])


def test_flatten_is_generic():
    row = batch.flatten_record({"rmse_mm": 1.5, "style": {"gap": 2.0, "per_joint": {"l_knee": 3.0}},
                                "energy_share": [0.5, 0.5], "inputs": {"a": "x"}})
    assert row == {"rmse_mm": 1.5, "style.gap": 2.0, "style.per_joint.l_knee": 3.0, "energy_share": "[0.5,0.5]"}


def test_batch_rows_errors_resume(tmp_path, capsys):
    bad = tmp_path / "bad.bvh"
    bad.write_text("not a bvh\n")
    out = tmp_path / "r.csv"
    clips = ["demo:neutral", "demo:limp-left", str(bad)]
    assert main(["batch", *clips, "--out", str(out), "--no-progress", "-k", "6", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert (s["n_pairs"], s["ran"], s["ok"], s["errors"]) == (6, 6, 2, 4)
    rows = read_csv(out)
    assert len(rows) == 6 and list(rows[0])[:4] == ["a", "b", "status", "error"]
    errors = [r for r in rows if r["status"] == "error"]
    assert len(errors) == 4 and all("bad.bvh" in r["error"] and "HIERARCHY" in r["error"] for r in errors)
    ok = next(r for r in rows if r["status"] == "ok")
    # every key of synth --json is a column (nested blocks flattened)
    assert main(["synth", "demo:neutral", "demo:limp-left", "-k", "6", "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)
    expected = set(batch.flatten_record(rec)) - {"timings_ms.total"}
    assert expected <= set(ok) and ok["params.k"] == "6"
    # a re-run skips the pairs already done and retries the errors
    assert main(["batch", *clips, "--out", str(out), "--no-progress", "-k", "6", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert (s["skipped"], s["ran"], s["errors"]) == (2, 4, 4) and len(read_csv(out)) == 6
    assert not (tmp_path / "r.csv.part.jsonl").exists()
    # other parameters into the same table: refused in one line
    assert main(["batch", *clips, "--out", str(out), "--no-progress", "-k", "7"]) == 2
    assert "other parameters (params.k 6 here, 7 now)" in capsys.readouterr().err


def test_batch_reference_pairs_file_and_saved_results(tmp_path, capsys):
    out = tmp_path / "r.csv"
    assert main(["batch", "demo:neutral", "demo:old", "demo:limp-left", "--reference", "demo:neutral",
                 "--out", str(out), "--no-progress", "--save-dir", str(tmp_path / "res")]) == 0
    rows = read_csv(out)
    assert {(r["a"], r["b"]) for r in rows} == {("demo:neutral", "demo:old"), ("demo:neutral", "demo:limp-left")}
    assert all(r["status"] == "ok" and r["out"].endswith(".npz") for r in rows)
    assert len(list((tmp_path / "res").glob("*.npz"))) == 2 and len(list((tmp_path / "res").glob("*.json"))) == 2
    pairs = tmp_path / "pairs.csv"
    pairs.write_text("a,b\ndemo:old,demo:neutral\n")
    assert main(["batch", "--pairs", str(pairs), "--out", str(tmp_path / "p.csv"), "--no-progress"]) == 0
    assert [(r["a"], r["b"], r["status"]) for r in read_csv(tmp_path / "p.csv")] == [("demo:old", "demo:neutral", "ok")]
    capsys.readouterr()
    for argv, msg in ((["demo:neutral", "--out", str(tmp_path / "x.txt")], "must end in .csv or .parquet"),
                      (["demo:neutral", "--out", str(tmp_path / "x.csv")], "no pair"),
                      (["--out", str(tmp_path / "x.csv")], "give the clips"),
                      (["demo:neutral", "demo:old", "--out", str(tmp_path / "x.csv"), "-j", "0"], "--jobs")):
        assert main(["batch", *argv, "--no-progress"]) == 2
        assert msg in capsys.readouterr().err


def test_batch_real_clips_parquet_joblib(tmp_path, capsys, bandai_normal, bandai_old, cmu_happy):
    pq = pytest.importorskip("pyarrow.parquet")
    out = tmp_path / "r.parquet"
    clips = [str(bandai_normal), str(bandai_old), str(cmu_happy)]
    assert main(["batch", *clips, "--reference", str(bandai_normal), "--out", str(out), "-j", "2",
                 "--no-progress", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert (s["ran"], s["ok"]) == (2, 2)
    rows = pq.read_table(out).to_pylist()
    assert len(rows) == 2 and all(r["status"] == "ok" and r["rmse_mm"] > 0 for r in rows)
    cmu = next(r for r in rows if r["b"].endswith("142_08.bvh"))
    assert cmu["fps"] == 30 and cmu["n_frames"] == 195 and cmu["ratio_to_svd_bound"] >= 1
    # resumed in one run on a larger set: only the new pair runs
    assert main(["batch", *clips, str(shared := cmu_happy.parent / "142_02.bvh"), "--reference", str(bandai_normal),
                 "--out", str(out), "--no-progress", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert (s["skipped"], s["ran"], s["ok"]) == (2, 1, 1) and shared.exists()


def test_batch_local_dask_cluster(tmp_path, capsys):
    pytest.importorskip("dask.distributed")
    out = tmp_path / "r.csv"
    assert main(["batch", "demo:neutral", "demo:limp-left", "--out", str(out), "--scheduler", "local",
                 "-j", "1", "--no-progress", "-k", "4"]) == 0
    rows = read_csv(out)
    assert len(rows) == 2 and all(r["status"] == "ok" and r["params.k"] == "4" for r in rows)


def test_batch_unreachable_scheduler(tmp_path, capsys):
    pytest.importorskip("dask.distributed")
    assert main(["batch", "demo:neutral", "demo:old", "--out", str(tmp_path / "r.csv"), "--scheduler",
                 "tcp://127.0.0.1:9", "--no-progress"]) == 2
    assert "cannot reach the Dask scheduler at tcp://127.0.0.1:9" in capsys.readouterr().err


def test_interrupted_run_keeps_its_rows_and_resumes(tmp_path, monkeypatch):
    out = tmp_path / "r.csv"
    pairs = batch.make_pairs(["demo:neutral", "demo:old", "demo:sad"])
    real, calls = batch.run_pair, []

    def flaky(a, b, *args, **kw):
        calls.append((a, b))
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(a, b, *args, **kw)

    monkeypatch.setattr(batch, "run_pair", flaky)
    with pytest.raises(KeyboardInterrupt):
        batch.run_batch(pairs, out, progress=False)
    # the two pairs done before the interrupt are in the table, the journal is merged away
    assert len(read_csv(out)) == 2 and not (tmp_path / "r.csv.part.jsonl").exists()
    monkeypatch.setattr(batch, "run_pair", real)
    s = batch.run_batch(pairs, out, progress=False)
    assert (s["skipped"], s["ran"], s["ok"]) == (2, 4, 4) and len(read_csv(out)) == 6
    # a journal left by a crash (no merge) counts as done too
    journal = tmp_path / "r2.csv.part.jsonl"
    journal.write_text(json.dumps({"a": "demo:neutral", "b": "demo:old", "status": "ok", "error": None}) + "\n"
                       + '{"a": "cut by the cra')
    s = batch.run_batch(pairs[:2], tmp_path / "r2.csv", progress=False)
    assert (s["skipped"], s["ran"]) == (1, 1)


def test_parquet_without_pyarrow_is_refused_before_the_run(tmp_path, capsys, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_pyarrow(name, *args, **kw):
        if name.startswith("pyarrow"):
            raise ImportError(name)
        return real_import(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", no_pyarrow)
    assert main(["batch", "demo:neutral", "demo:old", "--out", str(tmp_path / "r.parquet"), "--no-progress"]) == 2
    assert "pip install 'motionviewer[parquet]'" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())
