"""The layer list (napari's habit): one row per skeleton with show/hide, opacity and colour, and
the function that draws the view options and layers into the viewports.

The rows are the synthesised view's three skeletons (the result, the ghost of A, the ghost of B
in A's timing) and then clips A and B in their own viewports. Their state is the Qt-free
model's (:meth:`motionviewer.viewer.ViewOptions.layer`, changed by
:meth:`~motionviewer.viewer.ViewerModel.set_layer`); this widget only shows it and reports what
the user did, and :func:`apply_options` draws it. A ghost's checkbox and *View > Ghost of A/B*
are one flag.
"""

from __future__ import annotations

from typing import Any

from qtpy import QtCore, QtGui, QtWidgets

from motionviewer import viewer as vm

__all__ = ["LayerList", "apply_options", "draw_layers", "energy_legend", "swatch_style"]

#: how the swatch of a skeleton drawn in its side colours looks (left blue, right orange-red)
SIDES_SWATCH = "qlineargradient(x1:0, y1:0, x2:1, y2:0, stop:0.49 rgb(40,140,255), stop:0.51 rgb(255,90,40))"

TOOLTIPS = {
    "synth": "the synthesised skeleton",
    "ghost_a": "clip A, translucent, in the synthesised view (View > Ghost of A)",
    "ghost_b": "clip B in A's timing, translucent, in the synthesised view (View > Ghost of B)",
    "a": "clip A in its own viewport",
    "b": "clip B in its own viewport",
}


def swatch_style(color: tuple | None) -> str:
    """The swatch button's style sheet: the layer's colour, or both side colours for None."""
    fill = SIDES_SWATCH if color is None else "rgb({}, {}, {})".format(*color)
    return f"QToolButton {{ background: {fill}; border: 1px solid #888; border-radius: 2px; }}"


class _Row:
    """The widgets of one layer: a checkbox with its name, an opacity slider and spin box, a swatch."""

    def __init__(self, name: str) -> None:
        title = vm.LAYER_TITLES[name]
        self.check = QtWidgets.QCheckBox(title)
        self.check.setToolTip(f"show or hide {TOOLTIPS[name]}")
        self.slider = QtWidgets.QSlider(QtCore.Qt.Orientation.Horizontal)
        self.slider.setRange(0, 100)
        self.slider.setPageStep(10)
        self.slider.setMinimumWidth(50)
        self.spin = QtWidgets.QSpinBox()
        self.spin.setRange(0, 100)
        self.spin.setSuffix(" %")
        self.spin.setSingleStep(5)
        self.spin.setKeyboardTracking(False)
        for w in (self.slider, self.spin):
            w.setToolTip(f"opacity of {TOOLTIPS[name]} (0 % invisible, 100 % opaque)")
        self.swatch = QtWidgets.QToolButton()
        self.swatch.setFixedSize(22, 18)
        self.swatch.setToolTip(f"colour of {TOOLTIPS[name]}: click to choose; right-click for its default "
                               "(left blue, right orange-red)" if name not in vm.GHOST_COLORS else
                               f"colour of {TOOLTIPS[name]}: click to choose; right-click for its default")
        self.swatch.setContextMenuPolicy(QtCore.Qt.ContextMenuPolicy.CustomContextMenu)

    def widgets(self) -> tuple:
        return self.check, self.slider, self.spin, self.swatch


