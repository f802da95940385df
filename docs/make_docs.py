"""Regenerate the images of the user guide (docs/guide.md) with the project's own commands.

    python docs/make_docs.py            # everything (about two minutes on two cores)
    python docs/make_docs.py --quick    # skip the viewer GIF (ten viewer launches)

Every image is made by running ``motionviewer`` itself, exactly as a user would:

- ``viewer.png``, ``viewer-plot.png``: ``motionviewer view A B --screenshot ...`` (the viewer
  starts its own Xvfb when there is no display);
- ``screenshot.png`` (the README's first image): ``motionviewer view --screenshot ...`` on the
  default demo pair, as the README's command says;
- ``viewer-style.png`` (the README's overlay image): the viewer as a user sets it up, ghosts of
  A and B on, the result coloured by distance from A with its colour bar, the layer list, the
  style meter tab in front and the timeline, at alpha 0.8 (the View menu's options are not
  command-line flags, so a short script drives the window through the same calls the menu
  makes; see :data:`OVERLAY`);
- ``viewer-style-components.png``: the style panel (the style's basic motions, a level lit, the k
  plot) on the built-in limp (:data:`STYLE_PANEL`);
- ``viewer-1280x720-demo.png``, ``viewer-1280x720-advanced.png``, ``viewer-1920x1080.png``: the
  window at the two sizes its layout is made for, with a guided demo open and with *Advanced*
  unfolded (:data:`LAYOUT`);
- ``viewer.gif``: ten ``view --screenshot --frame N`` frames of the whole window, joined;
- ``walk.gif``: ``motionviewer video A B --out docs/walk.gif``;
- ``sweep-f.png``, ``sweep-k.png``: ``motionviewer sweep A B --param ... --plot ...``;
- the "Guided demos" section of guide.md (between its ``demos:start``/``demos:end`` markers):
  each demo's paragraph with the numbers measured on the built-in walks.

Clips: the Bandai-Namco normal and old walks from the shared test data when they are there
(``$MOTIONVIEWER_SHARED_DATA`` or ``../shared/data`` beside the checkout), else the built-in
``demo:neutral`` and ``demo:old`` walks, so the script runs on a fresh clone too.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent


def clips():
    data = Path(os.environ.get("MOTIONVIEWER_SHARED_DATA", ROOT.parent / "shared" / "data")) / "bandai-walks"
    a, b = data / "dataset-1_walk_normal_001.bvh", data / "dataset-1_walk_old_001.bvh"
    if a.is_file() and b.is_file():
        return str(a), str(b), "the Bandai-Namco normal and old walks"
    return "demo:neutral", "demo:old", "the built-in neutral and old walks"


def mv(*args):
    """Run ``motionviewer ARGS`` and fail loudly if it fails."""
    cmd = [sys.executable, "-m", "motionviewer", *map(str, args)]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"failed ({done.returncode}): {' '.join(cmd)}\n{done.stderr}")
    print(f"  {time.perf_counter() - t0:5.1f} s  motionviewer {' '.join(str(a) for a in args[:1])} ... {args[-1] if args else ''}")
    return done.stdout


#: the overlay screenshot's script: the window, with what View > Ghost of A / Ghost of B / Colour
#: the result by distance from A and the Style meter tab do, then File > Save screenshot's call
#: the start every screenshot script shares: a display, the application and ``window(size)``
_WINDOW = textwrap.dedent("""
    import sys
    import time
    from motionviewer.gui.app import ensure_display, make_app, teardown, _wait_idle
    ensure_display(start_xvfb=True)
    app = make_app()
    from qtpy import QtCore
    from motionviewer.demos import get_demo
    from motionviewer.gui.main_window import MainWindow
    from motionviewer.params import Params


    def window(size):
        w = MainWindow(restore=False)
        w.resize(*(int(v) for v in size.split("x")))
        w.setAttribute(QtCore.Qt.WidgetAttribute.WA_DontShowOnScreen, True)
        w.show()
        app.processEvents()
        return w
""")

OVERLAY = _WINDOW + textwrap.dedent("""
    a, b, out, frame, size = sys.argv[1:6]
    w = window(size)
    try:
        w.open_pair(a, b, Params(alpha=0.8), report=False)
        _wait_idle(w)
        w.model.set_options(ghost_a=True, ghost_b=True, distance_from="a")
        w.style_dock.raise_()
        w.clock.seek(int(frame))
        w.show_frame(int(frame))
        for _ in range(3):
            app.processEvents()
        w.save_screenshot(out)
    finally:
        teardown(w)
""")


#: the layout screenshots' script (issue 23): the window at a size, with a guided demo open or
#: the Advanced parameters unfolded, on the built-in pair the demos use
LAYOUT = _WINDOW + textwrap.dedent("""
    out, size, demo, advanced = sys.argv[1:5]
    w = window(size)
    try:
        w.open_pair("demo:neutral", "demo:limp-left", report=False)
        _wait_idle(w)
        if demo:
            w.apply_demo(get_demo(demo))
            _wait_idle(w)
        w.controls.set_advanced_open(advanced == "1")
        for _ in range(5):
            app.processEvents()
        w.clock.seek(40)
        w.show_frame(40)
        for _ in range(3):
            app.processEvents()
        w.save_screenshot(out)
    finally:
        teardown(w)
