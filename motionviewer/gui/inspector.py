"""The component inspector: which joints a component (or a whole basic motion) uses, and when.

Pick a clip, a basic motion (level) and a component; the joints are coloured on that clip's
skeleton by :func:`motionviewer.core.decomposition.joint_energy` (brighter = more energy), the
weight curve ``W[:, k]`` is plotted over the clip's frames, and the joints are listed by share.
"All components" shows the level's total per-joint energy. For one component the inspector also
names the component of the other clip it was matched with for the blend (core's Hungarian matching
on |cosine|, :func:`motionviewer.core.synthesis.match_components`), and *show its match* jumps there.

The third choice, *style (B - A)*, inspects the style itself (the default ``difference``
synthesis, :mod:`motionviewer.core.difference`): the basic motions of B's difference from A, their
weights over A's frames, lit on the **synthesised** skeleton (the result is A plus alpha times
them). There a joint stands for the bone ending at it, and the hips for the pelvis's height and
step. The style panel (:mod:`motionviewer.gui.style_panel`) selects its levels through the same
state, so one place lights the joints. Nothing is computed here beyond reading what core made.
"""

from __future__ import annotations

import logging
from typing import Any, Sequence

import numpy as np
from qtpy import QtCore, QtWidgets

__all__ = ["colour_skeletons", "ComponentInspector", "joint_values"]

log = logging.getLogger(__name__)


def joint_values(basic_motions: Any, joint_names: Sequence[str], level: int, component: int | None,
                 view_joint_names: Sequence[str], root_weight: float = 1.0, amplitude: bool = False) -> np.ndarray:
    """Per-joint energy of one component (or all, ``component=None``) on a view's joints.

    Parameters
    ----------
    basic_motions : BasicMotions
        ``.levels[level].C`` of shape (K, 3 N).
    joint_names : sequence of str, length N
        The joints of the decomposition (``Prepared.joint_names``).
    level : int
    component : int or None
    view_joint_names : sequence of str, length J
        Joints of the skeleton to colour; joints the decomposition does not have get 0.
    root_weight : float
        The weight the decomposition gave the root's group (the style's
        :data:`~motionviewer.core.difference.ROOT_WEIGHT`): divided out, so that the pelvis's
        height and step are on the bones' scale (metres) and do not outshine every bone.
    amplitude : bool
        The square root of the energy (how far the bone moves, RMS) rather than the energy: the
        style's energy sits on one or two bones (a limp's shin), and on an energy scale every
        other bone it moves would look unlit.

    Returns
    -------
    ndarray, shape (J,)
    """
    from motionviewer.core.decomposition import joint_energy

    C = np.asarray(basic_motions.levels[level].C)
    energy = joint_energy(C)  # (K, N)
    e = np.array(energy.sum(0) if component is None else energy[component], dtype=float)
    names = list(joint_names)
    if root_weight != 1.0 and "hips" in names:  # the canonical root (map_to_canonical)
        e[names.index("hips")] /= root_weight ** 2
    if amplitude:
        e = np.sqrt(np.maximum(e, 0.0))
    out = np.zeros(len(view_joint_names))
    for i, n in enumerate(view_joint_names):
        if n in names:
            out[i] = e[names.index(n)]
    return out


