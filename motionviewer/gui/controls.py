"""The controls panel: synthesis parameters and the live metrics.

The panel holds no maths and no model state beyond what its widgets show: it emits
``params_changed(dict)`` with the fields the user changed, and the window decides what to
recompute. Setting values from code (:meth:`ControlsPanel.set_params`) blocks the widgets'
signals, so a programmatic update never echoes back as a user change (the MNE viewer's habit).
"""

from __future__ import annotations

import logging

from qtpy import QtCore, QtWidgets

__all__ = ["FloatSlider", "ControlsPanel", "format_metric", "METRIC_LABELS"]

log = logging.getLogger(__name__)

#: metrics shown, in order, with their label and unit
METRIC_LABELS = [
    ("distance_to_a_mm", "distance to A", "mm"),
    ("distance_to_b_mm", "distance to B", "mm"),
    ("floor_penetration_mm", "feet below floor", "mm"),
    ("rmse_mm", "A's reconstruction RMSE", "mm"),
    ("svd_bound_mm", "SVD bound", "mm"),
    ("ratio_to_svd_bound", "RMSE / SVD bound", "x"),
    ("nnz_fraction", "non-zero fraction", ""),
    ("bone_error_before_mm", "bone error before", "mm"),
    ("bone_error_after_mm", "bone error after", "mm"),
    ("foot_skate_mm", "foot skating", "mm"),
    ("dtw_cost", "DTW cost", ""),
    ("n_iter", "iterations", ""),
]


def format_metric(value, unit="") -> str:
    """A metric as short text: 3 significant digits, the unit appended (``"x"`` for ratios)."""
    if value is None:
        return "-"
    if isinstance(value, (bool,)) or not isinstance(value, (int, float)) and not hasattr(value, "__float__"):
        return str(value)
    v = float(value)
    if v != v:  # NaN
        return "n/a"
    if float(v).is_integer() and abs(v) < 1e6 and unit == "":
        return f"{int(v)}"
    text = f"{v:.3g}"
    if unit == "x":
        return f"{text}x"
    return f"{text} {unit}".strip()


