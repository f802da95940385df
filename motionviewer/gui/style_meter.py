"""The style meter: each gait feature of A, B and the result on one axis, and the share of the A->B
gap the result covers, live as alpha or the exchanged basic motion changes (issues 12 and 23).

The numbers are the result's ``metrics["style"]`` (:func:`motionviewer.core.style.style_block`:
heading-free features from joint positions, B measured in A's timing), in the units of Help >
Metrics (degrees, and millimetres for lengths). Each feature is one row: its three values, then an
axis with three marks, A's, B's and the result's, over the A-B range shaded, and the share of the
gap as text. The axis is what the meter is for where A and B hardly differ (less than
:data:`motionviewer.core.style.MIN_GAP`): there a share would be noise and the text says
``A ≈ B``, but the result can still leave both (a knee range 60° in A and B, 55° in the result),
and the mark is then drawn outside the shaded range, in red, with how far it lies outside.

Why one painted widget and not a grid of labels and progress bars: measured under load (issue
23), the 72 ``QLabel.setText``/``QProgressBar.setValue`` calls of an alpha change cost about
half of its time to screen, as each schedules its own repaint and layout pass; here
:meth:`StyleMeter.set_style` stores the rows and asks for one repaint.

Below, the energy share of each basic motion of A shows why exchanging a deep level changes
little: it carries little.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from qtpy import QtCore, QtGui, QtWidgets

from motionviewer.core.style import FEATURES

__all__ = ["StyleMeter", "StyleRow", "feature_text", "value_text", "share_text", "LABELS", "MARK_COLORS"]

#: feature name -> how the meter says it
LABELS = {"trunk_lean": "trunk lean", "head_pitch": "head pitch", "knee_range_l": "L knee range",
          "knee_range_r": "R knee range", "knee_asymmetry": "knee L - R", "arm_swing": "arm swing",
          "step_width": "step width", "pelvis_bob": "pelvis bob", "elbow_flexion": "elbow flexion"}

#: the marks: A blue and B orange as their ghosts, the result as the synthesised skeleton; red
#: where the result lies outside the A-B range
MARK_COLORS = {"a": (120, 190, 255), "b": (255, 170, 90), "result": (255, 225, 120), "outside": (255, 70, 70)}


def feature_text(value: float | None, unit: str) -> str:
    """A feature's value as short text: degrees to 0.1, metres as millimetres."""
    if value is None:
        return "-"
    return f"{float(value) * 1000:.0f} mm" if unit == "m" else f"{float(value):.1f}°"


def value_text(value: float | None, unit: str) -> str:
    """:func:`feature_text` without the unit (the row's label names it)."""
    return feature_text(value, unit).removesuffix(" mm").removesuffix("°")


def share_text(share: float | None, outside: float = 0.0, unit: str = "deg") -> str:
    """The share of the gap as text; where A and B hardly differ ``A ≈ B``, or how far the result
    lies outside their range when it does (``outside`` in the feature's unit: ``7.3° out``)."""
    if share is not None:
        return f"{round(100 * float(share)) + 0:.0f}%"  # + 0: no "-0%"
    return f"{feature_text(outside, unit)} out" if outside > 0 else "A ≈ B"


@dataclass(frozen=True)
class StyleRow:
    """One feature as the meter draws it.

    Attributes
    ----------
    key, label, unit : str
    a, b, result : float or None
        The feature's values (the feature's own unit: degrees or metres).
    share : float or None
        Share of the A->B gap; None where A and B differ by less than the feature's ``min_gap``.
    outside : float
        How far the result lies outside [min(A, B), max(A, B)] (0 inside), in the feature's unit.
    """

    key: str
    label: str
    unit: str
    a: float | None = None
    b: float | None = None
    result: float | None = None
    share: float | None = None
    outside: float = 0.0

    @property
    def texts(self) -> tuple:
        """The cells' texts: A, B, the result (numbers in the unit the label names) and the share."""
        return (value_text(self.a, self.unit), value_text(self.b, self.unit), value_text(self.result, self.unit),
                share_text(self.share, self.outside if self.leaves_range() else 0.0, self.unit)
                if self.a is not None else "-")

    @property
    def title(self) -> str:
        """The row's label with its unit (degrees, or mm for lengths)."""
        return f"{self.label} {'mm' if self.unit == 'm' else '°'}"

    def leaves_range(self) -> bool:
        """The result lies clearly outside A-B (by more than a tenth of the feature's smallest gap)."""
        return self.outside > 0.1 * FEATURES[self.key].min_gap

    def axis(self) -> tuple:
        """The row's axis range (low, high), in the feature's unit: the three values with a margin,
        at least the feature's ``min_gap`` wide, so that the rows' marks read at one scale."""
        values = [v for v in (self.a, self.b, self.result) if v is not None]
        lo, hi = min(values), max(values)
        width = max(hi - lo, FEATURES[self.key].min_gap)
        mid = 0.5 * (lo + hi)
        return mid - 0.6 * width, mid + 0.6 * width


