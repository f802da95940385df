"""Long viewer session: thousands of parameter changes and file switches; memory and leaks.

Drives the real main window (three PyVista viewports, the DTW plot, the worker thread) through
``--changes`` parameter changes (alpha most of the time, as a slider drag does; now and then k, f,
mode or levels, which re-run the decomposition in the worker) and ``--switches`` file switches
(clip B replaced by another real walk, a built-in demo, or a file from the bad-input corpus,
which must give a dialog and leave the window as it was). It reports, at the start, at intervals
and at the end: resident memory (RSS), Python heap (tracemalloc), Qt widgets and QObjects, VTK
actors in the renderers and Python-wrapped VTK objects, open plotters and the sizes of the
session caches. A leak shows as a figure that grows with the number of steps; a bounded cache
levels off.

Run it under an X server (the viewports need OpenGL):

    xvfb-run -a -s "-screen 0 1920x1080x24" python benchmarks/long_session.py
    xvfb-run -a -s "-screen 0 1920x1080x24" python benchmarks/long_session.py --changes 500 --switches 100

The baseline of every ratio is the same run's figure after warm-up (the first few switches and
changes, which fill the caches and import everything).

``--two-viewers ROUNDS`` runs instead two viewer processes on one settings file, as when the
second viewer's recent files were lost (issue 15): each opens ROUNDS real clips (under names of
its own, so every entry can be traced), changes a parameter and saves its settings, both at the
same time; see :func:`two_viewers`.

    xvfb-run -a -s "-screen 0 1920x1080x24" python benchmarks/long_session.py --two-viewers 100
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import random
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import ROOT, SHARED_DATA  # noqa: E402

BAD = ROOT / "tests" / "data" / "bad"


def rss_mb() -> float:
    """Resident set size of this process in MiB (from /proc; 0 where that does not exist)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
    except (OSError, ValueError):
        return 0.0


def counts(window) -> dict:
    """What could leak: widgets, QObjects, VTK actors/props/objects, plotters, cache sizes."""
    import pyvista as pv
    import vtk
    from qtpy import QtCore, QtWidgets

    gc.collect()
    actors = props = 0
    for v in window.views.values():
        for r in v.plotter.renderers:
            actors += r.GetActors().GetNumberOfItems()
            props += r.GetViewProps().GetNumberOfItems()
    s = window.session
    return {
        "rss_mb": round(rss_mb(), 1),
        "py_heap_mb": round(tracemalloc.get_traced_memory()[0] / 2**20, 1),
        "qt_widgets": len(QtWidgets.QApplication.allWidgets()),
        "qobjects": len(window.findChildren(QtCore.QObject)),
        "vtk_actors": actors,
        "vtk_props": props,
        "vtk_py_objects": sum(isinstance(o, vtk.vtkObjectBase) for o in gc.get_objects()),
        "plotters_open": sum(not getattr(p, "_closed", True) for p in pv.plotting.plotter._ALL_PLOTTERS.values()),
        "session_decompositions": 0 if s is None else len(s._decomp),  # noqa: SLF001 - measuring the cache
        "session_blenders": 0 if s is None else len(s._blend),  # noqa: SLF001
    }