class FloatSlider(QtWidgets.QWidget):
    """A horizontal ``QSlider`` mapped onto a float range, with the value shown beside it.

    The one helper for every float slider: integer positions ``0..steps`` map linearly onto
    ``[low, high]``, so a value survives a round trip within ``(high - low) / steps``.

    Parameters
    ----------
    low, high : float
    steps : int
        Slider positions (100 gives 0.01 steps on [0, 1]).
    decimals : int
        Digits shown in the label.

    Signals
    -------
    value_changed(float)
        Emitted as the user drags (and on keyboard/page steps).
    """

    value_changed = QtCore.Signal(float)

    def __init__(self, low=0.0, high=1.0, steps=100, decimals=2, parent=None):
        super().__init__(parent)
        self.low, self.high, self.steps, self.decimals = float(low), float(high), int(steps), int(decimals)
        self.slider = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.slider.setRange(0, self.steps)
        self.slider.setSingleStep(1)
        self.slider.setPageStep(max(1, self.steps // 10))
        self.label = QtWidgets.QLabel()
        self.label.setMinimumWidth(40)
        self.label.setAlignment(QtCore.Qt.AlignmentFlag.AlignRight | QtCore.Qt.AlignmentFlag.AlignVCenter)
        lay = QtWidgets.QHBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(self.slider, 1)
        lay.addWidget(self.label)
        self.slider.valueChanged.connect(self._on_slider)
        self._update_label()

    def to_int(self, value: float) -> int:
        t = (float(value) - self.low) / (self.high - self.low)
        return int(round(min(max(t, 0.0), 1.0) * self.steps))

    def to_float(self, position: int) -> float:
        return self.low + (self.high - self.low) * int(position) / self.steps

    def value(self) -> float:
        return self.to_float(self.slider.value())

    def set_value(self, value: float) -> None:
        """Set without emitting :attr:`value_changed`."""
        blocked = self.slider.blockSignals(True)
        try:
            self.slider.setValue(self.to_int(value))
        finally:
            self.slider.blockSignals(blocked)
        self._update_label()

    def _update_label(self):
        self.label.setText(f"{self.value():.{self.decimals}f}")

    def _on_slider(self, position):
        self._update_label()
        self.value_changed.emit(self.to_float(position))


def _widget(spec):
    """The panel widget of one row of the parameter table (its range and tooltip from the row)."""
    if spec.widget == "slider":
        w = FloatSlider(spec.low, spec.high, 100, 2)
    elif spec.widget == "spin":
        w = QtWidgets.QSpinBox()
        w.setRange(int(spec.low), int(spec.high))
    elif spec.widget == "combo":
        w = QtWidgets.QComboBox()
        for choice, label in zip(spec.choices, spec.labels or spec.choices):
            w.addItem(label, choice)
    elif spec.widget == "check":
        w = QtWidgets.QCheckBox()
    else:  # pragma: no cover - a table row with an unknown widget kind
        raise ValueError(f"no panel widget of kind {spec.widget!r} ({spec.name})")
    w.setToolTip(spec.help)
    return w


class ControlsPanel(QtWidgets.QWidget):
    """Every parameter with a panel widget in :data:`motionviewer.params.TABLE`, a busy indicator
    and the metrics.

    The widgets, their ranges, labels and tooltips are made from the table; each is an attribute
    named after its parameter (``panel.alpha``, ``panel.k``, ``panel.synthesis`` ...).

    Signals
    -------
    params_changed(dict)
        Field name -> new value, for the field the user changed (names of
        :class:`motionviewer.params.Params`; ``level`` counted from 1 as everywhere).
    """

    params_changed = QtCore.Signal(dict)

    def __init__(self, parent=None):
        super().__init__(parent)
        outer = QtWidgets.QVBoxLayout(self)
        outer.addWidget(self._build_parameters())
        self.busy = QtWidgets.QProgressBar()
        self.busy.setRange(0, 0)  # indeterminate
        self.busy.setTextVisible(False)
        self.busy.setMaximumHeight(8)
        self.busy.setVisible(False)
        self.status = QtWidgets.QLabel("")
        self.status.setWordWrap(True)
        outer.addWidget(self.busy)
        outer.addWidget(self.status)
        outer.addWidget(self._build_metrics())
        outer.addStretch(1)
        self._update_enabled()

    def _build_parameters(self):
        from motionviewer.params import TABLE

        box = QtWidgets.QGroupBox("Synthesis")
        form = QtWidgets.QFormLayout(box)
        self.widgets = {}
        for spec in TABLE:
            if spec.widget is None:
                continue
            w = _widget(spec)
            self.widgets[spec.name] = w
            setattr(self, spec.name, w)
            form.addRow(spec.label, w)
            self._connect(spec, w)
        return box

    def _connect(self, spec, w):
        name = spec.name
        if spec.widget == "slider":
            w.value_changed.connect(lambda v: self._emit(**{name: round(v, 6)}))
        elif spec.widget == "spin":
            w.valueChanged.connect(lambda v: self._emit(**{name: int(v)}))
        elif spec.widget == "combo":
            w.currentIndexChanged.connect(lambda _: self._emit(**{name: w.currentData()}))
        else:
            w.toggled.connect(lambda on: self._emit(**{name: bool(on)}))

    def _build_metrics(self):
        mbox = QtWidgets.QGroupBox("Metrics")
        mform = QtWidgets.QFormLayout(mbox)
        self.metric_labels = {}
        for key, label, _ in METRIC_LABELS:
            w = QtWidgets.QLabel("-")
            w.setTextInteractionFlags(QtCore.Qt.TextInteractionFlag.TextSelectableByMouse)
            self.metric_labels[key] = w
            mform.addRow(label, w)
        self.timing = QtWidgets.QLabel("-")
        mform.addRow("synthesis time", self.timing)
        return mbox

    # -- values ------------------------------------------------------------------------------
    def set_params(self, params) -> None:
        """Show ``params`` (a :class:`~motionviewer.params.Params`) without emitting anything."""
        blocked = [w.blockSignals(True) for w in self.widgets.values()]
        try:
            self.level.setMaximum(max(1, int(params.levels)))
            for name, w in self.widgets.items():
                value = getattr(params, name)
                if isinstance(w, FloatSlider):
                    w.set_value(value)
                elif isinstance(w, QtWidgets.QSpinBox):
                    w.setValue(int(value))
                elif isinstance(w, QtWidgets.QComboBox):
                    i = w.findData(value)
                    if i >= 0:
                        w.setCurrentIndex(i)
                else:
                    w.setChecked(bool(value))
        finally:
            for w, b in zip(self.widgets.values(), blocked):
                w.blockSignals(b)
        self._update_enabled()

    def _emit(self, **changes):
        if "levels" in changes:
            # the exchanged motion can only be one of the basic motions there are
            blocked = self.level.blockSignals(True)
            self.level.setMaximum(max(1, int(changes["levels"])))
            self.level.blockSignals(blocked)
        self._update_enabled()
        self.params_changed.emit(changes)

    def _update_enabled(self):
        # alpha acts in both modes (in exchange mode: how far the chosen basic motion moves)
        self.level.setEnabled(self.mode.currentData() == "exchange")

    # -- feedback ----------------------------------------------------------------------------
    def set_busy(self, busy: bool, text: str = "") -> None:
        """Show or hide the busy indicator (a decomposition running in the worker)."""
        self.busy.setVisible(bool(busy))
        self.status.setText(text)

    def set_metrics(self, metrics: dict, timings_ms: dict | None = None) -> None:
        """Show the metrics of a result (missing keys show ``-``)."""
        for key, _, unit in METRIC_LABELS:
            self.metric_labels[key].setText(format_metric(metrics.get(key) if metrics else None, unit))
        if timings_ms:
            total = sum(float(v) for v in timings_ms.values() if isinstance(v, (int, float)))
            self.timing.setText(f"{total:.1f} ms")
            self.timing.setToolTip("\n".join(f"{k}: {float(v):.2f} ms" for k, v in timings_ms.items()
                                             if isinstance(v, (int, float))))
        else:
            self.timing.setText("-")
