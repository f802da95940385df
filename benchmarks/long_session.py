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
    ap.add_argument("--changes", type=int, default=5000, help="parameter changes (default 5000)")
    ap.add_argument("--switches", type=int, default=1000, help="file switches (default 1000)")
    ap.add_argument("--seed", type=int, default=6)
    ap.add_argument("--json", metavar="PATH", help="also write the figures as JSON")
    args = ap.parse_args(argv)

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


if __name__ == "__main__":
    sys.exit(main())
