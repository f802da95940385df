"""Frame time of the viewer: all three viewports and the DTW plot, on this machine's renderer.

Measures, in one run and one window (default 1280x800, the demo pair):

1. **in place** (what the viewer does): each playback frame writes the joint positions into the
   existing meshes (``SkeletonActor.update``), renders the three viewports once and lets Qt
   composite the window;
2. **rebuild** (the baseline): the same frames, but the skeleton and trail meshes of every
   viewport are rebuilt and re-added each frame;
3. **alpha change**: from a move of the alpha slider to the new result drawn (synthesis,
   updating the synthesised viewport, rendering, Qt events), median over alternating values;
4. **playback**: the clock's achieved frame rate over a few seconds of real-time playback.

Prints medians and the rebuild/in-place ratio. Targets (issue 4): at most 33 ms a frame (30 fps)
and an alpha change shown in under 50 ms; issue 23: an alpha change on screen within 1.5x one
in-place frame of the three viewports, measured in the same run (so at whatever load the machine
is under), with no floor rebuilt, and playback keeping real time (30 fps where a frame takes under
33 ms, else frames dropped and the share said in the status bar). Needs a display; without one it
starts Xvfb.

    python benchmarks/frame_time.py [--size 1280x800] [--frames 120] [A B]
"""

from __future__ import annotations

import argparse
import statistics
import time


