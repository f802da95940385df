"""The controls panel: synthesis parameters and the live metrics.

The panel holds no maths and no model state beyond what its widgets show: it emits
``params_changed(dict)`` with the fields the user changed, and the window decides what to
recompute. Setting values from code (:meth:`ControlsPanel.set_params`) blocks the widgets'
signals, so a programmatic update never echoes back as a user change (the MNE viewer's habit).
"""

from __future__ import annotations

import itertools
import logging
import time
from typing import Any

from qtpy import QtCore, QtWidgets

__all__ = ["FloatSlider", "ControlsPanel", "TOOLTIPS", "Gestures", "StepSpinBox", "StepDoubleSpinBox", "PAUSE_S", "ESSENTIAL", "format_metric", "METRIC_LABELS", "METRIC_HELP", "metric_tooltip",
           "metrics_help_html", "in_scroll_area"]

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
    ("restore_mean_mm", "restoration moved", "mm"),
    ("foot_skate_mm", "foot skating", "mm"),
    ("foot_skate_before_mm", "skating before", "mm"),
    ("dtw_cost", "DTW cost", ""),
    ("n_iter", "iterations", ""),
]


#: what each metric is, its unit, and what a good value is (tooltips and Help > Metrics)
METRIC_HELP = {
    "distance_to_a_mm": ("Mean distance of the result's joints from clip A's, frame by frame (the root's ground "
                         "position removed).", "mm", "0 at alpha = 0 (the result is A); it grows with alpha."),
    "distance_to_b_mm": ("Mean distance of the result's joints from clip B's, B in A's timing.", "mm",
                         "Falls as alpha goes to 1; what is left at 1 is timing and body B does not give."),
    "floor_penetration_mm": ("How deep the lowest foot goes below clip A's floor.", "mm",
                             "0; a few mm do not show, centimetres look like wading."),
    "rmse_mm": ("Clip A's reconstruction error by its basic motions (root-mean-square over every "
                "coordinate). It measures the decomposition and does not change with alpha.", "mm",
                "Close to the SVD bound; it rises as f falls (sparser components)."),
    "svd_bound_mm": ("The error of the best possible k x m components (A's truncated SVD): no decomposition "
                     "of that size does better.", "mm", "A floor for the RMSE, not a target."),
    "ratio_to_svd_bound": ("RMSE over the SVD bound: what sparsity costs.", "x",
                           "1x at f = 1; 2-6x is usual at the paper's f = 0.1."),
    "nnz_fraction": ("Fraction of A's component entries that are not zero.", "",
                     "About f (the sparsity asked for)."),
    "bone_error_before_mm": ("Mean bone-length error of the result before bone lengths are restored, against "
                             "A's lengths.", "mm", "Small: the blend kept a body. Large: restoration has to act."),
    "bone_error_after_mm": ("The same after restoration.", "mm", "0 (rounding only)."),
    "restore_mean_mm": ("How far restoring the bone lengths moved the joints: the mean, and the most (it adds up "
                        "along a limb, from the hips out).", "mm", "Small; 0 when the synthesis keeps the bones."),
    "foot_skate_mm": ("How far a foot slides per frame while it should stand on the ground; in brackets the "
                      "same for clip A itself.", "mm per frame", "Close to clip A's own; 0 is a locked foot."),
    "foot_skate_before_mm": ("Foot skating of the result before post-processing (bone lengths restored, feet "
                             "kept out of the floor or locked).", "mm per frame", "What post-processing started from."),
    "dtw_cost": ("The distance between the two aligned signals that dynamic time warping leaves.",
                 "units of the signal", "Lower: the walks are alike once in step; it says nothing of style."),
    "n_iter": ("Iterations the decomposition of A's first basic motion took.", "",
               "Below the iteration cap (it stopped because it converged)."),
    "solver": ("The component update that actually ran: the exact best-subset step (solver auto at k <= 12) "
               "or the paper's IHT.", "", "exact where it can run: lower error at the same sparsity."),
    "timing": ("Time to compute the result for the last change (hover for each stage).", "ms",
               "An alpha change takes a few milliseconds; k, f or m re-run the decomposition."),
}


def metric_tooltip(key: str) -> str:
    """One metric's tooltip: what it is, its unit and what a good value is."""
    what, unit, good = METRIC_HELP[key]
    return f"{what}\nUnit: {unit or 'none'}. Good: {good}"