def _row(key: str, style: dict | None) -> StyleRow:
    info = FEATURES[key]
    label = LABELS.get(key, key)
    if not style:
        return StyleRow(key, label, info.unit)
    a, b, r = (style[s].get(key) for s in ("a", "b", "result"))
    if a is None or b is None or r is None:
        return StyleRow(key, label, info.unit, a, b, r)
    outside = max(min(a, b) - r, r - max(a, b), 0.0)
    return StyleRow(key, label, info.unit, float(a), float(b), float(r), style["gap_share"].get(key), float(outside))


class _Rows(QtWidgets.QWidget):
    """The painted table: feature | A | B | result | axis with three marks | share of the gap."""

    HEAD = ("feature", "A", "B", "result", "marks", "share")

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.rows: dict[str, StyleRow] = {k: _row(k, None) for k in FEATURES}
        self.setMouseTracking(True)
        self.setSizePolicy(QtWidgets.QSizePolicy.Policy.Ignored, QtWidgets.QSizePolicy.Policy.Fixed)
        self.setMinimumHeight(self._row_height() * (len(self.rows) + 1) + 4)

    def _row_height(self) -> int:
        return self.fontMetrics().height() + 1

    def _columns(self) -> list:
        """x of each column's left edge and the axis' width (the rest of the row)."""
        fm = self.fontMetrics()
        pad = 6
        widths = [max(fm.horizontalAdvance(t) for t in [self.HEAD[0]] + [r.title for r in self.rows.values()])]
        for i in range(3):
            widths.append(max([fm.horizontalAdvance(self.HEAD[i + 1]), fm.horizontalAdvance("-100.0")]
                              + [fm.horizontalAdvance(r.texts[i]) for r in self.rows.values()]))
        share_w = max([fm.horizontalAdvance(self.HEAD[5]), fm.horizontalAdvance("100%")]
                      + [fm.horizontalAdvance(r.texts[3]) for r in self.rows.values()])
        x, xs = 2, []
        for w in widths:
            xs.append(x)
            x += w + pad
        axis_w = max(40, self.width() - x - share_w - pad - 2)
        xs += [x, x + axis_w + pad]
        return xs + [axis_w, widths]

    def paintEvent(self, event: QtGui.QPaintEvent) -> None:  # noqa: N802 - Qt API
        p = QtGui.QPainter(self)
        p.setRenderHint(QtGui.QPainter.RenderHint.Antialiasing)
        xs = self._columns()
        axis_w, widths = xs[6], xs[7]
        h = self._row_height()
        pal = self.palette()
        text_pen = pal.color(QtGui.QPalette.ColorRole.WindowText)
        bold = QtGui.QFont(self.font())
        bold.setBold(True)
        p.setFont(bold)
        p.setPen(text_pen)
        right = int(QtCore.Qt.AlignmentFlag.AlignRight | QtCore.Qt.AlignmentFlag.AlignVCenter)
        for i, head in enumerate(self.HEAD):
            numbers = 1 <= i <= 3  # over right-aligned numbers
            p.drawText(QtCore.QRect(xs[i], 0, widths[i] if numbers else axis_w if i == 4 else self.width(), h),
                       right if numbers else int(QtCore.Qt.AlignmentFlag.AlignLeft | QtCore.Qt.AlignmentFlag.AlignVCenter),
                       head)
        p.setFont(self.font())
        for n, row in enumerate(self.rows.values(), start=1):
            y = n * h
            p.setPen(text_pen)
            p.drawText(QtCore.QRect(xs[0], y, widths[0], h), int(QtCore.Qt.AlignmentFlag.AlignLeft
                                                                 | QtCore.Qt.AlignmentFlag.AlignVCenter), row.title)
            texts = row.texts
            for i in range(3):
                p.drawText(QtCore.QRect(xs[i + 1], y, widths[i + 1], h), right, texts[i])
            if row.a is not None and row.b is not None and row.result is not None:
                self._paint_axis(p, row, xs[4], y, axis_w, h)
            if row.leaves_range():
                p.setPen(QtGui.QColor(*MARK_COLORS["outside"]))
            p.drawText(QtCore.QRect(xs[5], y, self.width() - xs[5], h),
                       int(QtCore.Qt.AlignmentFlag.AlignLeft | QtCore.Qt.AlignmentFlag.AlignVCenter), texts[3])
        p.end()

    def _paint_axis(self, p, row, x0, y, w, h):
        lo, hi = row.axis()
        to_x = lambda v: x0 + (v - lo) / (hi - lo) * w  # noqa: E731 - the row's scale
        mid = y + h / 2
        p.setPen(QtGui.QPen(QtGui.QColor(150, 150, 150), 1))
        p.drawLine(QtCore.QPointF(x0, mid), QtCore.QPointF(x0 + w, mid))
        left, right = sorted((to_x(row.a), to_x(row.b)))
        p.fillRect(QtCore.QRectF(left, mid - 3, max(right - left, 1.0), 6), QtGui.QColor(150, 150, 150, 110))
        for key in ("a", "b"):
            p.setPen(QtGui.QPen(QtGui.QColor(*MARK_COLORS[key]), 3))
            x = to_x(getattr(row, key))
            p.drawLine(QtCore.QPointF(x, mid - h * 0.35), QtCore.QPointF(x, mid + h * 0.35))
        colour = MARK_COLORS["outside" if row.leaves_range() else "result"]
        p.setPen(QtGui.QPen(QtGui.QColor(20, 20, 20), 1))
        p.setBrush(QtGui.QColor(*colour))
        p.drawEllipse(QtCore.QPointF(to_x(row.result), mid), h * 0.28, h * 0.28)

    def row_at(self, y: int) -> StyleRow | None:
        n = int(y // self._row_height()) - 1
        rows = list(self.rows.values())
        return rows[n] if 0 <= n < len(rows) else None

    def event(self, e: QtCore.QEvent) -> bool:  # noqa: D401 - Qt API
        if e.type() == QtCore.QEvent.Type.ToolTip:
            row = self.row_at(int(e.pos().y()))  # type: ignore[attr-defined]  # a QHelpEvent
            QtWidgets.QToolTip.showText(e.globalPos(), _tooltip(row) if row else "", self)  # type: ignore[attr-defined]
            return True
        return super().event(e)


def _tooltip(row: StyleRow) -> str:
    info = FEATURES[row.key]
    text = (f"{row.label}: {info.help} ({'mm' if info.unit == 'm' else 'degrees'}). The axis marks A (blue), B "
            f"(orange) and the result (a dot; red when it leaves the A-B range, shaded). A share of the gap needs A and "
            f"B to differ by at least {feature_text(info.min_gap, info.unit)}: 0% is A's value, 100% B's.")
    if row.a is not None:
        a, b, r, s = row.texts
        text += f"\nA {a}, B {b}, result {r}: {s}"
    return text


def _line(tip: str) -> QtWidgets.QLabel:
    """A wrapped line of text that takes the dock's width (not its own)."""
    label = QtWidgets.QLabel("")
    label.setWordWrap(True)
    label.setSizePolicy(QtWidgets.QSizePolicy.Policy.Ignored, QtWidgets.QSizePolicy.Policy.Preferred)
    label.setToolTip(tip)
    return label


class StyleMeter(QtWidgets.QWidget):
    """The painted rows of every gait feature (:class:`_Rows`), then the basic motions' energy."""

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(4, 4, 4, 4)
        self.distance = _line("mean distance of the result's joints from A's and from B's (B in A's timing), "
                              "as under Metrics")
        lay.addWidget(self.distance)
        self.table = _Rows()
        lay.addWidget(self.table)
        self.energy = _line("share of A's movement each basic motion carries: exchanging a level that carries "
                            "little changes little")
        lay.addWidget(self.energy)
        lay.addStretch(1)
        self.n_repaints_asked = 0
        self.set_style(None)

    @property
    def rows(self) -> dict:
        """Feature -> :class:`StyleRow` as drawn now."""
        return self.table.rows

    def texts(self) -> list:
        """Every text the meter shows (the rows' cells and the energy line), for checks and scripts."""
        out = [self.distance.text()] + [t for r in self.rows.values() for t in (r.title,) + r.texts]
        return out + [self.energy.text()]

    def set_style(self, style: dict | None, energy_share: Sequence[float] | None = None,
                  distances_mm: tuple | None = None, of: str = "A's basic motions") -> None:
        """Show a result's ``metrics["style"]`` (None clears), its basic motions' energy shares and
        its distances from A and B (mm, as under Metrics); one repaint of the table (see the
        module's docstring). ``of`` names whose basic motions the shares are (the style's own, in
        the difference synthesis)."""
        from motionviewer.gui.controls import format_metric

        line = ""
        if distances_mm is not None and None not in distances_mm:
            line = f"result: {format_metric(distances_mm[0], 'mm')} from A, {format_metric(distances_mm[1], 'mm')} from B"
        if line != self.distance.text():
            self.distance.setText(line)
        rows = {k: _row(k, style) for k in FEATURES}
        if rows != self.table.rows:
            self.table.rows = rows
            self.table.update()
            self.n_repaints_asked += 1
        text = ""
        if energy_share:
            parts = [f"{i}: {100 * float(e):.1f}%" for i, e in enumerate(energy_share, start=1)]
            text = f"energy of {of}: " + ", ".join(parts)
        if text != self.energy.text():
            self.energy.setText(text)
