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


class ControlsPanel(QtWidgets.QWidget):
    """Mode, alpha, k, f, m, exchanged index, reading and options; a busy indicator; metrics.

    Signals
    -------
    params_changed(dict)
        Field name -> new value, for the fields the user changed (names of
        :class:`motionviewer.core.pipeline.Params`).
    """

    params_changed = QtCore.Signal(dict)

    def __init__(self, parent=None):
        super().__init__(parent)
        outer = QtWidgets.QVBoxLayout(self)
        box = QtWidgets.QGroupBox("Synthesis")
        form = QtWidgets.QFormLayout(box)
        self.mode = QtWidgets.QComboBox()
        self.mode.addItem("components blend", "blend")
        self.mode.addItem("basic-motion exchange", "exchange")
        self.mode.setToolTip("blend: X = W1((1-alpha) Kc1 + alpha Kc2) V1^T (eq. 5); "
                             "exchange: clip 2's core component for one basic motion (eq. 7)")
        self.alpha = FloatSlider(0.0, 1.0, 100, 2)
        self.alpha.setToolTip("blend: 0 is clip A's reconstruction, 1 clip B's components in A's timing; "
                              "exchange: how far the chosen basic motion moves (1 = swapped)")
        self.k = QtWidgets.QSpinBox()
        self.k.setRange(1, 100)
        self.k.setToolTip("number of components K (re-runs the decomposition)")
        self.f = FloatSlider(0.0, 1.0, 100, 2)
        self.f.setToolTip("sparsity: fraction of joints (or entries) each component may use")
        self.levels = QtWidgets.QSpinBox()
        self.levels.setRange(1, 10)
        self.levels.setToolTip("m: number of basic motions (levels of the residual chain)")
        self.level = QtWidgets.QSpinBox()
        self.level.setRange(1, 10)
        self.level.setToolTip("the basic motion taken from clip B in exchange mode (1 = first)")
        self.reading = QtWidgets.QComboBox()
        self.reading.addItem("consistent (B in A's basis)", "consistent")
        self.reading.addItem("literal (Kc2 = U2 S2)", "literal")
        self.thresholding = QtWidgets.QComboBox()
        self.thresholding.addItem("whole joints", "joint")
        self.thresholding.addItem("single entries", "entry")
        self.weights = QtWidgets.QComboBox()
        self.weights.addItem("signed", "signed")
        self.weights.addItem("non-negative (SPLOCS)", "nonneg")
        self.solver = QtWidgets.QComboBox()
        self.solver.addItem("exact where k <= 12", "auto")
        self.solver.addItem("exact (best subsets)", "exact")
        self.solver.addItem("IHT (the paper's)", "iht")
        self.solver.setToolTip("component update: the exact best-subset step is more accurate; IHT is the paper's method")
        form.addRow("mode", self.mode)
        form.addRow("alpha", self.alpha)
        form.addRow("k (components)", self.k)
        form.addRow("f (sparsity)", self.f)
        form.addRow("m (basic motions)", self.levels)
        form.addRow("exchanged motion", self.level)
        form.addRow("reading", self.reading)
        form.addRow("thresholding", self.thresholding)
        form.addRow("weights", self.weights)
        form.addRow("solver", self.solver)
        outer.addWidget(box)

        self.busy = QtWidgets.QProgressBar()
        self.busy.setRange(0, 0)  # indeterminate
        self.busy.setTextVisible(False)
        self.busy.setMaximumHeight(8)
        self.busy.setVisible(False)
        self.status = QtWidgets.QLabel("")
        self.status.setWordWrap(True)
        outer.addWidget(self.busy)
        outer.addWidget(self.status)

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
        outer.addWidget(mbox)
        outer.addStretch(1)

        self.mode.currentIndexChanged.connect(lambda _: self._emit(mode=self.mode.currentData()))
        self.alpha.value_changed.connect(lambda v: self._emit(alpha=round(v, 6)))
        self.k.valueChanged.connect(lambda v: self._emit(k=int(v)))
        self.f.value_changed.connect(lambda v: self._emit(f=round(v, 6)))
        self.levels.valueChanged.connect(self._on_levels)
        self.level.valueChanged.connect(lambda v: self._emit(level=int(v) - 1))
        self.reading.currentIndexChanged.connect(lambda _: self._emit(reading=self.reading.currentData()))
        self.thresholding.currentIndexChanged.connect(lambda _: self._emit(thresholding=self.thresholding.currentData()))
        self.weights.currentIndexChanged.connect(lambda _: self._emit(weights=self.weights.currentData()))
        self.solver.currentIndexChanged.connect(lambda _: self._emit(solver=self.solver.currentData()))
        self._update_enabled()

    # -- values ------------------------------------------------------------------------------
    def set_params(self, params) -> None:
        """Show ``params`` (a :class:`~motionviewer.core.pipeline.Params`) without emitting anything."""
        widgets = [self.mode, self.k, self.levels, self.level, self.reading, self.thresholding, self.weights,
                   self.solver]
        blocked = [w.blockSignals(True) for w in widgets]
        try:
            self._set_combo(self.mode, params.mode)
            self.alpha.set_value(params.alpha)
            self.k.setValue(int(params.k))
            self.f.set_value(params.f)
            self.levels.setValue(int(params.levels))
            self.level.setMaximum(max(1, int(params.levels)))
            self.level.setValue(int(params.level) + 1)
            self._set_combo(self.reading, params.reading)
            self._set_combo(self.thresholding, params.thresholding)
            self._set_combo(self.weights, params.weights)
            self._set_combo(self.solver, params.solver)
        finally:
            for w, b in zip(widgets, blocked):
                w.blockSignals(b)
        self._update_enabled()

    @staticmethod
    def _set_combo(combo, data):
        i = combo.findData(data)
        if i >= 0:
            combo.setCurrentIndex(i)

    def _on_levels(self, v):
        self.level.setMaximum(max(1, int(v)))
        self._emit(levels=int(v))

    def _emit(self, **changes):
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