def metrics_help_html() -> str:
    """Help > Metrics: every metric, its unit and what a good value is, as an HTML table."""
    import html

    names = dict((k, label) for k, label, _ in METRIC_LABELS)
    names.update(solver="solver", timing="synthesis time")
    rows = "".join(f"<tr><td><b>{html.escape(names[k])}</b></td><td>{html.escape(w)}</td>"
                   f"<td>{html.escape(u or '-')}</td><td>{html.escape(g)}</td></tr>"
                   for k, (w, u, g) in METRIC_HELP.items())
    from motionviewer.core.style import FEATURES
    from motionviewer.gui.style_meter import LABELS, feature_text

    gait = "".join(f"<tr><td><b>{html.escape(LABELS.get(k, k))}</b></td><td>{html.escape(f.help)}</td>"
                   f"<td>{'mm' if f.unit == 'm' else 'degrees'}</td><td>{feature_text(f.min_gap, f.unit)}</td></tr>"
                   for k, f in FEATURES.items())
    return ("<p>The numbers under <i>Metrics</i>, for the result on screen.</p>"
            "<table cellpadding='4'><tr><th align='left'>metric</th><th align='left'>what it is</th>"
            f"<th align='left'>unit</th><th align='left'>a good value</th></tr>{rows}</table>"
            "<p>The gait features of the <i>Style</i> meter (A, B and the result, and the share of the A-to-B gap "
            "the result covers where A and B differ by at least the smallest gap):</p>"
            "<table cellpadding='4'><tr><th align='left'>feature</th><th align='left'>what it is</th>"
            f"<th align='left'>unit</th><th align='left'>smallest gap</th></tr>{gait}</table>")


#: seconds without a step after which a spin box's or slider key's next step is a new edit (undo)
PAUSE_S = 0.5
_edit_ids = itertools.count(1)


class Gestures:
    """Ids of the user's edits, for undo (:meth:`motionviewer.viewer.ViewerModel.update`'s ``edit``).

    A drag of a slider is one edit (:meth:`start` on press); a run of steps (spin-box arrows, a
    slider's arrow keys) is one edit while each follows the last within :data:`PAUSE_S`
    (:meth:`step`); a typed value is always an edit of its own (no id).
    """

    def __init__(self) -> None:
        self._id: int | None = None
        self._at = float("-inf")

    @property
    def current(self) -> int | None:
        """The id of the edit going on (the last one started or stepped)."""
        return self._id

    def start(self) -> int:
        self._id, self._at = next(_edit_ids), time.monotonic()
        return self._id

    def step(self) -> int:
        now = time.monotonic()
        if self._id is None or now - self._at > PAUSE_S:
            self._id = next(_edit_ids)
        self._at = now
        return self._id


class _Steps:
    """Tells a step (arrows, wheel, keys) from a typed value: :attr:`edit` is the step's gesture
    id while the box's ``valueChanged`` is emitted, None for a typed value (mixed into spin boxes)."""

    edit: int | None = None
    _gestures: Gestures | None = None

    def stepBy(self, steps: int) -> None:  # noqa: N802 - Qt API
        if self._gestures is None:
            self._gestures = Gestures()
        self.edit = self._gestures.step()
        try:
            super().stepBy(steps)  # type: ignore[misc]  # the spin box's, after this mixin
        finally:
            self.edit = None


class StepSpinBox(_Steps, QtWidgets.QSpinBox):
    """A ``QSpinBox`` whose steps are gestures for undo (:class:`_Steps`)."""


class StepDoubleSpinBox(_Steps, QtWidgets.QDoubleSpinBox):
    """A ``QDoubleSpinBox`` whose steps are gestures for undo (:class:`_Steps`)."""


def format_metric(value: Any, unit: str = "") -> str:
    """A metric as short text, rounded to what it means: millimetres to 0.01 mm (so rounding noise
    reads ``0 mm``, not ``6.39e-14 mm``), ratios to 3 digits with an ``x``, counts as integers."""
    if value is None:
        return "-"
    if isinstance(value, (bool,)) or not isinstance(value, (int, float)) and not hasattr(value, "__float__"):
        return str(value)
    v = float(value)
    if v != v:  # NaN
        return "n/a"
    if unit == "mm":
        if abs(v) < 0.005:
            return "0 mm"
        return f"{v:.2f} mm" if abs(v) < 10 else f"{v:.1f} mm" if abs(v) < 100 else f"{v:.0f} mm"
    if unit == "x":
        return f"{v:.3g}x"
    if float(v).is_integer() and abs(v) < 1e6:
        return f"{int(v)}"
    if abs(v) < 1e-9:
        return "0"
    return f"{v:.3g} {unit}".strip()