def wait_idle(app, window, timeout_s=120.0):
    """Process events until the worker is idle; then deliver deferred deletes too, as the real
    event loop does after each user action (a local ``processEvents`` loop never runs them, so
    without this a ``deleteLater`` would look like a leak here)."""
    from qtpy import QtCore

    t = time.perf_counter()
    while window.worker.busy:
        app.processEvents()
        time.sleep(0.001)
        if time.perf_counter() - t > timeout_s:
            raise RuntimeError("the worker did not finish")
    app.processEvents()
    QtCore.QCoreApplication.sendPostedEvents(None, QtCore.QEvent.Type.DeferredDelete)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--two-viewers", type=int, metavar="ROUNDS", help="two viewers on one settings file instead")
    ap.add_argument("--viewer-child", metavar="NAME", help=argparse.SUPPRESS)  # one of the two viewers
    ap.add_argument("--variant", default="current", help=argparse.SUPPRESS)  # the child's add_recent
    ap.add_argument("--log", help=argparse.SUPPRESS)
    ap.add_argument("--changes", type=int, default=5000, help="parameter changes (default 5000)")
    ap.add_argument("--switches", type=int, default=1000, help="file switches (default 1000)")
    ap.add_argument("--seed", type=int, default=6)
    ap.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = ap.parse_args(argv)
    if args.viewer_child:
        return viewer_child(args)
    if args.two_viewers:
        return two_viewers(args)

    bandai = sorted((SHARED_DATA / "bandai-walks").glob("*.bvh"))
    if not bandai:
        sys.exit(f"benchmark needs the real clips in {SHARED_DATA} (set MOTIONVIEWER_SHARED_DATA)")
    cmu = sorted((SHARED_DATA / "cmu-142").glob("*.bvh"))
    amc = [SHARED_DATA / "cmu-asf-amc" / "11_01.amc"]
    manifest = json.loads((BAD / "manifest.json").read_text())
    bad = [BAD / k for k, v in sorted(manifest.items()) if "error" in v]
    demos = ["demo:neutral", "demo:limp-left?seed=2", "demo:old"]

    os.environ.setdefault("MOTIONVIEWER_SETTINGS", os.path.join(tempfile.mkdtemp(), "settings.ini"))
    from qtpy import QtWidgets

    from motionviewer.gui.app import teardown
    from motionviewer.gui.main_window import MainWindow

    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication(["long_session"])
    dialogs = []
    QtWidgets.QMessageBox.critical = staticmethod(lambda parent, title, text, *a, **k: dialogs.append((title, text)))

    tracemalloc.start()
    rnd = random.Random(args.seed)
    window = MainWindow(restore=False)
    window.resize(900, 600)
    window.show()
    app.processEvents()
    t0 = time.perf_counter()
    assert window.open_pair(str(bandai[0]), str(bandai[1]), report=False)
    wait_idle(app, window)
    print(f"opened the pair in {time.perf_counter() - t0:.2f} s")

    figures = {"timeline": []}
    failures = []

    def snapshot(label, step):
        c = counts(window)
        c.update(label=label, step=step, dialogs=len(dialogs))
        figures["timeline"].append(c)
        print(f"  {label:<20} step {step:>5}: rss {c['rss_mb']:7.1f} MiB  heap {c['py_heap_mb']:6.1f} MiB  "
              f"widgets {c['qt_widgets']:4d}  qobjects {c['qobjects']:5d}  actors {c['vtk_actors']:3d}  "
              f"vtk objs {c['vtk_py_objects']:5d}  plotters {c['plotters_open']}  "
              f"cache {c['session_decompositions']}/{c['session_blenders']}  dialogs {c['dialogs']}")
        return c

    def check_state(where):
        """After any step the window shows a result for its current parameters and clips."""
        if window.result is None or window.session is None:
            failures.append(f"{where}: no result on screen")
            return
        if window.result.params != window.params:
            failures.append(f"{where}: result for {window.result.params} but params {window.params}")

    # warm-up: fills the caches, imports everything; the baseline of the ratios below
    for i in range(20):
        window.set_params(alpha=rnd.random())
        app.processEvents()
    baseline = snapshot("baseline", 0)

    # -- parameter changes ------------------------------------------------------------------
    t = time.perf_counter()
    slow = 0
    ks = [6, 8, 10, 12]
    fs = [0.05, 0.1, 0.2, 0.3]
    for i in range(1, args.changes + 1):
        r = rnd.random()
        if r < 0.9:
            window.set_params(alpha=round(rnd.random(), 2))  # a slider step: synchronous, cached decomposition
        elif r < 0.95:
            window.set_params(k=rnd.choice(ks), f=rnd.choice(fs))
            slow += 1
        elif r < 0.98:
            window.set_params(mode="exchange", levels=2, level=rnd.choice([0, 1]))
            slow += 1
        else:
            window.set_params(mode="blend", levels=1, level=0)
        if i % 50 == 0:
            window.clock.seek(rnd.randrange(window.clock.n_frames))  # a scrub now and then
        if window.worker.busy:
            wait_idle(app, window)
        else:
            app.processEvents()
        check_state(f"change {i}")
        if i % max(1, args.changes // 5) == 0:
            snapshot("changes", i)
    t_changes = time.perf_counter() - t
    after_changes = figures["timeline"][-1]

    # -- file switches ------------------------------------------------------------------------
    t = time.perf_counter()
    n_bad = n_ok = 0
    for i in range(1, args.switches + 1):
        r = rnd.random()
        if r < 0.55:
            spec, expect_ok = str(rnd.choice(bandai)), True
        elif r < 0.60:
            spec, expect_ok = str(rnd.choice(cmu + amc)), None  # the AMC needs a mapping the built-in may lack
        elif r < 0.70:
            spec, expect_ok = rnd.choice(demos), True
        else:
            spec, expect_ok = str(rnd.choice(bad)), False
        before = (window.specs["b"], window.params, window.result)
        n_dialogs = len(dialogs)
        ok = window.open_clip("b", spec)
        wait_idle(app, window)
        if ok:
            n_ok += 1
        else:
            n_bad += 1
            if len(dialogs) != n_dialogs + 1:
                failures.append(f"switch {i} ({spec}): failed without exactly one dialog")
            if (window.specs["b"], window.params) != before[:2] or window.result is not before[2]:
                failures.append(f"switch {i} ({spec}): a failed open changed the window")
        if expect_ok is not None and ok != expect_ok:
            failures.append(f"switch {i} ({spec}): opened={ok}, expected {expect_ok}"
                            + (f" ({dialogs[-1][1][:120]})" if dialogs and not ok else ""))
        check_state(f"switch {i}")
        if i % max(1, args.switches // 5) == 0:
            snapshot("switches", i)
    t_switches = time.perf_counter() - t
    end = figures["timeline"][-1]

    print()
    print(f"parameter changes: {args.changes} in {t_changes:.1f} s ({1e3 * t_changes / max(1, args.changes):.2f} ms each; "
          f"{slow} re-ran the decomposition)")
    print(f"file switches:     {args.switches} in {t_switches:.1f} s ({1e3 * t_switches / max(1, args.switches):.1f} ms each; "
          f"{n_ok} opened, {n_bad} refused with a dialog)")
    for key in ("rss_mb", "py_heap_mb", "qt_widgets", "qobjects", "vtk_actors", "vtk_props", "vtk_py_objects",
                "plotters_open"):
        b, m, e = baseline[key], after_changes[key], end[key]
        ratio = (e / b) if b else float("nan")
        print(f"  {key:<16} baseline {b:>8}  after changes {m:>8}  end {e:>8}  end/baseline {ratio:5.2f}")
    print(f"failures: {len(failures)}")
    for f in failures[:20]:
        print("  ", f)
    teardown(window)
    figures.update(changes=args.changes, switches=args.switches, seconds_changes=t_changes,
                   seconds_switches=t_switches, opened=n_ok, refused=n_bad, failures=failures,
                   dialogs=len(dialogs))
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1))
    return 1 if failures else 0


