"""The style index (issue 25): ``motionviewer index`` and ``similar --index``.

The index search must be the exhaustive search (``similar QUERY CLIPS...``) to the last rounded
digit, with bounds that never exceed the DTW they stand for: checked on the real clips (Bandai's
18 joints against CMU's 20, 30 and 120 fps, BVH and ASF/AMC) and on random ones.
"""

from __future__ import annotations

import json
import os
import shutil

import numpy as np
import pytest

from motionviewer import batch, index
from motionviewer.cli import main
from motionviewer.core import dtw_kernel

pytest.importorskip("pyarrow")


@pytest.fixture(scope="module")
def clips(shared_data, tmp_path_factory):
    """The real walks (and one ASF/AMC take), with a bad file among them."""
    bad = tmp_path_factory.mktemp("bad") / "broken.bvh"
    bad.write_text("HIERARCHY\n")
    found = batch.expand_clips([shared_data / "bandai-walks", shared_data / "cmu-142"])
    amc = shared_data / "cmu-asf-amc" / "01_01.amc"
    return found + ([str(amc)] if amc.exists() else []) + [str(bad)]


@pytest.fixture(scope="module")
def lib_path(clips, tmp_path_factory):
    out = tmp_path_factory.mktemp("lib") / "walks.mvindex"
    index.build_index(clips, out, progress=False)
    return str(out)


@pytest.fixture(scope="module")
def demo_lib(tmp_path_factory):
    """A library of two generated walks (no real data needed)."""
    out = tmp_path_factory.mktemp("demo") / "demo.mvindex"
    index.build_index(["demo:neutral", "demo:old"], out, progress=False)
    return str(out)


def _same(hits, ex):
    """The same hits: every key equal, the DTW cost to its last bits (the signals are rebuilt
    from bone directions: ~1e-16 apart)."""
    def key(h):
        return {k: v for k, v in h.items() if k != "dtw_cost"}

    return [key(h) for h in hits] == [key(h) for h in ex] and \
        np.allclose([h["dtw_cost"] for h in hits], [h["dtw_cost"] for h in ex], rtol=1e-12, atol=0)


def _pair(lib, q, i):
    """The query's and candidate ``i``'s signals as the index builds them, and the pair's joints."""
    qq = index._Query(index._query_row(lib, q))
    keep = index._pair_joints(tuple(qq.row["joints"]), lib.rows[i]["joints"])
    sig = index.signals(lib.bones([i]), [lib.rows[i]["joints"]], [lib.rows[i]["parents"]], keep, qq.lengths)[0]
    return qq, keep, sig


def test_signals_are_similars_pose_signals(lib_path, clips):
    from motionviewer.core.preprocess import reference_lengths
    from motionviewer.core.skeleton import CANONICAL_JOINTS

    lib = index.read_library(lib_path)
    ok = lib.ok()
    for qi in (ok[0], ok[-2]):  # a Bandai query (18 joints) and a CMU one (20)
        q = lib.rows[qi]["path"]
        for i in ok:
            qq, keep, sig = _pair(lib, q, i)
            qm, cm = batch._canonical_cached(q, None), batch._canonical_cached(lib.rows[i]["path"], None)
            joints = [n for n in CANONICAL_JOINTS if n in qm.joint_names and n in cm.joint_names]
            assert tuple(joints) == keep
            L = reference_lengths(qm.subset(joints))
            np.testing.assert_allclose(sig, batch.pose_signal(cm, joints, L), rtol=0, atol=1e-12)
            np.testing.assert_allclose(qq.signal(keep), batch.pose_signal(qm, joints, L), rtol=0, atol=1e-12)


def test_headings_are_split_roots_to_the_bit(lib_path):
    from motionviewer.core.preprocess import heading_of

    lib = index.read_library(lib_path)
    rng = np.random.default_rng(3)
    hips = [rng.normal(size=(2, 3, n)).cumsum(axis=2) for n in (1, 2, 5, 61, 200)] + \
           [index._joint_major(b[:, [1, 2]]) for b in lib.bones(lib.ok()[:3])]
    for h, got in zip(hips, index._headings(hips)):
        np.testing.assert_array_equal(got, heading_of(h.transpose(2, 0, 1), ("l_hip", "r_hip"), 1.0, 30.0))