class ComponentInspector(QtWidgets.QWidget):
    """Controls and weight plot of the inspector.

    Signals
    -------
    selection_changed()
        The clip, level, component or on/off changed; the window re-colours the skeleton.
    """

    selection_changed = QtCore.Signal()

    def __init__(self, parent: QtWidgets.QWidget | None = None, defer: bool = False) -> None:
        super().__init__(parent)
        lay = self._layout = QtWidgets.QVBoxLayout(self)
        row = QtWidgets.QHBoxLayout()
        self.enabled = QtWidgets.QCheckBox("colour joints by energy")
        self.clip = QtWidgets.QComboBox()
        self.clip.addItem("clip A", "a")
        self.clip.addItem("clip B", "b")
        self.clip.addItem("style (B - A)", "style")
        self.level = QtWidgets.QSpinBox()
        self.level.setRange(1, 1)
        self.level.setPrefix("basic motion ")
        self.component = QtWidgets.QComboBox()
        self.component.setMinimumContentsLength(13)  # "all components" shows whole
        self.enabled.setToolTip("light the joints of the chosen component on that clip's skeleton "
                                "(brighter = more energy)")
        self.clip.setToolTip("whose decomposition to inspect: clip A, clip B (B in A's timing), or the style: "
                             "what B's walk does differently from A's, split into basic motions and lit on the "
                             "synthesised skeleton (the default synthesis)")
        self.level.setToolTip("which basic motion (1 = the first, largest)")
        self.component.setToolTip("one component, or all of them (the sum of the weights)")
        # two rows: the dock shares the right column with the controls, and one row of four
        # widgets clipped the combos at 1280 pixels
        row.addWidget(self.enabled)
        row.addWidget(self.clip)
        row.addStretch(1)
        lay.addLayout(row)
        row2 = QtWidgets.QHBoxLayout()
        row2.addWidget(self.level)
        row2.addWidget(self.component)
        row2.addStretch(1)
        lay.addLayout(row2)
        self.plot: Any = None  # a pyqtgraph PlotWidget once built
        # the start-up builds the viewports first: pyqtgraph's import (~0.2 s) waits for build()
        self._placeholder = QtWidgets.QLabel("weights plot: loading...")
        lay.addWidget(self._placeholder, 1)
        self.joints = QtWidgets.QLabel("")
        self.joints.setWordWrap(True)
        lay.addWidget(self.joints)
        mrow = QtWidgets.QHBoxLayout()
        self.match = QtWidgets.QLabel("")
        self.match.setWordWrap(True)
        self.goto_match = QtWidgets.QPushButton("show its match")
        self.goto_match.setToolTip("show the other clip's component this one is blended with")
        self.goto_match.setEnabled(False)
        mrow.addWidget(self.match, 1)
        mrow.addWidget(self.goto_match)
        lay.addLayout(mrow)
        self._matching = None
        self._x: np.ndarray | None = None  # frames the weight curves are drawn over (A's, or B's own matched frames)
        self._pair = None
        self._style: Any = None  # the style's BasicMotions (difference synthesis), or None
        #: the synthesised skeleton is lit by the style (its colours to give back when it is not)
        self.lit_synth = False
        self._wanted: int | None = None
        self.joint_names: tuple = ()
        self.enabled.toggled.connect(lambda _: self.selection_changed.emit())
        self.clip.currentIndexChanged.connect(lambda _: self._refresh())
        self.level.valueChanged.connect(lambda _: self._refresh())
        self.component.currentIndexChanged.connect(lambda _: self._refresh(components=False))
        self.goto_match.clicked.connect(self._goto_match)
        if not defer:
            self.build()

    def build(self) -> None:
        """Create the weights plot (once; ``defer=True`` left it to this call)."""
        if self.plot is not None:
            return
        import pyqtgraph as pg

        self.plot = pg.PlotWidget()
        self.plot.setMinimumHeight(90)
        self.plot.setLabel("bottom", "frame")
        self.plot.setLabel("left", "weight")
        self.plot.showGrid(x=True, y=True, alpha=0.15)
        for side in ("left", "bottom"):
            self.plot.getAxis(side).enableAutoSIPrefix(False)
        self.curve = self.plot.plot([], [], pen=pg.mkPen((250, 200, 80), width=2))
        # (the name shadows QWidget.cursor(), which this widget never uses; tests read .cursor)
        self.cursor = pg.InfiniteLine(0, angle=90, pen=pg.mkPen((255, 255, 255)), movable=False)  # type: ignore[method-assign]
        self.plot.addItem(self.cursor, ignoreBounds=True)
        self._layout.replaceWidget(self._placeholder, self.plot)
        self.plot.show()
        self._placeholder.hide()  # deleteLater waits for the event loop (a screenshot never returns to it)
        self._placeholder.deleteLater()

    @property
    def view_name(self) -> str:
        return self.clip.currentData()

    @property
    def root_weight(self) -> float:
        """The root group's weight in the decomposition shown (the style's weighs the pelvis x10)."""
        from motionviewer.core.difference import ROOT_WEIGHT

        return ROOT_WEIGHT if self.view_name == "style" else 1.0

    def selection(self) -> tuple | None:
        """(clip ``"a"``/``"b"``, level, component or None) or None when off or nothing decomposed."""
        if not self.enabled.isChecked() or self._pair is None:
            return None
        return self.view_name, self.level.value() - 1, self.component.currentData()

    def basic_motions(self) -> Any:
        if self._pair is None:
            return None
        if self.view_name == "style":
            return self._style
        return self._pair[0 if self.view_name == "a" else 1]

    def select(self, clip: str = "a", component: int | None = None) -> None:
        """Choose the clip and component (0-based; None for all); a component that does not exist
        yet (the decomposition is still running) is chosen when it arrives."""
        self._wanted = component
        self.clip.setCurrentIndex(max(0, self.clip.findData(clip)))
        i = self.component.findData(component)
        if i >= 0:
            self.component.setCurrentIndex(i)

    def set_matching(self, matching: Any) -> None:
        """Core's component matching per level (``metrics["matching"]`` of a result), or None."""
        self._matching = matching
        self._show_match()

    def matched(self, clip: str, level: int, component: int | None) -> Any:
        """``(other clip, its component, |cosine|)`` matched with ``component`` of ``clip``, or None."""
        if self._matching is None or component is None or level >= len(self._matching) or clip == "style":
            return None
        m = self._matching[level]
        order = list(m["order"])
        if clip == "a":
            if component >= len(order):
                return None
            return "b", int(order[component]), float(m["similarity"][component])
        if component not in order:
            return None
        k = order.index(component)
        return "a", k, float(m["similarity"][k])

    def _show_match(self):
        bm = self.basic_motions()
        k = self.component.currentData()
        hit = None if bm is None else self.matched(self.view_name, self.level.value() - 1, k)
        if hit is None:
            self.match.setText("")
            self.goto_match.setEnabled(False)
            return
        other, j, sim = hit
        self.match.setText(f"blended with clip {other.upper()}'s component {j + 1} (|cos|\u00a0{sim:.2f})")  # no break inside the figure
        self.goto_match.setEnabled(True)

    def _goto_match(self):
        hit = self.matched(self.view_name, self.level.value() - 1, self.component.currentData())
        if hit is not None:
            self.select(hit[0], hit[1])

    def set_decomposition(self, pair: Any, joint_names: Sequence[str] = (), style: Any = None) -> None:
        """The pair of BasicMotions (A's, B's) of the current result over ``joint_names``, or None;
        ``style``: the style's BasicMotions over A's frames (None: the synthesis form has none,
        and the *style* choice is off)."""
        self._pair = pair
        self.joint_names = tuple(joint_names)
        self.set_style(style if pair is not None else None, refresh=False)
        if pair is None:
            self.curve.setData([], [])
            self.joints.setText("no decomposition yet")
            self.selection_changed.emit()
            return
        n_levels = len(pair[0].levels)
        blocked = self.level.blockSignals(True)
        self.level.setRange(1, n_levels)
        self.level.blockSignals(blocked)
        self._refresh()

    def set_style(self, style: Any, refresh: bool = True) -> None:
        """The style's BasicMotions (None: the synthesis form has none; the *style* choice is
        then off, and clip A shown if it was chosen). A new synthesis form is no new
        decomposition: the window calls this on every result."""
        if style is self._style and refresh:
            return
        self._style = style
        item = self.clip.model().item(self.clip.findData("style"))  # type: ignore[attr-defined]
        item.setEnabled(style is not None)
        if style is None and self.view_name == "style":
            self.clip.setCurrentIndex(self.clip.findData("a"))  # refreshes
        elif refresh and self.view_name == "style":
            self._refresh()

    def _refresh(self, components=True):
        bm = self.basic_motions()
        if bm is None:
            return
        level = min(self.level.value() - 1, len(bm.levels) - 1)
        dec = bm.levels[level]
        if components:
            current = self.component.currentData()
            blocked = self.component.blockSignals(True)
            self.component.clear()
            self.component.addItem("all components", None)
            for k in range(np.asarray(dec.W).shape[1]):
                self.component.addItem(f"component {k + 1}", k)
            want = current if self._wanted is None else self._wanted
            i = self.component.findData(want)
            if i >= 0 and self._wanted is not None:
                self._wanted = None
            self.component.setCurrentIndex(i if i >= 0 else 0)
            self.component.blockSignals(blocked)
        k = self.component.currentData()
        W = np.asarray(dec.W)
        y = W.sum(1) if k is None else W[:, k]
        x = self._x if self._x is not None and len(self._x) == len(y) else np.arange(len(y))
        self.curve.setData(x, y)
        self.plot.setLabel("bottom", "frame of clip A" if self.view_name == "style" else
                           f"frame of clip {self.view_name.upper()}")
        self.plot.setLabel("left", "sum of weights" if k is None else f"weight {k + 1}")
        e = joint_values(bm, self.joint_names, level, k, self.joint_names, self.root_weight)  # shares: of the energy
        total = e.sum()
        order = np.argsort(-e)
        parts = [f"{self.joint_names[i]} {100 * e[i] / total:.0f}%" for i in order[:6] if total > 0 and e[i] > 0]
        self.joints.setText("joints used: " + (", ".join(parts) if parts else "none"))
        self._show_match()
        self.selection_changed.emit()

    def state(self) -> dict:
        """What the user chose, as fields of :class:`motionviewer.viewer.InspectorState`."""
        return dict(enabled=self.enabled.isChecked(), clip=self.view_name, level=self.level.value(),
                    component=self.component.currentData())

    def show_state(self, state: Any, frames: np.ndarray | None = None) -> None:
        """Show a :class:`motionviewer.viewer.InspectorState` without emitting anything."""
        blocked = self.blockSignals(True)
        try:
            self.enabled.setChecked(state.enabled)
            self.select(state.clip, state.component)
            self.level.setValue(state.level)
            self.set_frame_axis(frames)
        finally:
            self.blockSignals(blocked)

    def set_frame_axis(self, frames: np.ndarray | None) -> None:
        """The frames the weight curves are drawn over, shape (F,): clip B is decomposed in A's
        timing, and its curves are drawn over B's own frames matched to A's (the model's
        :meth:`~motionviewer.viewer.ViewerModel.weight_frames`)."""
        x = None if frames is None else np.asarray(frames, dtype=float)
        if x is None and self._x is None or x is not None and self._x is not None and np.array_equal(x, self._x):
            return
        self._x = x
        if self._pair is not None:
            blocked = self.blockSignals(True)
            self._refresh(components=False)
            self.blockSignals(blocked)

    def set_frame(self, frame: int) -> None:
        """Move the cursor to ``frame`` (of the clip shown: the model gives B's matched frame)."""
        self.cursor.setValue(frame)  # type: ignore[attr-defined]