# -- two viewers on one settings file ------------------------------------------------------------


def _old_add_recent(w, spec, sync) -> None:
    """add_recent as it was before issue 15's fixes, the baselines that show what the check finds:
    without ``sync``, the list from the cache read at start-up (or at the last save), written at
    the next sync; with it, synced before and after but not under a lock."""
    from motionviewer.gui import menus, settings
    from motionviewer.viewer import push_recent

    if sync:
        w.settings.sync()
    w.settings.setValue("recent", json.dumps(push_recent(settings.recent(w.settings), spec, settings.MAX_RECENT)))
    if sync:
        w.settings.sync()
    menus.refresh_recent(w)


#: the add_recent each variant of the run uses
VARIANTS = {"current": None, "synced, no lock": lambda w, spec: _old_add_recent(w, spec, True),
            "cached (the first bug)": lambda w, spec: _old_add_recent(w, spec, False)}


def viewer_child(args) -> int:
    """One viewer of :func:`two_viewers`: a real window that opens ``--two-viewers`` clips as B,
    changes alpha and saves its settings after each; every recent-files write is logged with its
    start and end time and the list it left in the file (JSON lines in ``--log``)."""
    from qtpy import QtWidgets

    from motionviewer.gui import settings
    from motionviewer.gui.app import teardown
    from motionviewer.gui.main_window import MainWindow

    clips = sorted((SHARED_DATA / "bandai-walks").glob("*.bvh"))
    links = Path(tempfile.mkdtemp(prefix=f"viewer-{args.viewer_child}-"))
    log = open(args.log, "w")
    add = VARIANTS[args.variant] or settings.add_recent

    def traced(w, spec):
        t0 = time.time()
        add(w, spec)
        t1 = time.time()
        log.write(json.dumps({"spec": spec, "t0": t0, "t1": t1, "list": settings.recent(w.settings)}) + "\n")

    settings.add_recent = traced  # the window calls it through the module
    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication(["long_session"])
    QtWidgets.QMessageBox.critical = staticmethod(lambda *a, **k: None)
    window = MainWindow()
    window.resize(900, 600)
    window.show()
    app.processEvents()
    rnd = random.Random(args.viewer_child)
    assert window.open_pair(str(clips[0]), str(clips[1]), report=False)
    wait_idle(app, window)
    print("ready", flush=True)
    sys.stdin.readline()  # both viewers start their rounds together
    save_s = 0.0
    t = time.perf_counter()
    for i in range(args.two_viewers):
        link = links / f"{args.viewer_child}-{i:04d}-{clips[i % len(clips)].name}"
        link.symlink_to(rnd.choice(clips))
        if not window.open_clip("b", str(link)):
            raise SystemExit(f"{link} did not open")
        wait_idle(app, window)
        window.set_params(alpha=round(rnd.random(), 2))
        wait_idle(app, window)
        t0 = time.perf_counter()
        window.save_settings()
        save_s += time.perf_counter() - t0
    log.close()
    print(json.dumps({"seconds": time.perf_counter() - t, "save_seconds": save_s, "saves": args.two_viewers}), flush=True)
    teardown(window)
    return 0