def test_search_is_the_exhaustive_search(lib_path, clips):
    lib = index.read_library(lib_path)
    bad = clips[-1]
    for q in (clips[0], clips[4], clips[8], clips[-2]):
        ex, ex_err = batch.rank_similar(q, clips, progress=False)
        every, err, st = index.search(lib, q, top=None)
        assert [(h["clip"], h["distance_mm"], h["n_frames"], h["n_joints"], h["rank"]) for h in every] == \
               [(h["clip"], h["distance_mm"], h["n_frames"], h["n_joints"], h["rank"]) for h in ex]
        np.testing.assert_allclose([h["dtw_cost"] for h in every], [h["dtw_cost"] for h in ex], rtol=1e-12)
        assert [e["clip"] for e in err] == [e["clip"] for e in ex_err] == [bad]
        assert err[0]["error"] == ex_err[0]["error"] and st["dtw"] == len(ex)
        for top in (1, 3):
            hits, _, st = index.search(lib, q, top=top)
            assert _same(hits, ex[:top])


def test_bounds_prune_on_real_clips(lib_path, clips):
    """The normal walk's nearest: the bounds spare some DTWs, with the exhaustive search's hits."""
    lib = index.read_library(lib_path)
    hits, _, st = index.search(lib, clips[2], top=1)
    assert st["dtw"] < st["candidates"] and 0 < st["pruned"] < 1