""")


#: the style panel's screenshot (issue 26): the demo limp at alpha 1, the style's first basic motion
#: selected (its bones lit on the result) and unfolded, the k plot computed
STYLE_PANEL = _WINDOW + textwrap.dedent("""
    out = sys.argv[1]
    w = window("1600x1000")
    try:
        w.open_pair("demo:neutral", "demo:limp-left", Params(alpha=1.0), report=False)
        _wait_idle(w)
        t0 = time.time()
        while w.model.curve is None and time.time() - t0 < 120:
            app.processEvents()
            time.sleep(0.02)
        w.style_panel_dock.raise_()
        w.resizeDocks([w.controls_dock, w.metrics_dock], [300, 700], QtCore.Qt.Orientation.Vertical)
        w.resizeDocks([w.controls_dock], [440], QtCore.Qt.Orientation.Horizontal)
        panel = w.style_panel
        panel.tree.topLevelItem(0).setExpanded(True)
        panel.tree.setCurrentItem(panel.tree.topLevelItem(0))  # as a click on the row: lights its bones
        w.clock.seek(40)
        w.show_frame(40)
        for _ in range(5):
            app.processEvents()
        w.save_screenshot(out)
    finally:
        teardown(w)
""")


def style_panel(out):
    """``viewer-style-components.png``: the style's basic motions in the viewer (the guide's figure)."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", STYLE_PANEL, str(out)], cwd=ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"failed ({done.returncode}): the style panel screenshot\n{done.stderr}")
    print(f"  {time.perf_counter() - t0:5.1f} s  style panel ... {out}")


def viewer_layouts():
    """``viewer-1280x720-demo.png`` (a guided demo open), ``viewer-1280x720-advanced.png`` and
    ``viewer-1920x1080.png``: the window at the two sizes its layout is made for."""
    for out, size, demo, advanced in (("viewer-1280x720-demo.png", "1280x720", "blend", "0"),
                                      ("viewer-1280x720-advanced.png", "1280x720", "", "1"),
                                      ("viewer-1920x1080.png", "1920x1080", "", "0")):
        t0 = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", LAYOUT, str(DOCS / out), size, demo, advanced], cwd=ROOT,
                              capture_output=True, text=True)
        if done.returncode != 0:
            sys.exit(f"failed ({done.returncode}): the layout screenshot {out}\n{done.stderr}")
        print(f"  {time.perf_counter() - t0:5.1f} s  viewer layout ... {out}")


def viewer_overlay(a, b, out, frame=40, size="1400x860"):
    """``viewer-style.png``: the synthesised view's overlay, the layer list, style meter and timeline."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", OVERLAY, a, b, str(out), str(frame), size], cwd=ROOT,
                          capture_output=True, text=True)
    if done.returncode != 0:
        sys.exit(f"failed ({done.returncode}): the overlay screenshot\n{done.stderr}")
    print(f"  {time.perf_counter() - t0:5.1f} s  viewer overlay ... {out}")


def viewer_gif(a, b, out, n=10, step=6, scale=0.5):
    """A short GIF of the viewer window: ``n`` screenshots ``step`` frames apart, joined."""
    from PIL import Image

    from motionviewer.core.io.atomic import atomic_path

    frames = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(n):
            png = Path(tmp) / f"{i:02d}.png"
            mv("view", a, b, "--screenshot", png, "--frame", 30 + i * step, "--size", "1400x860")
            img = Image.open(png).convert("RGB")
            frames.append(img.resize((int(img.width * scale), int(img.height * scale)), Image.LANCZOS))
    palette = frames[0].quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    frames = [f.quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    with atomic_path(out, suffix=".gif") as tmp:
        frames[0].save(tmp, format="GIF", save_all=True, append_images=frames[1:], duration=int(1000 * step / 30),
                       loop=0, disposal=1)


def demos_section() -> str:
    from motionviewer.demos import DEMOS, explain

    parts = []
    for d in DEMOS:
        _, text, _ = explain(d.name)
        parts.append(f"### {d.title} (`{d.name}`)\n\n" + textwrap.fill(text, 100) + "\n")
    return "\n".join(parts)


def update_guide(section: str):
    guide = DOCS / "guide.md"
    text = guide.read_text(encoding="utf-8")
    start, end = "<!-- demos:start -->", "<!-- demos:end -->"
    if start not in text or end not in text:
        sys.exit(f"{guide}: the markers {start} / {end} are missing")
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    from motionviewer.core.io.atomic import atomic_write_text

    atomic_write_text(guide, f"{head}{start}\n{section}\n{end}{tail}")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="skip the viewer GIF")
    args = p.parse_args(argv)
    a, b, what = clips()
    print(f"clips: {what}")
    mv("view", "--screenshot", DOCS / "screenshot.png", "--frame", 40, "--size", "1500x950")
    viewer_overlay(a, b, DOCS / "viewer-style.png", size="1280x720")  # the size the layout is made to fit
    viewer_layouts()
    style_panel(DOCS / "viewer-style-components.png")
    mv("view", a, b, "--screenshot", DOCS / "viewer.png", "--frame", 40, "--size", "1400x860")
    mv("view", a, b, "--screenshot", DOCS / "viewer-plot.png", "--frame", 40, "--size", "1400x860", "--viewport", "plot")
    mv("video", a, b, "--out", DOCS / "walk.gif", "--size", "840x315", "--fps", "15", "--frames", "45", "--no-progress",
       "--no-sidecar")
    mv("sweep", a, b, "--param", "f", "--values", "0,0.1,...,1", "--plot", DOCS / "sweep-f.png")
    mv("sweep", a, b, "--param", "k", "--values", "1,2,...,8", "--plot", DOCS / "sweep-k.png")
    update_guide(demos_section())
    if not args.quick:
        viewer_gif(a, b, DOCS / "viewer.gif")
    print("done: " + ", ".join(sorted(p.name for p in DOCS.iterdir() if p.suffix in (".png", ".gif"))))


if __name__ == "__main__":
    main()
