"""Hostile inputs, part three (issue 22): batch and similar. A worker's death costs its own pairs
only, a pair has a time limit, --jobs is clamped, outputs never replace inputs, one writer per
--out, and every bad pairs file, journal, scheduler or query is one line and exit 2."""

from __future__ import annotations

import argparse
import csv
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from motionviewer import batch
from motionviewer.cli import main

ROOT = Path(__file__).resolve().parents[1]


def read_csv(path):
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def one_line_error(capsys, argv, fragment):
    rc = main([str(a) for a in argv])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert fragment in err, err
    return err


# -- a worker that dies or hangs: functions the workers import from this module ------------------
def items_or_die(chunk, timeout=None):
    """Doubles each item; "die" kills its worker with SIGSEGV (as the glTF stride bug did),
    "hang" sleeps for an hour."""
    for x in chunk:
        if x == "die":
            os.kill(os.getpid(), signal.SIGSEGV)
        if x == "hang":
            time.sleep(3600)
    return [{"item": x, "twice": 2 * x} for x in chunk]


def pairs_or_die(chunk, **kw):
    """batch.run_pairs, but a pair whose clip B is "die" kills its worker."""
    if any(b == "die" for _, b in chunk):
        os.kill(os.getpid(), signal.SIGSEGV)
    return batch.run_pairs(chunk, **kw)


def test_a_dying_worker_costs_only_its_own_item(monkeypatch):
    items = [1, 2, 3, "die", 5, 6, 7, 8]
    got = list(batch.execute(items_or_die, [items[:4], items[4:]], jobs=2))
    results = {}
    for chunk, res in got:
        if isinstance(res, BaseException):
            assert chunk == ["die"] and "killed by SIGSEGV" in str(res), (chunk, res)
            results["die"] = res
        else:
            results.update({r["item"]: r["twice"] for r in res})
    assert results.pop("die") and results == {x: 2 * x for x in items if x != "die"}


def test_a_hanging_worker_is_stopped_at_the_time_limit(monkeypatch):
    monkeypatch.setattr(batch, "_GRACE_SECONDS", 1.0)
    got = list(batch.execute(items_or_die, [[1, "hang", 3], [4]], jobs=2, timeout=1.0))
    errors = [(c, r) for c, r in got if isinstance(r, BaseException)]
    assert [c for c, _ in errors] == [["hang"]] and "time limit" in str(errors[0][1])
    assert sorted(r["item"] for _, res in got if not isinstance(res, BaseException) for r in res) == [1, 3, 4]


def test_batch_jobs_2_writes_every_good_row_when_a_worker_dies(tmp_path, monkeypatch):
    monkeypatch.setattr(batch, "run_pairs", pairs_or_die)
    good = [("demo:neutral", "demo:old"), ("demo:old", "demo:neutral"), ("demo:neutral", "demo:limp-left")]
    out = tmp_path / "r.csv"
    s = batch.run_batch(good + [("demo:neutral", "die")], out, jobs=2, progress=False, params={"k": 4})
    rows = {(r["a"], r["b"]): r for r in read_csv(out)}
    assert (s["ok"], s["errors"]) == (3, 1) and len(rows) == 4
    assert all(rows[p]["status"] == "ok" for p in good)
    assert "killed by SIGSEGV" in rows[("demo:neutral", "die")]["error"]


def test_pair_timeout_in_this_process(monkeypatch):
    monkeypatch.setattr(batch, "open_cached", lambda spec: time.sleep(30))
    t0 = time.monotonic()
    row = batch.run_pair("demo:neutral", "demo:old", timeout=0.5)
    assert row["status"] == "error" and "0.5 s time limit (--pair-timeout)" in row["error"]
    assert time.monotonic() - t0 < 20