def test_near_copies_are_pruned_by_the_projected_dtw(tmp_path, lib_path, clips):
    """Jittered copies of the query (the benchmark's library): the boxes cannot tell them apart,
    the projected DTW drops most, and the hits are the exhaustive search's."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("bench_index", Path(__file__).resolve().parents[1] / "benchmarks" / "index.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    lib = index.read_library(lib_path)
    path = str(tmp_path / "copies.mvindex")
    bench.synthetic(lib, 60, path)
    copies = index.read_library(path)
    hits, _, st = index.search(copies, clips[2], top=3)
    ex, _, _ = index.search(copies, clips[2], top=3, prune=False)
    assert _same(hits, ex) and st["projected"] > 0 and st["dtw"] < 10


@pytest.mark.parametrize("window", [None, 40, 5])
def test_bounds_never_exceed_the_dtw_on_real_clips(lib_path, window):
    lib = index.read_library(lib_path)
    ok = lib.ok()
    for qi in ok[::3]:
        q = lib.rows[qi]["path"]
        for i in ok:
            if i == qi:
                continue
            qq, keep, sig = _pair(lib, q, i)
            qs = qq.signal(keep)
            try:
                true = dtw_kernel.dtw_cost(qs, sig, window)
            except Exception:  # a window too narrow for the lengths: no DTW, nothing to bound
                continue
            coarse = index.coarse_bounds(lib, [i], keep, qs, qq.lengths)[0]
            exact = index.lower_bounds(qs, [sig])[0]
            qp, mu, basis = qq.projected(keep)
            projected = dtw_kernel.dtw_cost(qp, (sig - mu) @ basis, window)
            assert 0 <= coarse <= true and 0 <= exact <= true, (q, lib.rows[i]["path"], coarse, exact, true)
            assert projected <= true * (1 + 1e-12) and basis.shape == (qs.shape[1], index.PROJECTED_DIMS)
            # the exact bound's row part is the coarse one's with the true box: never looser
            assert exact >= coarse * (1 - 1e-9) - 1e-12


def _random_rows(rng, n_clips, J=6):
    """Library rows of a random skeleton (a root with hips, a chain, two children) and random
    unit bone directions, each clip with its own bone lengths."""
    names = ("hips", "l_hip", "r_hip", "spine", "neck", "head")[:J]
    parents = (-1, 0, 0, 0, 3, 4)[:J]
    rows = []
    for k in range(n_clips):
        F = int(rng.integers(2, 40))
        V = rng.normal(size=(F, J, 3)).cumsum(axis=0) * 0.3 + rng.normal(size=(1, J, 3))
        V /= np.linalg.norm(V, axis=-1, keepdims=True)
        V[:, 0] = [0.0, 0.9, 0.0]
        V[:, 0, 1] += 0.05 * rng.normal(size=F)
        L = rng.uniform(0.05, 0.5, size=J)
        L[0] = 0.0
        rows.append({"path": f"demo:random{k}", "label": "random", "status": "ok", "error": None, "size": None,
                     "mtime_ns": None, "source_fps": 30.0, "n_frames": F, "joints": list(names),
                     "parents": list(parents), "lengths": list(L), "bones": V,
                     **index._stats(V, names, parents, L)})
    return rows


def test_bounds_never_exceed_the_dtw_on_random_clips(tmp_path):
    rng = np.random.default_rng(7)
    rows = _random_rows(rng, 40)
    path = str(tmp_path / "random.mvindex")
    index._write_library(path, rows, index._meta(None, "test"))
    lib = index.read_library(path)
    keep = tuple(rows[0]["joints"])
    for qi in range(0, 40, 4):
        qq = index._Query(dict(lib.rows[qi], bones=lib.bones([qi])[0]))
        qs = qq.signal(keep)
        others = [i for i in range(40) if i != qi]
        coarse = index.coarse_bounds(lib, others, keep, qs, qq.lengths)
        sigs = index.signals(lib.bones(others), [keep] * len(others), [rows[0]["parents"]] * len(others), keep,
                             qq.lengths)
        exact = index.lower_bounds(qs, sigs)
        for w in (None, 3):
            for c, e, s in zip(coarse, exact, sigs):
                try:
                    true = dtw_kernel.dtw_cost(qs, s, w)
                except Exception:
                    continue
                assert c <= true and e <= true, (c, e, true)
    # the prefix-sum row bound is the direct sum
    q = rng.normal(size=(30, 5))
    lo = rng.normal(size=(9, 5)) - 0.5
    hi = lo + rng.uniform(0, 1, size=(9, 5))
    np.testing.assert_allclose(index._rows_to_boxes(q, lo, hi),
                               [index._box_sq(q, a, b).sum() for a, b in zip(lo, hi)], rtol=1e-10, atol=1e-12)


def test_index_is_incremental_resumable_and_keeps_bad_clips(tmp_path, shared_data):
    src = sorted((shared_data / "bandai-walks").glob("*.bvh"))[:3]
    folder = tmp_path / "walks"
    folder.mkdir()
    for p in src:
        shutil.copy(p, folder / p.name)
    (folder / "bad.bvh").write_text("not a bvh")
    out = tmp_path / "lib.mvindex"
    s = index.build_index(batch.expand_clips([folder]), out, progress=False)
    assert (s["n_clips"], s["added"], s["errors"]) == (4, 4, 1)
    lib = index.read_library(out)
    bad = [r for r in lib.rows if r["status"] == "error"]
    assert [r["path"] for r in bad] == [str(folder / "bad.bvh")] and "HIERARCHY" in bad[0]["error"]
    # nothing changed: nothing prepared
    s = index.build_index(batch.expand_clips([folder]), out, progress=False)
    assert (s["added"], s["kept"]) == (0, 4)
    # a grown folder, a changed file, a vanished one
    shutil.copy(sorted((shared_data / "bandai-walks").glob("*.bvh"))[3], folder / "new.bvh")
    changed = folder / src[0].name
    os.utime(changed, ns=(changed.stat().st_atime_ns, changed.stat().st_mtime_ns + 10**9))
    (folder / src[1].name).unlink()
    s = index.build_index(batch.expand_clips([folder]), out, progress=False)
    assert (s["n_clips"], s["added"], s["kept"]) == (4, 2, 2) and s["dropped"] == [str(folder / src[1].name)]
    # an interrupted run: its journal part counts as done the next time
    more = folder / "more.bvh"
    shutil.copy(src[1], more)
    os.makedirs(out / "parts", exist_ok=True)
    index._write_part(str(out / "parts" / "part-x.parquet"), [index.prepare_row(str(more))])
    (out / "parts" / "part-cut.parquet").write_bytes(b"PAR1 cut by a crash")
    s = index.build_index(batch.expand_clips([folder]), out, progress=False)
    assert (s["n_clips"], s["added"], s["resumed"]) == (5, 0, 1) and not (out / "parts").exists()
    hits, _, _ = index.search(index.read_library(out), str(folder / "new.bvh"), top=2)
    ex, _ = batch.rank_similar(str(folder / "new.bvh"), batch.expand_clips([folder]), top=2, progress=False)
    assert _same(hits, ex)


def test_library_reads_back_without_motionviewer(lib_path, clips):
    """The docs/scale.md example: plain pyarrow and numpy."""
    import pyarrow.parquet as pq

    clips_t = pq.read_table(os.path.join(lib_path, "clips.parquet")).to_pylist()
    bones_f = pq.ParquetFile(os.path.join(lib_path, "bones.parquet"))
    assert bones_f.num_row_groups == len(clips_t)
    k = next(i for i, r in enumerate(clips_t) if r["status"] == "ok")
    r = clips_t[k]
    b = bones_f.read_row_group(k).to_pylist()[0]
    assert b["path"] == r["path"]
    V = np.asarray(b["bones"]).reshape(r["n_frames"], len(r["joints"]), 3)
    fresh = index.prepare_row(r["path"])
    np.testing.assert_array_equal(V, fresh["bones"])
    assert r["joints"] == fresh["joints"] and r["lengths"] == fresh["lengths"]
    assert json.loads(pq.read_schema(os.path.join(lib_path, "clips.parquet")).metadata[b"motionviewer"])["fps"] == 30.0


def test_docs_read_back_example_runs(lib_path, tmp_path, monkeypatch):
    """docs/scale.md's read-back, verbatim: plain pyarrow and numpy."""
    import re
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "scale.md").read_text(encoding="utf-8")
    code = re.search(r"Read back without motionviewer:\n\n```python\n(.*?)```", text, re.S).group(1)
    shutil.copytree(lib_path, tmp_path / "walks.mvindex")
    monkeypatch.chdir(tmp_path)
    ns: dict = {}
    exec(compile(code, "docs/scale.md", "exec"), ns)
    row, pos = ns["row"], ns["pos"]
    assert ns["meta"]["format"] == index.FORMAT
    # a Bandai walk is at 30 fps: the rebuilt positions are the clip retargeted to its own median
    # bone lengths (the canonical skeleton merges joints, so its bones are not rigid), less the
    # root's ground point
    from motionviewer.core.preprocess import retarget

    m = batch._canonical_cached(row["path"], None)
    P = retarget(m, np.asarray(row["lengths"])).positions
    np.testing.assert_allclose(pos, P - P[:, :1] * np.array([1.0, 0.0, 1.0]), atol=1e-12)


