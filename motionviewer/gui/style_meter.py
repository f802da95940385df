"""The style meter: each gait feature of A, B and the result, and the share of the A->B gap the
result covers, live as alpha or the exchanged basic motion changes (issue 12, item 2).

The numbers are the result's ``metrics["style"]`` (:func:`motionviewer.core.style.style_block`:
heading-free features from joint positions, B measured in A's timing). A bar shows the share of
the gap: empty at A's value, full at B's; a feature where A and B hardly differ (less than
:data:`motionviewer.core.style.MIN_GAP`) has no share, and says so. Below, the energy share of
each basic motion of A shows why exchanging a deep level changes little: it carries little.
"""

from __future__ import annotations

from typing import Sequence

from qtpy import QtCore, QtWidgets

from motionviewer.core.style import FEATURES

__all__ = ["StyleMeter", "feature_text", "share_text"]

#: the bars' range, in percent of the A->B gap: empty at A, full at B (the text gives the true share
#: when the result overshoots B or moves the other way)
BAR_MIN, BAR_MAX = 0, 100

#: feature name -> how the meter says it
LABELS = {"trunk_lean": "trunk lean", "head_pitch": "head pitch", "knee_range_l": "left knee range",
          "knee_range_r": "right knee range", "knee_asymmetry": "knee L - R", "arm_swing": "arm swing",
          "step_width": "step width", "pelvis_bob": "pelvis bob", "elbow_flexion": "elbow flexion"}


def feature_text(value: float | None, unit: str) -> str:
    """A feature's value as short text: degrees to 0.1, metres as millimetres."""
    if value is None:
        return "-"
    return f"{float(value) * 1000:.0f} mm" if unit == "m" else f"{float(value):.1f}°"


def share_text(share: float | None) -> str:
    """The share of the gap as text (``-`` where A and B hardly differ)."""
    return "A ≈ B" if share is None else f"{100 * float(share):.0f}%"


class StyleMeter(QtWidgets.QWidget):
    """A grid: feature | A | B | result | share of the gap (a bar); then the basic motions' energy."""

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        lay = QtWidgets.QVBoxLayout(self)
        grid = QtWidgets.QGridLayout()
        grid.setHorizontalSpacing(8)
        for col, head in enumerate(("feature", "A", "B", "result", "A -> B")):
            w = QtWidgets.QLabel(f"<b>{head}</b>")
            w.setToolTip("the share of the A -> B gap the result covers" if col == 4 else "")
            grid.addWidget(w, 0, col)
        self.rows = {}
        for i, (key, info) in enumerate(FEATURES.items(), start=1):
            name = QtWidgets.QLabel(LABELS.get(key, key))
            name.setToolTip(f"{info.help} ({info.unit}); a share needs A and B to differ by at least "
                            f"{feature_text(info.min_gap, info.unit)}")
            cells = [QtWidgets.QLabel("-") for _ in range(3)]
            bar = QtWidgets.QProgressBar()
            bar.setRange(BAR_MIN, BAR_MAX)
            bar.setTextVisible(True)
            bar.setMaximumHeight(16)
            bar.setMinimumWidth(50)  # the dock shares the right column: it must fit 1280 pixels
            bar.setSizePolicy(QtWidgets.QSizePolicy.Policy.Ignored, QtWidgets.QSizePolicy.Policy.Fixed)
            bar.setToolTip("0% is A's value, 100% B's: how far the result has moved toward B")
            grid.addWidget(name, i, 0)
            for col, c in enumerate(cells, start=1):
                c.setAlignment(QtCore.Qt.AlignmentFlag.AlignRight | QtCore.Qt.AlignmentFlag.AlignVCenter)
                grid.addWidget(c, i, col)
            grid.addWidget(bar, i, 4)
            self.rows[key] = (cells, bar)
        grid.setColumnStretch(4, 1)
        lay.addLayout(grid)
        self.energy = QtWidgets.QLabel("")
        self.energy.setWordWrap(True)
        self.energy.setSizePolicy(QtWidgets.QSizePolicy.Policy.Ignored, QtWidgets.QSizePolicy.Policy.Preferred)
        self.energy.setToolTip("share of A's movement each basic motion carries: exchanging a level that "
                               "carries little changes little")
        lay.addWidget(self.energy)
        lay.addStretch(1)
        self.set_style(None)

    def set_style(self, style: dict | None, energy_share: Sequence[float] | None = None) -> None:
        """Show a result's ``metrics["style"]`` (None clears) and its basic motions' energy shares."""
        for key, (cells, bar) in self.rows.items():
            unit = FEATURES[key].unit
            values = [None, None, None] if not style else [style[s].get(key) for s in ("a", "b", "result")]
            for c, v in zip(cells, values):
                c.setText(feature_text(v, unit))
            share = None if not style else style["gap_share"].get(key)
            bar.setEnabled(share is not None)
            bar.setValue(BAR_MIN if share is None else int(round(min(max(100 * share, BAR_MIN), BAR_MAX))))
            bar.setFormat(share_text(share) if style else "-")
        if energy_share:
            parts = [f"{i}: {100 * float(e):.1f}%" for i, e in enumerate(energy_share, start=1)]
            self.energy.setText("energy of each basic motion of A (1 = the first): " + ", ".join(parts))
        else:
            self.energy.setText("")