def test_jobs_is_clamped_to_the_machine_and_timeouts_checked(capsys):
    from motionviewer.commands.batch import check_execution

    args = argparse.Namespace(jobs=100_000, scheduler=None, pair_timeout=None, out="r.csv")
    check_execution(args)
    assert args.jobs == batch.usable_cpus() and args.timeout == batch.DEFAULT_PAIR_TIMEOUT
    assert "note: --jobs 100000 is more than the" in capsys.readouterr().err
    args = argparse.Namespace(jobs=1, scheduler=None, pair_timeout=0.0, out=None)
    check_execution(args)
    assert args.timeout is None
    for bad in ("-1", "nan", "inf"):
        one_line_error(capsys, ["batch", "demo:neutral", "demo:old", "--out", "r.csv", "--pair-timeout", bad],
                       "--pair-timeout must be")


def test_the_output_never_replaces_an_input(tmp_path, capsys):
    pairs = tmp_path / "P.csv"
    pairs.write_text("a,b\ndemo:old,demo:neutral\n")
    one_line_error(capsys, ["batch", "--pairs", pairs, "--out", pairs, "--no-progress"], "would replace the input")
    assert pairs.read_text() == "a,b\ndemo:old,demo:neutral\n"
    clip = tmp_path / "clip.csv"
    assert main(["convert", "demo:neutral", str(clip)]) == 0
    before = clip.read_bytes()
    one_line_error(capsys, ["batch", clip, "demo:old", "--out", clip, "--no-progress"], "would replace the input")
    assert clip.read_bytes() == before
    link = tmp_path / "link.csv"
    link.symlink_to(clip)
    one_line_error(capsys, ["batch", clip, "demo:old", "--out", link, "--no-progress"], "would replace the input")


def test_a_second_writer_on_one_out_is_refused(tmp_path, capsys):
    out = tmp_path / "r.csv"
    store = batch.ResultStore(out)
    try:
        one_line_error(capsys, ["batch", "demo:neutral", "demo:old", "--out", out, "--no-progress"],
                       "another batch run is writing this table")
    finally:
        store.close()
    assert main(["batch", "demo:neutral", "demo:old", "--out", str(out), "--no-progress", "-k", "4"]) == 0
    assert len(read_csv(out)) == 2