def test_all_pairs_on_a_local_dask_cluster(lib_path, tmp_path):
    pytest.importorskip("dask.distributed")
    pytest.importorskip("matplotlib")
    lib = index.read_library(lib_path)
    out = tmp_path / "map.parquet"
    s = index.all_pairs(lib_path, out, scheduler="local", jobs=1, progress=False)
    n = len(lib.ok())
    assert s["n_pairs"] == n * (n - 1) and s["n_clips"] == n
    import pyarrow.parquet as pq

    rows = pq.read_table(out).to_pylist()
    a = lib.rows[lib.ok()[1]]["path"]
    every, _, _ = index.search(lib, a, top=None)
    got = {r["b"]: r["distance_mm"] for r in rows if r["a"] == a and r["status"] == "ok"}
    assert got == {h["clip"]: h["distance_mm"] for h in every}
    # resumed: nothing to do the second time
    assert index.all_pairs(lib_path, out, progress=False)["ran"] == 0
    png = tmp_path / "map.png"
    drawn = index.plot_map(rows, png)
    assert png.stat().st_size > 5000 and drawn["clips"] == n and drawn["labels"] >= 9
    names, D = index.distance_matrix(rows)
    X = index.classical_mds(D)
    assert X.shape == (n, 2) and np.allclose(D, D.T)
    # the index itself built on the cluster: the same rows as in this process
    few = [lib.rows[i]["path"] for i in lib.ok()[:3]]
    there = tmp_path / "dask.mvindex"
    assert index.build_index(few, there, scheduler="local", jobs=1, progress=False)["added"] == 3
    built = index.read_library(there)
    for i, r in enumerate(built.rows):
        k = next(j for j, x in enumerate(lib.rows) if x["path"] == r["path"])
        np.testing.assert_array_equal(built.bones([i])[0], lib.bones([k])[0])


