"""The DTW alignment plot (the paper's figure 2), drawn with pyqtgraph.

Top: both clips' signals (the DTW feature, e.g. both ankle heights), A raised and B lowered, with one line per matched frame pair
drawn as a single ``connect="pairs"`` item. Bottom: A's signal and B's warped onto A's timeline.
A vertical line marks the current frame of A (both plots) and a dot the matched frame of B.

Why pyqtgraph: measured here, it redraws this plot (174 mapping lines) in 6-13 ms, against
53-68 ms for a full draw of matplotlib's Qt canvas and 24-52 ms for ``pv.Chart2D``; the marker
moves every playback frame, so the plot must cost little next to the 3D views.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from qtpy import QtCore, QtGui, QtWidgets

from motionviewer.viewer import matched_index

__all__ = ["AlignmentPlot", "pair_lines"]

log = logging.getLogger(__name__)

#: at most this many matching lines are drawn (a subsample of the path): more only darkens the plot
MAX_LINES = 180


def pair_lines(path: Any, signal_a: Any, signal_b: Any, offset: float, max_lines: int = MAX_LINES) -> tuple:
    """Coordinates of the lines joining matched frames, for one ``connect="pairs"`` curve.

    Parameters
    ----------
    path : ndarray of int, shape (n, 2)
        Matched (frame of A, frame of B) pairs.
    signal_a : ndarray, shape (F1,)
    signal_b : ndarray, shape (F2,)
    offset : float
        A is drawn at ``+offset``, B at ``-offset``.

    Returns
    -------
    x, y : ndarray, shape (2 m,)
        Alternating start and end points, ``m <= max_lines``.
    """
    path = np.asarray(path, dtype=int).reshape(-1, 2)
    if len(path) == 0:
        return np.zeros(0), np.zeros(0)
    step = max(1, int(np.ceil(len(path) / max_lines)))
    p = path[::step]
    x = np.empty(2 * len(p))
    y = np.empty(2 * len(p))
    x[0::2], x[1::2] = p[:, 0], p[:, 1]
    y[0::2] = np.asarray(signal_a)[p[:, 0]] + offset
    y[1::2] = np.asarray(signal_b)[p[:, 1]] - offset
    return x, y


#: what the plot's curve is, for each DTW feature (a signal of several columns shows its first)
SIGNAL_TEXT = {
    "height": "{joint} height",
    "height+velocity": "{joint} height and vertical speed (height shown)",
    "feet": "both ankle heights (left ankle shown)",
    "feet-z": "both ankles, scaled per clip (left height shown)",
    "position": "{joint} position (x shown)",
    "pose": "every joint ({joint} height shown)",
}


def _key(colour, text, dashed=False):
    mark = "- -" if dashed else "&#9473;&#9473;"
    return f"<span style='color:{colour}'>{mark}</span> {text}"


#: the legends, in the titles (HTML, in the curves' colours)
LEGEND_TOP = "   ".join([_key("#5aaaff", "A (raised)"), _key("#ff963c", "B, its own frames (lowered)"),
                         _key("#9696a0", "matched frames")])
LEGEND_BOTTOM = "   ".join([_key("#5aaaff", "A"), _key("#ff963c", "B warped onto A", dashed=True)])


def signal_text(feature: str | None, joint: str = "l_ankle") -> str:
    """``SIGNAL_TEXT`` of a feature, the joint spoken (``l_ankle`` -> ``left ankle``)."""
    spoken = joint.replace("l_", "left ", 1).replace("r_", "right ", 1).replace("_", " ")
    return SIGNAL_TEXT.get(feature or "height", "{joint} height").format(joint=spoken)


def _flat(signal):
    """A 1-D view of a signal (the first column of a multi-feature one)."""
    s = np.asarray(signal, dtype=float)
    return s if s.ndim == 1 else s.reshape(len(s), -1)[:, 0]


_SPACED_AXIS: Any = None


def _next_step(step: float) -> float:
    """The next round tick step above ``step`` (1, 2, 5 times a power of ten)."""
    mag = 10.0 ** np.floor(np.log10(step) + 1e-9)
    return next(m * mag for m in (2.0, 5.0, 10.0) if m * mag > step * (1 + 1e-9))


def _spaced_axis(pg: Any) -> Any:
    """A vertical pyqtgraph axis whose labelled ticks are at least 1.5 text lines apart.

    pyqtgraph always labels its coarsest tick level, however little room there is: in the lower
    plot (about 30 px tall at 1280 x 720) the Bandai walks' heights got 0.15, 0.20 and 0.25 drawn
    over each other. This axis widens the major step (1, 2, 5 times a power of ten) until the
    labels fit and drops the finer levels. (A class made on first use: pyqtgraph is imported
    only when the plots are built.)
    """
    global _SPACED_AXIS
    if _SPACED_AXIS is None:
        class SpacedAxis(pg.AxisItem):
            single_places: int | None = None  # decimals of a lone label, else None

            def tickSpacing(self, minVal: float, maxVal: float, size: float) -> list:  # noqa: N802,N803 - pyqtgraph's
                levels = super().tickSpacing(minVal, maxVal, size)
                span = float(maxVal - minVal)
                if not levels or span <= 0 or size <= 0:
                    return levels
                font = self.style.get("tickFont") or self.font()
                room = 1.5 * QtGui.QFontMetrics(font).height()  # pixels a label needs, gap included
                step = float(levels[0][0])
                while step * size / span < room:
                    wider = _next_step(step)
                    if np.floor(maxVal / wider) < np.ceil(minVal / wider):  # none left in view:
                        # one label, a tick nearest the middle (a spacing past the range draws
                        # only its offset)
                        # (at pyqtgraph's own step: a coarser one could put it near an edge,
                        # where pyqtgraph drops a label that does not fit the axis)
                        first = float(levels[0][0])
                        middle = np.round((minVal + maxVal) / 2 / first) * first
                        self.single_places = max(0, int(np.ceil(-np.log10(first) - 1e-9)))
                        return [(100.0 * span, float(min(max(middle, minVal), maxVal)))]
                    step = wider
                self.single_places = None
                return [(step, 0.0)]

            def tickStrings(self, values: list, scale: float, spacing: float) -> list:  # noqa: N802 - pyqtgraph's
                places = getattr(self, "single_places", None)
                if places is None:  # pyqtgraph's own digits, from the spacing
                    return super().tickStrings(values, scale, spacing)
                return [f"{v * scale:.{places}f}" for v in values]  # one label: the step's digits

        _SPACED_AXIS = SpacedAxis
    return _SPACED_AXIS


class AlignmentPlot(QtWidgets.QWidget):
    """Figure 2 of the paper, synchronised to playback.

    Signals
    -------
    frame_clicked(int)
        The user clicked a frame of A in either plot (the window seeks there).
    """

    frame_clicked = QtCore.Signal(int)

    def __init__(self, parent: QtWidgets.QWidget | None = None, defer: bool = False) -> None:
        super().__init__(parent)
        lay = self._layout = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        self.widget: Any = None  # a pyqtgraph GraphicsLayoutWidget once built
        # the start-up builds the viewports first: pyqtgraph's import (~0.2 s) waits for build()
        self._placeholder = QtWidgets.QLabel("DTW alignment plot: loading...")
        self._placeholder.setAlignment(QtCore.Qt.AlignmentFlag.AlignCenter)
        lay.addWidget(self._placeholder)
        # two plots with axes and titles: below this their curves flatten into lines (a demo's
        # paragraph under the views takes the room from the 3D views instead)
        self.setMinimumHeight(170)
        if not defer:
            self.build()

    def build(self) -> None:
        """Create the plots (once; ``defer=True`` left them to this call)."""
        if self.widget is not None:
            return
        import pyqtgraph as pg

        pg.setConfigOptions(antialias=False, background="#1e2028", foreground="#d0d0d8")
        self.widget = pg.GraphicsLayoutWidget()
        self._layout.replaceWidget(self._placeholder, self.widget)
        self.widget.show()
        self._placeholder.hide()  # deleteLater waits for the event loop (a screenshot never returns to it)
        self._placeholder.deleteLater()
        self.top = self.widget.addPlot(row=0, col=0, axisItems={"left": _spaced_axis(pg)("left")})
        self.top.setTitle("DTW alignment: left-foot signal of A (top) and B (bottom), lines join matched frames",
                          size="9pt")
        self.bottom = self.widget.addPlot(row=1, col=0, axisItems={"left": _spaced_axis(pg)("left")})
        self.bottom.setTitle("after warping: A and B on A's timeline", size="9pt")
        self.bottom.setLabel("bottom", "frame of A")
        self.bottom.setToolTip("both signals on A's frames after warping: where they overlap, DTW lined B up")
        for p in (self.top, self.bottom):
            for side in ("left", "bottom"):
                p.getAxis(side).enableAutoSIPrefix(False)  # heights in metres, not "x0.001"
            p.showGrid(x=True, y=True, alpha=0.15)
            p.setMouseEnabled(x=True, y=False)
            p.hideButtons()
        # not linked to the top plot: after warping everything is on A's frames, so the bottom
        # plot spans A's frames even where B is the longer clip
        # the top plot's heights are offset (A up, B down) for legibility: their values would mislead
        self.top.getAxis("left").setStyle(showValues=False)
        self.top.setLabel("left", "A / B")
        self.bottom.setLabel("left", "height (m)")
        pen_a = pg.mkPen((90, 170, 255), width=2)
        pen_b = pg.mkPen((255, 150, 60), width=2)
        # legends, in a corner, with a see-through background so that they hide no curve
        self.lines = self.top.plot([], [], pen=pg.mkPen((150, 150, 160, 90), width=1), connect="pairs",
                                   name="matched frames")
        self.curve_a = self.top.plot([], [], pen=pen_a, name="A")
        self.curve_b = self.top.plot([], [], pen=pen_b, name="B (own frames)")
        self.warp_a = self.bottom.plot([], [], pen=pen_a, name="A")
        self.warp_b = self.bottom.plot([], [], pen=pg.mkPen((255, 150, 60), width=2, style=QtCore.Qt.PenStyle.DashLine),
                                       name="B warped onto A")
        marker_pen = pg.mkPen((255, 255, 255), width=1)
        self.cursor_top = pg.InfiniteLine(0, angle=90, pen=marker_pen, movable=False)
        self.cursor_bottom = pg.InfiniteLine(0, angle=90, pen=marker_pen, movable=False)
        # markers do not count for the view range: moving them must not re-range (and re-layout) the plot
        self.top.addItem(self.cursor_top, ignoreBounds=True)
        self.bottom.addItem(self.cursor_bottom, ignoreBounds=True)
        self.dots = pg.ScatterPlotItem(size=9, pen=marker_pen, brush=pg.mkBrush(255, 255, 255))
        self.top.addItem(self.dots, ignoreBounds=True)
        self.message = pg.TextItem("", color=(200, 200, 210), anchor=(0.5, 0.5))
        self.top.addItem(self.message)
        self._alignment = None
        self._match = np.zeros(0, dtype=int)
        self._offset = 0.0
        self._sa: np.ndarray | None = None
        self._sb: np.ndarray | None = None
        self.widget.scene().sigMouseClicked.connect(self._on_click)
        for plot in (self.top, self.bottom):
            plot.vb.mouseDragEvent = self._drag_handler(plot.vb)
        self.setToolTip("click or drag with the left button to scrub to a frame; the right button zooms")
        self.set_alignment(None)

    def set_alignment(self, alignment: Any, message: str = "", feature: str | None = None, joint: str = "l_ankle",
                      shown: Any = None, fps: float = 30.0) -> None:
        """Draw an :class:`~motionviewer.core.dtw.Alignment` (``None`` clears the plot).

        Parameters
        ----------
        alignment : object with ``path (n, 2)``, ``signal_a (F1,)``, ``signal_b (F2,)``,
            ``signal_b_warped (F1,)`` and ``cost``, or None
        message : str
            Shown in an empty plot (e.g. why there is no alignment).
        feature, joint : str, optional
            The DTW feature and joint the signals are of (``Params.dtw_feature``, ``dtw_joint``),
            named in the title.
        shown : tuple of three ndarray, optional
            Curves to draw instead of the aligned signals (A, B, B warped), for a feature that is
            not readable itself (``Prepared.joint_heights`` for ``pose``).
        fps : float
            The clips' rate, for the time B's frames moved (said under the curves).
        """
        self._alignment = alignment
        if alignment is None:
            for c in (self.lines, self.curve_a, self.curve_b, self.warp_a, self.warp_b):
                c.setData([], [])
            self.dots.setData([], [])
            self.message.setText(message or "no alignment yet")
            self.message.setPos(0, 0)
            self._match = np.zeros(0, dtype=int)
            return
        self.message.setText("")
        if shown is not None:
            sa, sb, sbw = (np.asarray(x, dtype=float) for x in shown)
        else:
            sa, sb = _flat(alignment.signal_a), _flat(alignment.signal_b)
            sbw = _flat(alignment.signal_b_warped)
        span = float(max(np.ptp(sa), np.ptp(sb), 1e-6))
        off = 0.75 * span
        self._sa, self._sb, self._offset = sa, sb, off
        path = np.asarray(alignment.path, dtype=int).reshape(-1, 2)
        x, y = pair_lines(path, sa, sb, off)
        self.lines.setData(x, y)
        self.curve_a.setData(np.arange(len(sa)), sa + off)
        self.curve_b.setData(np.arange(len(sb)), sb - off)
        self.warp_a.setData(np.arange(len(sa)), sa)
        self.warp_b.setData(np.arange(len(sbw)), sbw)
        # frame of B matched to each frame of A: the first pair of the path for that frame (the
        # model's rule, so that the dot and viewport B agree)
        self._match = matched_index(path, len(sa))
        cost = getattr(alignment, "cost", None)
        # the legend is in the titles, in the curves' colours: the plots are too short for a
        # legend box that hides no curve
        self._titles: tuple[str, ...] = (f"DTW alignment on {signal_text(feature, joint)}{'' if cost is None else f'; cost {float(cost):.3g}'}",
                        LEGEND_TOP)
        from motionviewer.demos import path_summary

        moved = path_summary(path, len(sa), len(sb), fps)
        self._titles += (f"after warping, on A's frames: {LEGEND_BOTTOM}",
                         f"path of {moved['path_len']} steps; B moved up to {moved['max_shift']} frames "
                         f"({moved['max_shift_s']:.2f} s)")
        self._show_titles()
        self.top.setXRange(0, max(len(sa), len(sb)), padding=0.01)
        self.bottom.setXRange(0, len(sa), padding=0.01)
        for plot in (self.top, self.bottom):
            plot.enableAutoRange(axis="y")
            plot.vb.updateAutoRange()

    #: below this width (px) each title takes two lines, its legend on the second (beside the
    #: demo's paragraph the plot is about 500 px wide, and one line was cut at both ends)
    TWO_LINES_BELOW = 900

    def _show_titles(self):
        titles = getattr(self, "_titles", None)
        if not titles:
            return
        sep = "<br>" if self.width() < self.TWO_LINES_BELOW else ": "
        self.top.setTitle(sep.join(titles[:2]), size="9pt")
        self.bottom.setTitle(sep.join(titles[2:]), size="9pt")

    def resizeEvent(self, event: Any) -> None:  # noqa: N802 - Qt API
        super().resizeEvent(event)
        self._show_titles()

    def titles(self) -> list:
        """The two plots' titles as plain text (what they say, for checks and scripts)."""
        import html
        import re

        return [html.unescape(re.sub(r"<[^>]+>", "", p.titleLabel.text or "")) for p in (self.top, self.bottom)]

    def matched_frame(self, frame: int) -> int:
        """Frame of B matched to ``frame`` of A by the DTW path (``frame`` itself without one)."""
        if len(self._match) == 0:
            return int(frame)
        return int(self._match[min(max(int(frame), 0), len(self._match) - 1)])

    def set_frame(self, frame: int) -> None:
        """Move the current-frame markers."""
        self.cursor_top.setValue(frame)
        self.cursor_bottom.setValue(frame)
        if self._alignment is not None and len(self._match):
            i = min(max(int(frame), 0), len(self._sa) - 1)
            j = self.matched_frame(i)
            self.dots.setData([i, j], [self._sa[i] + self._offset, self._sb[j] - self._offset])

    def _drag_handler(self, vb):
        """A left-button drag scrubs (emits :attr:`frame_clicked` as it moves); other buttons keep
        pyqtgraph's own drag (the right button zooms)."""
        own = vb.mouseDragEvent

        def drag(ev, axis=None):
            if ev.button() != QtCore.Qt.MouseButton.LeftButton:
                return own(ev, axis) if axis is not None else own(ev)
            ev.accept()
            x = vb.mapSceneToView(ev.scenePos()).x()
            self.frame_clicked.emit(int(round(max(x, 0))))

        return drag

    def _on_click(self, event):
        for plot in (self.top, self.bottom):
            if plot.sceneBoundingRect().contains(event.scenePos()):
                x = plot.vb.mapSceneToView(event.scenePos()).x()
                self.frame_clicked.emit(int(round(max(x, 0))))
                return