def test_two_batch_processes_on_one_out_lose_no_row(tmp_path):
    """Before the lock both exited 0 and the table kept 15 of their 30 rows. Now the second
    refuses in one line while the first runs, or (started after it ended) adds its own rows."""
    out = tmp_path / "r.csv"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    sets = [["demo:neutral", "demo:old", "demo:limp-left"], ["demo:sad", "demo:happy", "demo:proud"]]
    procs = [subprocess.Popen([sys.executable, "-m", "motionviewer", "batch", *clips, "--out", str(out), "-k", "4",
                               "--no-progress"], env=env, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
             for clips in sets]
    results = [(p.wait(timeout=300), p.stderr.read()) for p in procs]
    rows = {(r["a"], r["b"]) for r in read_csv(out)}
    for (rc, err), clips in zip(results, sets):
        mine = {(a, b) for a in clips for b in clips if a != b}
        if rc == 0:
            assert mine <= rows
        else:
            assert rc == 2 and "another batch run is writing this table" in err and len(err.strip().splitlines()) == 1
    assert any(rc == 0 for rc, _ in results)


@pytest.mark.parametrize("kind", ["fifo", "dev_zero", "field_limit", "directory", "not_utf8"])
def test_hostile_pairs_files(tmp_path, capsys, kind):
    p = tmp_path / "pairs.csv"
    if kind == "fifo":
        os.mkfifo(p)
    elif kind == "dev_zero":
        p.symlink_to("/dev/zero")
    elif kind == "field_limit":
        p.write_text("a,b\n" + "x" * 200_000 + ",demo:old\n")
    elif kind == "directory":
        p.mkdir()
    else:
        p.write_bytes(b"a,b\n\xff,demo:old\n")
    fragment = {"field_limit": "field larger than field limit", "directory": "is a directory",
                "not_utf8": "not UTF-8"}.get(kind, "not a regular file")
    one_line_error(capsys, ["batch", "--pairs", p, "--out", tmp_path / "r.csv", "--no-progress"], fragment)


@pytest.mark.parametrize("line,fragment", [
    ("[1, 2]", "r.csv.part.jsonl:1: not a row"),
    ('{"a": 1, "b": 2}', "r.csv.part.jsonl:1: not a row"),
    ("[" * 100_000 + "]" * 100_000, "r.csv.part.jsonl:1: is nested more than 64"),
    ('{"a": "x", "b": "y", "v": 1e400}', "beyond the range of a float"),
])
def test_hostile_journal_lines(tmp_path, capsys, line, fragment):
    (tmp_path / "r.csv.part.jsonl").write_text(line + "\n")
    one_line_error(capsys, ["batch", "demo:neutral", "demo:old", "--out", tmp_path / "r.csv", "--no-progress"],
                   fragment)


@pytest.mark.parametrize("which", ["journal", "out"])
@pytest.mark.parametrize("kind", ["fifo", "dev_zero"])
def test_a_fifo_or_device_as_journal_or_table(tmp_path, capsys, which, kind):
    out = tmp_path / "r.csv"
    p = out if which == "out" else tmp_path / "r.csv.part.jsonl"
    if kind == "fifo":
        os.mkfifo(p)
    else:
        p.symlink_to("/dev/zero")
    one_line_error(capsys, ["batch", "demo:neutral", "demo:old", "--out", out, "--no-progress"], "not a regular file")


def test_a_refused_run_leaves_no_journal(tmp_path, capsys):
    out = tmp_path / "r.csv"
    out.write_text("a,b,status,error,params.k\ndemo:neutral,demo:old,ok,,6\n")
    one_line_error(capsys, ["batch", "demo:neutral", "demo:old", "--out", out, "--no-progress", "-k", "7"],
                   "other parameters")
    assert sorted(os.listdir(tmp_path)) == ["r.csv"]


def test_scheduler_addresses_that_are_not_dask_s(tmp_path, capsys):
    pytest.importorskip("dask.distributed")
    for address in ("ucx://127.0.0.1:1", "http://x", "nonsense"):
        one_line_error(capsys, ["batch", "demo:neutral", "demo:old", "--out", tmp_path / "r.csv", "--scheduler", address,
                                "--no-progress"], "give 'local' or a scheduler address")


def test_a_scheduler_answering_nonsense_is_one_line(tmp_path, capsys):
    pytest.importorskip("dask.distributed")
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(4)
    srv.settimeout(30)

    def serve():
        try:
            while True:
                conn, _ = srv.accept()
                conn.sendall(b"\xff" * 64)  # frame lengths of 2^64 - 1
                time.sleep(0.2)
                conn.close()
        except OSError:
            pass

    threading.Thread(target=serve, daemon=True).start()
    try:
        one_line_error(capsys, ["batch", "demo:neutral", "demo:old", "--out", tmp_path / "r.csv", "--scheduler",
                                f"tcp://127.0.0.1:{srv.getsockname()[1]}", "--no-progress"], "Dask scheduler at")
    finally:
        srv.close()


def test_similar_with_an_unreadable_query_exits_2_naming_it(tmp_path, capsys):
    bad = tmp_path / "q.bvh"
    bad.write_text("not a bvh\n")
    one_line_error(capsys, ["similar", bad, "demo:old", "demo:neutral", "--no-progress"], str(bad))
    fifo = tmp_path / "q.glb"
    os.mkfifo(fifo)
    one_line_error(capsys, ["similar", fifo, "demo:old", "--no-progress"], "not a regular file")


def test_similar_with_a_fifo_candidate_skips_it(tmp_path, capsys):
    fifo = tmp_path / "c.npy"
    os.mkfifo(fifo)
    assert main(["similar", "demo:neutral", "demo:old", str(fifo), "--no-progress", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert [h["clip"] for h in d["hits"]] == ["demo:old"]
    assert d["errors"][0]["clip"] == str(fifo) and "not a regular file" in d["errors"][0]["error"]