def colour_skeletons(inspector: ComponentInspector, views: dict) -> None:
    """Colour the joints of the chosen clip's skeleton by the inspector's selection (the style's
    on the synthesised one); the others (all when the inspector is off) get their usual colours
    back (no render). The result coloured by its distance from a clip (View menu) keeps those
    colours: two colourings of one skeleton would read as one."""
    sel = inspector.selection()
    for name in ("a", "b", "synth"):
        v = views[name]
        if v.stage is None:
            continue
        if name == "synth" and v.distance_clim is not None:
            inspector.lit_synth = False
            continue
        if sel is not None and sel[0] == ("style" if name == "synth" else name):
            values = joint_values(inspector.basic_motions(), inspector.joint_names, sel[1], sel[2],
                                  v.motion.joint_names, inspector.root_weight, name == "synth")
            # the result's unlit bones start a third up the ramp: its dark end vanished on the background
            top = float(values.max()) if values.size and values.max() > 0 else 1.0
            v.stage.set_joint_colors(values, clim=(-0.5 * top, top) if name == "synth" else None)
            inspector.lit_synth = inspector.lit_synth or name == "synth"
        elif name != "synth" or inspector.lit_synth:
            v.stage.reset_colors()
            inspector.lit_synth = False if name == "synth" else inspector.lit_synth