class LayerList(QtWidgets.QGroupBox):
    """The layer list.

    Signals
    -------
    layer_changed(str, dict)
        Layer name and the change the user made (``visible``, ``opacity`` 0-1 or ``color``).
    layer_reset(str)
        The user asked for the layer's default opacity and colour (right-click on its swatch).
    """

    layer_changed = QtCore.Signal(str, dict)
    layer_reset = QtCore.Signal(str)

    def __init__(self, parent: QtWidgets.QWidget | None = None) -> None:
        super().__init__("Layers", parent)
        self.setToolTip("each skeleton drawn: shown or hidden, its opacity and its colour")
        grid = QtWidgets.QGridLayout(self)
        grid.setContentsMargins(6, 2, 6, 2)
        grid.setVerticalSpacing(0)
        grid.setHorizontalSpacing(6)
        grid.setColumnStretch(1, 1)
        self.rows: dict = {}
        line = 0
        for name in vm.LAYER_NAMES:
            if name == "a":  # the two clips' own viewports, under a thin rule
                rule = QtWidgets.QFrame()
                rule.setFrameShape(QtWidgets.QFrame.Shape.HLine)
                rule.setFrameShadow(QtWidgets.QFrame.Shadow.Sunken)
                grid.addWidget(rule, line, 0, 1, 4)
                line += 1
            row = _Row(name)
            for col, w in enumerate(row.widgets()):
                grid.addWidget(w, line, col)
            self.rows[name] = row
            self._connect(name, row)
            line += 1
        self.colors: dict = {}
        self.show_options(vm.ViewOptions())

    def _connect(self, name: str, row: _Row) -> None:
        row.check.toggled.connect(lambda on: self.layer_changed.emit(name, {"visible": bool(on)}))
        row.slider.valueChanged.connect(lambda v: self._opacity(name, v, row.spin))
        row.spin.valueChanged.connect(lambda v: self._opacity(name, v, row.slider))
        row.swatch.clicked.connect(lambda: self.choose_colour(name))
        row.swatch.customContextMenuRequested.connect(lambda _pos: self.layer_reset.emit(name))

    def _opacity(self, name: str, percent: int, other: Any) -> None:
        blocked = other.blockSignals(True)
        other.setValue(int(percent))
        other.blockSignals(blocked)
        self.layer_changed.emit(name, {"opacity": int(percent) / 100.0})

    def choose_colour(self, name: str) -> None:
        """Ask for the layer's colour (QColorDialog); cancelling changes nothing."""
        current = self.colors.get(name) or (235, 235, 235)
        chosen = QtWidgets.QColorDialog.getColor(QtGui.QColor(*current), self, f"Colour of {vm.LAYER_TITLES[name]}")
        if chosen.isValid():
            self.layer_changed.emit(name, {"color": (chosen.red(), chosen.green(), chosen.blue())})

    def show_options(self, options: vm.ViewOptions) -> None:
        """Show every layer of ``options`` without emitting anything."""
        for name, row in self.rows.items():
            layer = options.layer(name)
            blocked = [w.blockSignals(True) for w in row.widgets()]
            try:
                row.check.setChecked(layer.visible)
                row.slider.setValue(int(round(layer.opacity * 100)))
                row.spin.setValue(int(round(layer.opacity * 100)))
                row.swatch.setStyleSheet(swatch_style(layer.color))
            finally:
                for w, b in zip(row.widgets(), blocked):
                    w.blockSignals(b)
            self.colors[name] = layer.color


def draw_layers(w: Any) -> None:
    """Draw the model's layers and the distance colouring (with its colour bar) in window ``w``'s
    viewports, and show them in its layer list."""
    m = w.model
    o = m.options
    for name in vm.VIEW_NAMES:
        w.views[name].set_layer(o.layer(name))
    prepared = m.result.prepared if m.result is not None else m.prepared
    w.views["synth"].set_ghosts(prepared, o.layer("ghost_a"), o.layer("ghost_b"))
    w.views["synth"].show_distances(m.distance_colouring(), vm.caption(m.params))
    w.layer_list.show_options(o)


def apply_options(w: Any, o: vm.ViewOptions) -> None:
    """The View menu's checks, the cameras, the trails and the layers of window ``w`` as ``o`` says."""
    for act, on in ((w.act_follow, o.follow), (w.act_link, o.link), (w.act_trails, o.trails),
                    (w.act_ghost_a, o.ghost_a), (w.act_ghost_b, o.ghost_b),
                    (w.act_dist_a, o.distance_from == "a"), (w.act_dist_b, o.distance_from == "b")):
        blocked = act.blockSignals(True)
        act.setChecked(on)
        act.blockSignals(blocked)
    for v in w.views.values():
        v.set_follow(o.follow)
        v.set_trails_visible(o.trails)
    draw_layers(w)


def energy_legend(w: Any) -> None:
    """A colour bar beside the skeleton window ``w``'s inspector lights by energy, none on the
    other: every colouring has its legend (the energy is drawn against the component's most-used
    joint, as the inspector's colouring scales it; its map is not the distance's)."""
    sel = w.inspector.selection()
    for name in ("a", "b"):
        stage = w.views[name].stage
        if stage is None:
            continue
        if sel is not None and sel[0] == name:
            stage.show_colour_bar("% max", (0.0, 100.0), 25.0, cmap="energy")
        else:
            stage.hide_colour_bar()