def test_classical_mds_recovers_points():
    rng = np.random.default_rng(1)
    P = rng.normal(size=(12, 2))
    D = np.linalg.norm(P[:, None] - P[None], axis=-1)
    X = index.classical_mds(D)
    np.testing.assert_allclose(np.linalg.norm(X[:, None] - X[None], axis=-1), D, atol=1e-9)


def test_clip_labels():
    assert index.clip_label("/d/bandai-walks/dataset-1_walk_angry_001.bvh") == "angry"
    assert index.clip_label("/d/cmu-142/142_02.bvh") == "cmu-142"
    assert index.clip_label("demo:proud") == "proud"
    assert index.clip_label("/d/x/walk_old_003.bvh#copy4") == "old"


def test_cli_index_and_similar(tmp_path, capsys, clips, lib_path):
    q = clips[1]
    assert main(["similar", q, *clips, "--top", "4", "--json", "--no-progress"]) == 0
    ex = json.loads(capsys.readouterr().out)
    assert main(["similar", q, "--index", lib_path, "--top", "4", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert _same(got["hits"], ex["hits"]) and got["errors"] == ex["errors"] and got["query"] == ex["query"]
    assert got["search"]["candidates"] == len(clips) - 2
    assert main(["similar", q, "--index", lib_path, "--top", "2"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"nearest in style to {q} (of ") and out.count(" mm  ") == 2
    small = tmp_path / "small.mvindex"
    assert main(["index", *clips[:2], "--out", str(small), "--no-progress"]) == 0
    assert "2 clips (2 prepared" in capsys.readouterr().out
    assert main(["index", *clips[:3], "--out", str(small), "--no-progress", "--json", "--jobs", "2"]) == 0
    assert json.loads(capsys.readouterr().out)["added"] == 1


def test_cli_all_pairs_and_map(tmp_path, capsys, demo_lib):
    pytest.importorskip("matplotlib")
    out, png = tmp_path / "map.parquet", tmp_path / "map.png"
    assert main(["similar", "--index", demo_lib, "--all", "--out", str(out), "--plot", str(png), "--no-progress",
                 "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert (s["n_pairs"], s["n_clips"], s["plot"], s["labels"]) == (2, 2, str(png), 2) and png.stat().st_size > 5000
    import pyarrow.parquet as pq

    rows = pq.read_table(out).to_pylist()
    assert {(r["a"], r["b"]) for r in rows} == {("demo:neutral", "demo:old"), ("demo:old", "demo:neutral")}
    assert all(r["distance_mm"] > 0 for r in rows)


@pytest.mark.parametrize("argv, message", [
    (["similar", "demo:neutral", "--index", "{missing}"], "no style index there"),
    (["similar", "demo:neutral", "demo:old", "--index", "{lib}"], "not both"),
    (["similar", "--index", "{lib}", "--all"], "--all needs --out"),
    (["similar", "demo:neutral", "--index", "{lib}", "--all", "--out", "x.parquet"], "takes no QUERY"),
    (["similar", "--all", "--out", "x.parquet"], "--all needs --index"),
    (["similar", "demo:neutral", "--index", "{lib}", "--out", "x.parquet"], "go with --all"),
    (["similar", "--index", "{lib}"], "give a QUERY"),
    (["similar", "demo:neutral"], "give a QUERY and the CLIPS"),
    (["similar", "demo:neutral", "--index", "{lib}", "--top", "-1"], "--top must be >= 0"),
    (["index", "demo:neutral", "--out", "{notlib}"], "is not a style index"),
    (["index", "demo:neutral", "--out", "{file}"], "a file, not a library folder"),
    (["similar", "demo:neutral", "--index", "{file}"], "no style index there"),
])
def test_cli_bad_input_is_one_line(argv, message, tmp_path, capsys, demo_lib):
    notlib = tmp_path / "notlib"
    notlib.mkdir()
    (notlib / "x.txt").write_text("x")
    f = tmp_path / "file.parquet"
    f.write_text("x")
    subs = {"{missing}": str(tmp_path / "none"), "{lib}": demo_lib, "{notlib}": str(notlib), "{file}": str(f)}
    assert main([subs.get(a, a) for a in argv] + ["--no-progress"]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