def med_(values):
    return statistics.median(values)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("a", nargs="?", default="demo:neutral")
    ap.add_argument("b", nargs="?", default="demo:limp-left")
    ap.add_argument("--size", default="1280x800")
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--alpha-changes", type=int, default=30)
    ap.add_argument("--play-seconds", type=float, default=4.0)
    args = ap.parse_args(argv)
    w, h = (int(v) for v in args.size.split("x"))

    from motionviewer.gui.app import ensure_display, make_app, teardown

    ensure_display(start_xvfb=True)
    app = make_app()
    import os
    import tempfile

    os.environ["MOTIONVIEWER_SETTINGS"] = os.path.join(tempfile.mkdtemp(), "bench.ini")
    from qtpy import QtWidgets

    from motionviewer.gui.main_window import MainWindow
    from motionviewer.render.skeleton import SkeletonActor
    from motionviewer.render.stage import _Trail

    win = MainWindow(restore=False)
    win.resize(w, h)
    win.show()
    app.processEvents()
    win.open_pair(args.a, args.b, report=False)
    t0 = time.perf_counter()
    while win.worker.busy or win.result is None:
        app.processEvents()
        time.sleep(0.002)
        if time.perf_counter() - t0 > 120:
            raise SystemExit("synthesis did not finish")
    for _ in range(5):
        app.processEvents()
    n = win.clock.n_frames
    frames = [i % n for i in range(args.frames)]
    views = list(win.views.values())
    sizes = ", ".join(f"{v.rect().width()}x{v.rect().height()}" for v in views)

    split = {"pose+render": [], "qt": []}

    def frame_in_place(i):  # a playback frame (2D markers throttled to 10 Hz, as when playing)
        t = time.perf_counter()
        win.show_frame(i, playing=True)
        t1 = time.perf_counter()
        app.processEvents()  # Qt paints the 2D widgets and composites the window with the GL views
        split["pose+render"].append((t1 - t) * 1e3)
        split["qt"].append((time.perf_counter() - t1) * 1e3)

    def frame_in_place_plot(i):  # a seek/step frame: the 2D markers move too
        win.show_frame(i, playing=False)
        app.processEvents()

    def frame_rebuild(i):
        for v in views:
            st = v.stage
            v.plotter.subplot(0, v.index)  # the viewports share one interactor: add to this one's renderer
            st.skeleton.remove()
            st.skeleton = SkeletonActor(v.plotter, st.motion.joint_names, st.motion.parents, color=st._color,
                                        name=f"{st._name}-skeleton")
            trails = []
            for t in st.trails:
                v.plotter.remove_actor(t.actor, render=False)
                color = tuple(int(255 * c) for c in t.actor.prop.color)
                trails.append(_Trail(v.plotter, t.joint, color, t.length, f"{st._name}-trail-{len(trails)}"))
            st.trails = trails
        win.show_frame(i, playing=True)
        app.processEvents()

    def timed(fn, items):
        out = []
        for i in items:
            t = time.perf_counter()
            fn(i)
            out.append((time.perf_counter() - t) * 1e3)
        return out

    timed(frame_in_place, frames[:10])  # warm-up
    # interleaved blocks, so that a change in the machine's load hits both methods alike
    in_place, rebuild, with_plot = [], [], []
    block = max(1, len(frames) // 4)
    for start in range(0, len(frames), block):
        part = frames[start:start + block]
        in_place += timed(frame_in_place, part)
        rebuild += timed(frame_rebuild, part)
        with_plot += timed(frame_in_place_plot, part)
    pose_render, qt_events = med_(split["pose+render"][10:]), med_(split["qt"][10:])

    # alpha changes: slider move -> synthesis -> synthesised viewport updated and rendered
    slider = win.controls.alpha.slider
    alpha_ms, synth_ms = [], []
    floors = win.views["synth"].stage.n_floor_builds
    for j in range(args.alpha_changes):
        v = 30 + (j % 2) * 40  # alternate 0.3 / 0.7 so every change is a real change
        t = time.perf_counter()
        slider.setValue(v)
        app.processEvents()
        alpha_ms.append((time.perf_counter() - t) * 1e3)
        assert abs(win.result.params.alpha - v / 100) < 1e-9
        synth_ms.append(sum(x for x in win.result.timings_ms.values() if isinstance(x, (int, float))))

    # real-time playback: frames shown per second by the clock
    win.clock.seek(0)
    win.clock.play()
    shown0, t0 = win.n_frames_shown, time.perf_counter()
    while time.perf_counter() - t0 < args.play_seconds:
        app.processEvents()
    note = win.drop_note()
    dropped = win.clock.dropped_share
    win.clock.pause()
    shown = win.n_frames_shown - shown0
    elapsed = time.perf_counter() - t0
    clip_frames = elapsed * win.clock.fps

    med = statistics.median
    load = os.getloadavg()
    print(f"load average before the run: {load[0]:.2f} (2 cores; other processes inflate every figure)")
    print(f"viewer frame time, window {w}x{h} (viewports {sizes}), {len(frames)} frames, clips {args.a} / {args.b}")
    print(f"  renderer: {views[0].plotter.ren_win.ReportCapabilities().splitlines()[1].strip() if views[0].plotter.ren_win.ReportCapabilities() else '?'}")
    print(f"  in place (points updated)   median {med(in_place):7.1f} ms  p90 {sorted(in_place)[int(0.9 * len(in_place))]:7.1f} ms")
    print(f"    of which: posing + rendering the 3 viewports (one interactor) {pose_render:.1f} ms, Qt painting + compositing"
          f" the window {qt_events:.1f} ms")
    print(f"  in place, 2D markers too    median {med(with_plot):7.1f} ms  (a seek or step, not throttled)")
    print(f"  rebuild meshes each frame   median {med(rebuild):7.1f} ms  p90 {sorted(rebuild)[int(0.9 * len(rebuild))]:7.1f} ms")
    print(f"  ratio rebuild / in place    {med(rebuild) / med(in_place):.2f}x")
    print(f"  target <= 33 ms a frame:    {'met' if med(in_place) <= 33 else 'NOT met'}")
    print(f"  alpha change shown          median {med(alpha_ms):7.1f} ms  max {max(alpha_ms):.1f} ms"
          f"  (synthesis itself {med(synth_ms):.2f} ms)  target < 50 ms: {'met' if med(alpha_ms) < 50 else 'NOT met'}")
    ratio = med(alpha_ms) / med(in_place)
    print(f"  alpha change / in-place frame {ratio:.2f}x  target <= 1.5x: {'met' if ratio <= 1.5 else 'NOT met'}"
          f"  (floors rebuilt by {args.alpha_changes} alpha changes: {win.views['synth'].stage.n_floor_builds - floors})")
    print(f"  playback {args.play_seconds:.0f} s at {win.clock.fps:g} fps: {shown} frames shown of {clip_frames:.0f}"
          f" ({shown / elapsed:.1f} fps achieved, clock reported {win.clock.achieved_fps:.1f}; the rest dropped to keep real time)")
    print(f"    dropped {dropped:.0%}; on screen: {note or '(nothing: no frames dropped)'}")
    teardown(win)
    QtWidgets.QApplication.processEvents()


if __name__ == "__main__":
    main()