def lost_entries(records, limit=10) -> list:
    """Entries missing from a list they must still be in: ``(entry, list)`` pairs.

    ``records`` are dicts with ``spec``, ``t0`` and ``t1`` (the write's start and end, wall clock)
    and ``list`` (the recent files read back at the end of the write). An entry ``e`` leaves the
    list only when ``limit`` newer ones are pushed after it. Any write ``f`` that ended after ``e``
    began may have been put after it, so in the list that a write ``s`` (begun after ``e`` ended)
    read back, ``e`` must be present unless ``limit`` or more such ``f`` began before ``s`` ended.
    The count errs towards more pushes: what it calls lost is lost.
    """
    import numpy as np

    t0 = np.array([r["t0"] for r in records])
    t1 = np.array([r["t1"] for r in records])
    lost = []
    for i, e in enumerate(records):
        later = np.sort(t0[t1 > t0[i]])  # e itself among them: it began before it ended
        pushes = np.searchsorted(later, t1, side="left") - 1  # for each s, the f begun before s ended
        for j in np.flatnonzero((t0 > t1[i]) & (pushes < limit)):
            if e["spec"] not in records[j]["list"]:
                lost.append((e["spec"], records[j]["list"]))
    return lost


def _run_viewers(rounds, variant, folder) -> dict:
    """Two viewer processes on one new INI file; their records, timings and the file's checks."""
    import subprocess

    tag = list(VARIANTS).index(variant)
    ini = folder / f"settings-{tag}.ini"
    env = dict(os.environ, MOTIONVIEWER_SETTINGS=str(ini))
    procs, logs = {}, {}
    for name in ("A", "B"):
        logs[name] = folder / f"{name}-{tag}.jsonl"
        cmd = [sys.executable, __file__, "--two-viewers", str(rounds), "--viewer-child", name, "--log", str(logs[name]),
               "--variant", variant]
        procs[name] = subprocess.Popen(cmd, env=env, text=True, stdin=subprocess.PIPE, stdout=subprocess.PIPE)
    for name, p in procs.items():
        if p.stdout.readline().strip() != "ready":
            raise SystemExit(f"viewer {name} did not start")
    t = time.perf_counter()
    for p in procs.values():
        p.stdin.write("\n")
        p.stdin.flush()
    timings = {name: json.loads(p.stdout.readline()) for name, p in procs.items()}
    wall = time.perf_counter() - t
    for name, p in procs.items():
        if p.wait(timeout=300) != 0:
            raise SystemExit(f"viewer {name} failed")
    records = [dict(json.loads(line), viewer=name) for name in logs for line in logs[name].read_text().splitlines()]
    return {"records": records, "timings": timings, "wall": wall, "ini": _check_ini(ini)}