class FloatSlider(QtWidgets.QWidget):
    """A horizontal ``QSlider`` mapped onto a float range, with a spin box beside it to type an
    exact value.

    The one helper for every float slider: integer positions ``0..steps`` map linearly onto
    ``[low, high]``; a typed value is kept exactly (the slider shows the nearest position).

    Parameters
    ----------
    low, high : float
    steps : int
        Slider positions (100 gives 0.01 steps on [0, 1]).
    decimals : int
        Digits of the spin box (one more than the slider's step, so 0.125 can be typed).

    Signals
    -------
    value_changed(float)
        Emitted as the user drags (and on keyboard/page steps) or types a value; :attr:`edit` is
        then the gesture's id for undo (one per drag, per run of steps; None for a typed value).
    """

    value_changed = QtCore.Signal(float)

    def __init__(self, low: float = 0.0, high: float = 1.0, steps: int = 100, decimals: int = 2,
                 parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        self.low, self.high, self.steps, self.decimals = float(low), float(high), int(steps), int(decimals)
        self.slider = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.slider.setRange(0, self.steps)
        self.slider.setSingleStep(1)
        self.slider.setPageStep(max(1, self.steps // 10))
        self.spin = StepDoubleSpinBox()
        self.edit: int | None = None
        self._gestures = Gestures()
        self.spin.setRange(self.low, self.high)
        self.spin.setDecimals(self.decimals + 1)
        self.spin.setSingleStep((self.high - self.low) / self.steps)
        self.spin.setKeyboardTracking(False)  # a typed value counts when it is complete (Enter, focus out)
        self.spin.setMinimumWidth(60)
        self.slider.setMinimumWidth(60)
        lay = QtWidgets.QHBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        lay.addWidget(self.slider, 1)
        lay.addWidget(self.spin)
        self._value = self.to_float(self.slider.value())
        self.slider.sliderPressed.connect(self._gestures.start)  # a drag: one edit until released
        self.slider.valueChanged.connect(self._on_slider)
        self.spin.valueChanged.connect(self._on_spin)
        self._show_spin()

    def setToolTip(self, text: str) -> None:  # noqa: N802 - Qt API
        super().setToolTip(text)
        self.slider.setToolTip(text)
        self.spin.setToolTip(text + " (type an exact value)")

    def to_int(self, value: float) -> int:
        t = (float(value) - self.low) / (self.high - self.low)
        return int(round(min(max(t, 0.0), 1.0) * self.steps))

    def to_float(self, position: int) -> float:
        return self.low + (self.high - self.low) * int(position) / self.steps

    def value(self) -> float:
        return self._value

    def set_value(self, value: float) -> None:
        """Set without emitting :attr:`value_changed`."""
        self._value = min(max(float(value), self.low), self.high)
        blocked = self.slider.blockSignals(True)
        try:
            self.slider.setValue(self.to_int(self._value))
        finally:
            self.slider.blockSignals(blocked)
        self._show_spin()

    def _show_spin(self):
        blocked = self.spin.blockSignals(True)
        self.spin.setValue(self._value)
        self.spin.blockSignals(blocked)

    def _on_slider(self, position):
        self._value = self.to_float(position)
        self._show_spin()
        # dragging: the press's gesture; keys, page clicks, the wheel: a run of steps
        self._send(self._gestures.current if self.slider.isSliderDown() else self._gestures.step())

    def _on_spin(self, value):
        self._value = float(value)
        blocked = self.slider.blockSignals(True)
        self.slider.setValue(self.to_int(self._value))
        self.slider.blockSignals(blocked)
        self._send(self.spin.edit)

    def _send(self, edit):
        self.edit = edit
        try:
            self.value_changed.emit(self._value)
        finally:
            self.edit = None


#: the panel's tooltips of the controls a student moves first, in words rather than the method's
#: symbols (the table's help is the command line's, and says "fraction of C non-zero")
TOOLTIPS = {
    "k": "k, components: how many sparse components each basic motion of the style uses. A component is a "
         "group of joints that move together (a knee bending with its hip, an arm swinging); more components "
         "let a basic motion carry more separate movements, fewer keep only the largest. "
         "Changing k re-runs the decomposition.",
    "f": "f, sparsity: the fraction of the joints each component may touch. Small f (0.1): each component moves "
         "only a few joints, so it reads as one body part; f = 1: every component may move the whole body "
         "(closer to the clip, harder to read). Changing f re-runs the decomposition.",
    "levels": "m, basic motions: how many basic motions the A-to-B style difference is split into. The first "
              "takes the largest part of the difference; each next one is a decomposition of what the previous "
              "ones left over, so deeper levels are finer details. Changing m re-runs the decomposition.",
    "level": "the basic motion the exchange carries: 1 is the first (largest) part of the style, higher numbers "
             "finer parts (counted from 1, up to m)",
}


def _widget(spec):
    """The panel widget of one row of the parameter table (its range and tooltip from the row)."""
    w: QtWidgets.QWidget
    if spec.widget == "slider":
        w = FloatSlider(spec.low, spec.high, 100, 2)
    elif spec.widget == "spin":
        w = spin = StepSpinBox()
        spin.setRange(int(spec.low), int(spec.high))
    elif spec.widget == "combo":
        w = combo = QtWidgets.QComboBox()
        # the panel must fit the right column at 1280 pixels: combos shrink to 12 characters (the
        # full text is in the list and the tooltip) rather than widen the dock
        combo.setSizeAdjustPolicy(QtWidgets.QComboBox.SizeAdjustPolicy.AdjustToMinimumContentsLengthWithIcon)
        combo.setMinimumContentsLength(12)
        for choice, label in zip(spec.choices, spec.labels or spec.choices):
            combo.addItem(label, choice)
    elif spec.widget == "check":
        w = QtWidgets.QCheckBox()
    else:  # pragma: no cover - a table row with an unknown widget kind
        raise ValueError(f"no panel widget of kind {spec.widget!r} ({spec.name})")
    w.setToolTip(TOOLTIPS.get(spec.name, spec.help))
    return w


#: the parameters always in view (the others fold into *Advanced*)
ESSENTIAL = ("mode", "alpha", "k", "f", "levels", "level")


def _compact_form() -> QtWidgets.QFormLayout:
    form = QtWidgets.QFormLayout()
    form.setContentsMargins(0, 0, 0, 0)
    form.setVerticalSpacing(2)
    return form


def in_scroll_area(widget: QtWidgets.QWidget, min_width: int = 320) -> QtWidgets.QScrollArea:
    """``widget`` in a frameless, resizable QScrollArea (a tall panel scrolls rather than setting
    the window's minimum height)."""
    scroll = QtWidgets.QScrollArea()
    scroll.setWidget(widget)
    scroll.setWidgetResizable(True)
    scroll.setFrameShape(QtWidgets.QFrame.Shape.NoFrame)
    scroll.setMinimumWidth(min_width)
    return scroll


class StatusNote(QtWidgets.QLabel):
    """The status bar's lasting notes (:func:`motionviewer.viewer.status_notes`): each short, the
    full lines in the tooltip; hidden when there is nothing to say. It sits right of the passing
    messages ("ready", "decomposing..."), which would overwrite a note shown as one of them.

    Parameters
    ----------
    bar : QStatusBar
        It adds itself there as a permanent widget, showing the notes that need no result yet.
    """

    def __init__(self, bar: QtWidgets.QStatusBar) -> None:
        super().__init__()
        bar.addPermanentWidget(self)
        self.show_notes()

    def show_notes(self, params: Any = None) -> None:
        """Show the notes for ``params`` (a :class:`~motionviewer.params.Params`, or None before a result)."""
        from motionviewer.viewer import status_notes

        notes = status_notes(params)
        self.setText("  |  ".join(short for short, _ in notes))
        self.setToolTip("\n".join(full for _, full in notes))
        self.setVisible(bool(notes))


class ControlsPanel(QtWidgets.QWidget):
    """Every parameter with a panel widget in :data:`motionviewer.params.TABLE`, a busy indicator
    and the metrics.

    The widgets, their ranges, labels and tooltips are made from the table; each is an attribute
    named after its parameter (``panel.alpha``, ``panel.k``, ``panel.synthesis`` ...).

    Signals
    -------
    params_changed(dict)
        Field name -> new value, for the field the user changed (names of
        :class:`motionviewer.params.Params`; ``level`` counted from 1 as everywhere); while it is
        emitted, :attr:`edit` is the id of the gesture it belongs to (see :class:`Gestures`).
    """

    edit: int | None = None

    params_changed = QtCore.Signal(dict)
    #: *Advanced* was unfolded (True) or folded, by the button or from code (the window refits its column)
    advanced_changed = QtCore.Signal(bool)

    # the parameter widgets, made from the table (for the type checker; see _build_parameters)
    mode: QtWidgets.QComboBox
    alpha: FloatSlider
    k: QtWidgets.QSpinBox
    f: FloatSlider
    levels: QtWidgets.QSpinBox
    level: QtWidgets.QSpinBox
    synthesis: QtWidgets.QComboBox
    dtw_open: QtWidgets.QCheckBox

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__(parent)
        outer = self._outer = QtWidgets.QVBoxLayout(self)
        outer.setContentsMargins(4, 4, 4, 4)
        outer.setSpacing(2)
        outer.addWidget(self._build_parameters())
        self.busy = QtWidgets.QProgressBar()
        self.busy.setRange(0, 0)  # indeterminate
        self.busy.setTextVisible(False)
        self.busy.setMaximumHeight(6)
        # its room is kept while hidden, so the panel does not grow (and scroll at 1280 x 720)
        # when a decomposition starts; what runs is said in the window's status bar and here in
        # the bar's tooltip (a line of text under it cost the panel its last row)
        policy = self.busy.sizePolicy()
        policy.setRetainSizeWhenHidden(True)
        self.busy.setSizePolicy(policy)
        self.busy.setVisible(False)
        outer.addWidget(self.busy)
        # the metrics are docked by the window on their own (in the panel, at 1280 x 720 they
        # were scrolled away below the parameters)
        self.metrics_box = self._build_metrics()
        outer.addStretch(1)
        self._update_enabled()

    def _build_parameters(self):
        """The essential parameters in view, the others in a collapsible *Advanced* group.

        At 1280 x 720 the thirteen rows were taller than the dock and scrolled; the six a user
        moves to see style (mode, alpha, k, f, m, the exchanged motion) stay in view and the
        method's choices (reading, synthesis, feet, thresholding, weights, solver, DTW ends) fold
        away, closed by default (the window remembers the last state).
        """
        from motionviewer.params import TABLE

        box = QtWidgets.QGroupBox("Synthesis")
        lay = QtWidgets.QVBoxLayout(box)
        lay.setContentsMargins(6, 2, 6, 2)
        lay.setSpacing(2)
        form, advanced_form = _compact_form(), _compact_form()
        lay.addLayout(form)
        self.advanced_button = QtWidgets.QToolButton()
        self.advanced_button.setCheckable(True)
        self.advanced_button.setToolButtonStyle(QtCore.Qt.ToolButtonStyle.ToolButtonTextBesideIcon)
        self.advanced_button.setAutoRaise(True)
        self.advanced = QtWidgets.QWidget()
        self.advanced.setLayout(advanced_form)
        lay.addWidget(self.advanced_button)
        lay.addWidget(self.advanced)
        self.widgets = {}
        for spec in TABLE:
            if spec.widget is None:
                continue
            w = _widget(spec)
            self.widgets[spec.name] = w
            setattr(self, spec.name, w)
            (form if spec.name in ESSENTIAL else advanced_form).addRow(spec.label or spec.name, w)
            self._connect(spec, w)
        names = ", ".join(s.label or s.name for s in TABLE if s.widget and s.name not in ESSENTIAL)
        self.advanced_button.setText("Advanced")
        self.advanced_button.setToolTip(f"the method's other choices: {names}")
        self.advanced_button.toggled.connect(self.set_advanced_open)
        self.set_advanced_open(False)
        return box

    def set_advanced_open(self, open_: bool) -> None:
        """Unfold or fold the *Advanced* parameters."""
        blocked = self.advanced_button.blockSignals(True)
        self.advanced_button.setChecked(bool(open_))
        self.advanced_button.blockSignals(blocked)
        self.advanced_button.setArrowType(QtCore.Qt.ArrowType.DownArrow if open_ else QtCore.Qt.ArrowType.RightArrow)
        self.advanced.setVisible(bool(open_))
        self.advanced_changed.emit(bool(open_))

    @property
    def advanced_open(self) -> bool:
        return self.advanced_button.isChecked()

    def add_section(self, widget: QtWidgets.QWidget) -> None:
        """Add ``widget`` under the parameters (the window's layer list)."""
        self._outer.insertWidget(1, widget)

    def _connect(self, spec, w):
        name = spec.name
        if spec.widget == "slider":
            w.value_changed.connect(lambda v: self._emit(w.edit, **{name: round(v, 6)}))
        elif spec.widget == "spin":
            w.valueChanged.connect(lambda v: self._emit(w.edit, **{name: int(v)}))
        elif spec.widget == "combo":
            w.currentIndexChanged.connect(lambda _: self._emit(None, **{name: w.currentData()}))
        else:
            w.toggled.connect(lambda on: self._emit(None, **{name: bool(on)}))

    def _build_metrics(self):
        mbox = QtWidgets.QWidget()  # the dock's title names it; rows packed so the dock stays short
        mbox.setObjectName("metrics")
        mform = QtWidgets.QFormLayout(mbox)
        mform.setContentsMargins(8, 2, 8, 2)
        mform.setVerticalSpacing(1)
        self.metric_labels = {}
        for key, label, _ in METRIC_LABELS + [("solver", "solver (ran)", "")]:
            w = QtWidgets.QLabel("-")
            w.setTextInteractionFlags(QtCore.Qt.TextInteractionFlag.TextSelectableByMouse)
            w.setToolTip(metric_tooltip(key))
            name = QtWidgets.QLabel(label)
            name.setToolTip(metric_tooltip(key))
            self.metric_labels[key] = w
            mform.addRow(name, w)
        self.timing = QtWidgets.QLabel("-")
        name = QtWidgets.QLabel("synthesis time")
        name.setToolTip(metric_tooltip("timing"))
        mform.addRow(name, self.timing)
        return mbox

    # -- values ------------------------------------------------------------------------------
    def set_params(self, params: Any) -> None:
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

    def _emit(self, edit, **changes):
        """``params_changed(changes)``, with :attr:`edit` the gesture's id (for undo) meanwhile."""
        if "levels" in changes:
            # the exchanged motion can only be one of the basic motions there are
            blocked = self.level.blockSignals(True)
            self.level.setMaximum(max(1, int(changes["levels"])))
            self.level.blockSignals(blocked)
        self._update_enabled()
        self.edit = edit
        try:
            self.params_changed.emit(changes)
        finally:
            self.edit = None

    def _update_enabled(self):
        # alpha acts in both modes (in exchange mode: how far the chosen basic motion moves)
        self.level.setEnabled(self.mode.currentData() == "exchange")

    # -- feedback ----------------------------------------------------------------------------
    def set_busy(self, busy: bool, text: str = "") -> None:
        """Show or hide the busy indicator (a decomposition running in the worker)."""
        self.busy.setVisible(bool(busy))
        self.busy.setToolTip(text)

    def set_metrics(self, metrics: dict, timings_ms: dict | None = None, solver: str | None = None) -> None:
        """Show the metrics of a result (missing keys show ``-``) and the solver that ran."""
        for key, _, unit in METRIC_LABELS:
            self.metric_labels[key].setText(format_metric(metrics.get(key) if metrics else None, unit))
        self.metric_labels["solver"].setText({"exact": "exact (best subsets)", "iht": "IHT (the paper's)"}.get(
            solver or "", solver or "-"))
        metrics = metrics or {}
        # the extremes and references beside the mean, on the same line (the bones demo quotes them)
        if metrics.get("restore_max_mm") is not None:
            label = self.metric_labels["restore_mean_mm"]
            label.setText(f"{label.text()} mean, {format_metric(metrics['restore_max_mm'], 'mm')} max")
        if metrics.get("foot_skate_a_mm") is not None and metrics.get("foot_skate_mm") is not None:
            label = self.metric_labels["foot_skate_mm"]
            label.setText(f"{label.text()} (A {format_metric(metrics['foot_skate_a_mm'], 'mm').removesuffix(' mm')})")
        if timings_ms:
            total = sum(float(v) for v in timings_ms.values() if isinstance(v, (int, float)))
            self.timing.setText(f"{total:.1f} ms")
            self.timing.setToolTip("\n".join(f"{k}: {float(v):.2f} ms" for k, v in timings_ms.items()
                                             if isinstance(v, (int, float))))
        else:
            self.timing.setText("-")