def _check_ini(ini) -> dict:
    """What a third viewer would read from the file: its status and whether each value parses."""
    from qtpy import QtCore

    from motionviewer.gui import settings

    s = QtCore.QSettings(str(ini), QtCore.QSettings.Format.IniFormat)
    raw = s.value("recent", "", type=str)
    try:
        recent_ok = isinstance(json.loads(raw), list)
    except ValueError:
        recent_ok = False
    try:
        pair_ok = len(json.loads(s.value("last_pair", "", type=str))) == 2
    except (ValueError, TypeError):
        pair_ok = False
    return {"status_ok": s.status() == QtCore.QSettings.Status.NoError, "recent_ok": recent_ok,
            "params_ok": settings.saved_params(s) is not None, "last_pair_ok": pair_ok,
            "recent": settings.recent(s)}


def two_viewers(args) -> int:
    """Both viewers with the current add_recent, then (the baselines) with the two before it."""
    folder = Path(tempfile.mkdtemp(prefix="two-viewers-"))
    runs = {variant: _run_viewers(args.two_viewers, variant, folder) for variant in VARIANTS}
    failures = []
    for label, r in runs.items():
        recs = r["records"]
        lost = lost_entries(recs)
        lost_specs = sorted({e for e, _ in lost})
        last = {v: max((x for x in recs if x["viewer"] == v), key=lambda x: x["t1"])["spec"] for v in ("A", "B")}
        final_has_both = all(spec in r["ini"]["recent"] for spec in last.values())
        # in the file left at the end: every entry fewer than 10 writes old (see lost_entries)
        final_lost = [e["spec"] for e in recs if sum(f["t1"] > e["t0"] for f in recs if f is not e) < 10
                      and e["spec"] not in r["ini"]["recent"]]
        saves = sum(tm["saves"] for tm in r["timings"].values())
        print(f"{label}: {len(recs)} recent-file writes and {saves} saves by two viewers in {r['wall']:.1f} s")
        for v, tm in r["timings"].items():
            print(f"  viewer {v}: {tm['seconds']:.1f} s for {args.two_viewers} rounds "
                  f"({1e3 * tm['seconds'] / args.two_viewers:.0f} ms each; save {1e3 * tm['save_seconds'] / args.two_viewers:.1f} ms)")
        print(f"  entries lost: {len(lost_specs)} ({len(lost)} lists read back after a write without an entry they must hold)")
        print(f"  final file: {len(final_lost)} of the last entries missing ({', '.join(os.path.basename(x) for x in final_lost[:4])})")
        print(f"  final file: {'both viewers' if final_has_both else 'NOT both viewers'}' last clips in the recent files; "
              + ", ".join(f"{k} {'yes' if v else 'NO'}" for k, v in r["ini"].items() if k != "recent"))
        r.update(lost=lost_specs, final_lost=final_lost, final_has_both=final_has_both)
        if label == "current" and (lost or final_lost or not final_has_both or not all(v for k, v in r["ini"].items() if k != "recent")):
            failures.append(label)
    print("entries lost, " + " / ".join(VARIANTS) + ": " + " / ".join(str(len(r["lost"])) for r in runs.values()))
    if args.json:
        Path(args.json).write_text(json.dumps({k: {kk: vv for kk, vv in r.items() if kk != "records"}
                                               for k, r in runs.items()}, indent=1))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
