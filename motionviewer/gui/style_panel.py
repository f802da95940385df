"""The style panel: the basic motions of the style, a tick per level to carry it, and a k plot.

The default synthesis (``difference``, :mod:`motionviewer.core.difference`) makes the style the
sparse decomposition of B's difference from A: ``levels`` basic motions of ``k`` components, the
result A plus alpha times the carried ones. This dock shows what each basic motion is, from the
result's ``metrics["style_components"]`` (:meth:`motionviewer.core.pipeline.Session.style_components`):

* one row per basic motion: a tick (carry it or not, the model's ``carry``; each tick re-runs the
  blend only and is one step of Edit > Undo), its share of the style's energy and the gait
  features it moves most (the share of each feature's A-to-B gap A plus that motion alone covers
  at alpha = 1); under it, its sparse components with the bones each moves. In exchange mode the
  result carries the exchanged motion alone: the exchange is one case of the ticks, shown as
  such (that one ticked, the ticks disabled, a sentence saying so);
* selecting a row lights its bones on the synthesised skeleton: it sets the component
  inspector's *style (B - A)* choice (:mod:`motionviewer.gui.inspector`), so one state and one
  function light the joints, and the inspector shows the weights over A's frames;
* a small plot, *share of the style gap covered against k*, for the pair at the current f and
  levels (:func:`motionviewer.viewer.style_curve`, run by a second worker off the GUI thread,
  cached per pair): how many sparse components a style needs;
* where the components cancel each other (core's ``cancelling``) its note, here and in the
  status bar.

Choice: the plot's worker is a second :class:`~motionviewer.gui.workers.Worker`, not the
decomposition's: that one drops every request but the newest, so a k plot submitted there would
throw away the decomposition the user is waiting for (and the other way round).
"""

from __future__ import annotations

import logging
from typing import Any, Sequence

import numpy as np
from qtpy import QtCore, QtWidgets

from motionviewer import viewer as vm
from motionviewer.gui.style_meter import LABELS

__all__ = ["StylePanel", "install_style_panel", "bones_text", "features_text", "share_text"]

log = logging.getLogger(__name__)

#: the dock's title (the View menu names it so too)
TITLE = "Motions"  # the style's basic motions; a tab beside "Style" (the meter): short, so five tabs fit 340 px
#: the number of gait features a row names (the details under the list name them all)
ROW_FEATURES = 2
_PLURAL = {"foot": "feet"}
_NOTE_STYLE = "color: #ffb060;"
ENERGY_COLOR, FEATURE_COLOR = (250, 200, 80), (120, 190, 255)

TIPS = {
    "tick": "tick to carry this basic motion in the result (the result is A plus alpha times the ticked "
            "ones); untick to see the walk without it. Each tick is one step of Edit > Undo",
    "share": "share of the style's energy (how much of B's difference from A) this basic motion holds",
    "features": "the gait features it changes most: the share of each feature's gap from A to B that A plus "
                "this basic motion alone covers at alpha = 1 (100% reaches B)",
    "bones": "the bones this sparse component moves (a joint names the bone ending at it; 'pelvis' is the "
             "pelvis's height and step)",
    "plot": "for this pair at the current f and m: the share of B's difference from A the basic motions "
            "reproduce (energy), and the median share of the gait features' A-to-B gaps that A plus every basic "
            "motion covers at alpha = 1 (before the feet are planted), for k = 1 to 6 sparse components per basic "
            "motion. "
            "Where the curves flatten, more components add nothing you would see in the walk",
}


def _bone(name: str, short: bool) -> str:
    if name == "hips":
        return "pelvis" if short else "pelvis (height and step)"
    return name.replace("_", " ")


def bones_text(joints: Sequence[str], short: bool = False) -> str:
    """Joint names as a student reads them: ``l_knee`` and ``r_knee`` are "knees", ``l_knee`` alone
    "left knee", ``hips`` (the decomposition's root group) "pelvis (height and step)", or just
    "pelvis" when ``short`` (a list's cell; its tooltip says the rest)."""
    names = list(joints)
    out = []
    for n in names:
        side, _, base = n.partition("_")
        if side in ("l", "r") and base:
            both = (("r_" if side == "l" else "l_") + base) in names
            out.append(_PLURAL.get(base, base + "s") if both else ("left " if side == "l" else "right ") + base)
        else:
            out.append(_bone(n, short))
    return ", ".join(dict.fromkeys(out))


def features_text(shares: dict | None, n: int | None = ROW_FEATURES) -> str:
    """The features a basic motion moves most, ``"left knee range 96%, knee L - R 90%"`` (largest
    share first, ``n`` of them, None for all); ``""`` where no feature has a share."""
    items = [(k, v) for k, v in (shares or {}).items() if v is not None]
    items.sort(key=lambda kv: -abs(kv[1]))
    return ", ".join(f"{LABELS.get(k, k)} {100 * v:.0f}%" for k, v in items[:n])


def share_text(share: float) -> str:
    """An energy share as a percentage: whole percents, one decimal under 1% (a deep level's 0.3%
    is not nothing)."""
    pct = 100 * float(share)
    return f"{pct:.0f}%" if pct >= 1 or pct == 0 else f"{pct:.1f}%"


def _used_components(dec: Any) -> list:
    """Indices of a level's components that move something (those core's ``components`` lists)."""
    W, C = np.asarray(dec.W), np.asarray(dec.C)
    return [kk for kk in range(W.shape[1]) if np.any(C[kk] != 0) and np.any(W[:, kk] != 0)]


def _levels_text(levels: Sequence[int], n: int) -> str:
    if not levels:
        return "none"
    if list(levels) == list(range(1, n + 1)):
        return "all" if n > 1 else "1"
    return ", ".join(map(str, levels))


class StylePanel(QtWidgets.QWidget):
    """The dock's widget (see the module docstring).

    Signals
    -------
    carry_toggled(int, bool)
        The user ticked (True) or unticked basic motion ``level`` (1-based).
    level_selected(object, object)
        The user selected basic motion ``level`` (1-based) and component (0-based, None for the
        whole level), or nothing (None, None).
    """

    carry_toggled = QtCore.Signal(int, bool)
    level_selected = QtCore.Signal(object, object)

    def __init__(self, parent: QtWidgets.QWidget | None = None, defer: bool = False) -> None:
        super().__init__(parent)
        lay = self._layout = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(4, 4, 4, 4)
        self.summary = self._label("no result yet")
        self.exchange = self._label("")
        self.note = self._label("")
        self.note.setStyleSheet(_NOTE_STYLE)
        self.tree = QtWidgets.QTreeWidget()
        self.tree.setColumnCount(3)
        self.tree.setHeaderLabels(["basic motion", "share", "changes most"])
        for col, key in enumerate(("tick", "share", "features")):
            self.tree.headerItem().setToolTip(col, TIPS[key])
        self.tree.setRootIsDecorated(True)
        header = self.tree.header()
        header.setStretchLastSection(True)
        header.setSectionResizeMode(0, QtWidgets.QHeaderView.ResizeMode.ResizeToContents)
        header.setSectionResizeMode(1, QtWidgets.QHeaderView.ResizeMode.ResizeToContents)
        self.tree.setSizePolicy(QtWidgets.QSizePolicy.Policy.Ignored, QtWidgets.QSizePolicy.Policy.Fixed)
        self.tree.itemExpanded.connect(lambda _item: self._fit_tree())
        self.tree.itemCollapsed.connect(lambda _item: self._fit_tree())
        self.details = self._label("select a basic motion to light its bones on the synthesised skeleton")
        for w in (self.summary, self.exchange, self.note, self.tree, self.details):
            lay.addWidget(w)
        self.plot: Any = None
        # the legend as a line of text: inside a plot this small it covered the curves
        entries = [(ENERGY_COLOR, "●", "energy of B − A reproduced"),
                   (FEATURE_COLOR, "■", "median feature gap covered at alpha 1")]
        self.legend = self._label(" &nbsp; ".join(  # it wraps between the entries, not inside one
            f"<span style='color:rgb{c}'>{mark}</span>&nbsp;{text.replace(' ', '&nbsp;')}" for c, mark, text in entries))
        self.legend.setToolTip(TIPS["plot"])
        self.legend.hide()
        self._placeholder = self._label("k plot: loading...")
        lay.addWidget(self._placeholder)
        lay.addStretch(1)
        self.boxes: list = []  # one QCheckBox per basic motion, level 1 first
        self._block: dict | None = None
        self._levels_obj: Any = None
        self._used: list = []
        self.curve: vm.StyleCurve | None = None
        self._k: int | None = None
        self._said: str | None = None  # the cancellation note last put in the status bar
        self.worker: Any = None  # the k plot's Worker (install_style_panel)
        self.tree.currentItemChanged.connect(lambda item, _old: self._selected(item))
        if not defer:
            self.build()

    def _label(self, text: str) -> QtWidgets.QLabel:
        w = QtWidgets.QLabel(text)
        w.setWordWrap(True)
        w.setSizePolicy(QtWidgets.QSizePolicy.Policy.Ignored, QtWidgets.QSizePolicy.Policy.Preferred)
        return w

    def build(self) -> None:
        """Create the k plot (pyqtgraph; once: ``defer=True`` leaves it to this call or the first curve)."""
        if self.plot is not None:
            return
        import pyqtgraph as pg

        self.plot = pg.PlotWidget()
        self.plot.setMinimumHeight(120)
        self.plot.setMaximumHeight(240)
        self.plot.setToolTip(TIPS["plot"])
        self.plot.setTitle("share of the style gap covered against k", size="9pt")
        self.plot.setLabel("bottom", "k (sparse components per basic motion)")
        self.plot.setLabel("left", "% of A → B")
        self.plot.showGrid(x=True, y=True, alpha=0.15)
        for side in ("left", "bottom"):
            self.plot.getAxis(side).enableAutoSIPrefix(False)
        self.plot.getAxis("bottom").setTicks([[(k, str(k)) for k in vm.CURVE_KS]])
        self.plot.setXRange(0.7, max(vm.CURVE_KS) + 0.3, padding=0)
        self.energy_curve = self.plot.plot([], [], pen=pg.mkPen(ENERGY_COLOR, width=2), symbol="o", symbolSize=6,
                                           symbolBrush=ENERGY_COLOR)
        self.feature_curve = self.plot.plot([], [], pen=pg.mkPen(FEATURE_COLOR, width=2), symbol="s",
                                            symbolSize=6, symbolBrush=FEATURE_COLOR)
        self.k_line = pg.InfiniteLine(0, angle=90, pen=pg.mkPen((255, 255, 255), width=1,
                                                               style=QtCore.Qt.PenStyle.DashLine), movable=False)
        self.plot.addItem(self.k_line, ignoreBounds=True)
        self._layout.replaceWidget(self._placeholder, self.plot)
        self._layout.setStretchFactor(self.plot, 4)
        self._layout.insertWidget(self._layout.indexOf(self.plot), self.legend)
        self.legend.show()
        self.plot.show()
        self._placeholder.hide()
        self._placeholder.deleteLater()
        self.show_curve(self.curve, self._k)

    # -- the basic motions ---------------------------------------------------------------------
    def show_block(self, block: dict | None, params: Any, style: Any = None) -> None:
        """Show a result's ``style_components`` (None: the form has none) for its ``params``;
        ``style`` is the style's BasicMotions (for the components' indices). Only the ticks are
        redrawn when the decomposition is the one shown (an alpha change costs nothing here)."""
        self._k = int(params.k)
        self._show_k()
        if block is None:
            self._clear(f"The style panel explains the default synthesis (difference). This result uses "
                        f"'{params.synthesis}', which has no basic motions of the style.")
            return
        if block["levels"] is not self._levels_obj:
            self._levels_obj = block["levels"]
            self._used = [_used_components(d) for d in style.levels] if style is not None else []
            self._fill(block["levels"])
        self._block = block
        self._show_ticks(block, params)
        n = len(block["levels"])
        self.summary.setText(
            f"{n} basic motion{'s' * (n > 1)} of k = {params.k} sparse components hold "
            f"{100 * block['captured']:.1f}% of B − A; the result carries {_levels_text(block['carried'], n)} "
            f"({100 * block['captured_carried']:.1f}%).")
        self.summary.setToolTip("B's style is how B's walk differs from A's (B − A, in A's timing), split into "
                                "basic motions, each of k sparse components that move a few bones; the result is "
                                "A plus alpha times the ticked basic motions")
        self.note.setText(block.get("note") or "")
        self.note.setVisible(bool(block.get("cancelling")))

    def _clear(self, text: str) -> None:
        blocked = self.tree.blockSignals(True)
        self.tree.clear()
        self.tree.blockSignals(blocked)
        self.boxes, self._block, self._levels_obj = [], None, None
        self.summary.setText(text)
        for w in (self.exchange, self.note):
            w.setText("")
            w.hide()

    def _fill(self, levels: list) -> None:
        blocked = self.tree.blockSignals(True)
        self.tree.clear()
        self.boxes = []
        for row in levels:
            i = int(row["level"])
            item = QtWidgets.QTreeWidgetItem(self.tree, ["", share_text(row["energy_share"]),
                                                         features_text(row["feature_shares"])])
            item.setData(0, QtCore.Qt.ItemDataRole.UserRole, (i, None))
            item.setToolTip(1, TIPS["share"])
            item.setToolTip(2, "alone at alpha = 1 it covers: " + (features_text(row["feature_shares"], None) or
                                                                   "no feature where A and B differ"))
            box = QtWidgets.QCheckBox(str(i))
            box.setToolTip(TIPS["tick"])
            box.toggled.connect(lambda on, level=i: self.carry_toggled.emit(level, bool(on)))
            self.tree.setItemWidget(item, 0, box)
            self.boxes.append(box)
            used = self._used[i - 1] if i - 1 < len(self._used) else []
            for j, comp in enumerate(row["components"]):
                kk = used[j] if len(used) == len(row["components"]) else None
                child = QtWidgets.QTreeWidgetItem(item, [f"component {j + 1}", share_text(comp["energy_share"]),
                                                         bones_text(comp["joints"], short=True)])
                child.setData(0, QtCore.Qt.ItemDataRole.UserRole, (i, kk))
                child.setToolTip(2, f"{bones_text(comp['joints'])}: {TIPS['bones']}")
        self.tree.blockSignals(blocked)
        self._fit_tree()

    def _fit_tree(self) -> None:
        """The list as tall as its rows shown (up to 12): the k plot under it keeps the rest."""
        rows, it = 0, QtWidgets.QTreeWidgetItemIterator(self.tree)
        while it.value() is not None:
            item = it.value()
            parent = item.parent()
            rows += parent is None or parent.isExpanded()
            it += 1
        row_h = max(self.tree.sizeHintForRow(0), self.fontMetrics().height() + 4)
        self.tree.setFixedHeight(min(max(rows, 3), 12) * row_h + self.tree.header().sizeHint().height() + 6)

    def _show_ticks(self, block: dict, params: Any) -> None:
        carried = set(block["carried"])
        exchange = params.mode == "exchange"
        for i, box in enumerate(self.boxes, start=1):
            blocked = box.blockSignals(True)
            box.setChecked(i in carried)
            box.setEnabled(not exchange)
            box.blockSignals(blocked)
        self.exchange.setText(f"Exchange mode: the result is A plus alpha times basic motion {params.level} alone, "
                              "one case of the ticks below. Switch the mode to blend to choose which ones it carries."
                              if exchange else "")
        self.exchange.setVisible(exchange)

    # -- selection (the model's inspector state lights the joints) -----------------------------
    def _selected(self, item: Any) -> None:
        level, comp = (None, None) if item is None else item.data(0, QtCore.Qt.ItemDataRole.UserRole)
        self._describe(level, comp)
        self.level_selected.emit(level, comp)

    def _describe(self, level: int | None, comp: int | None) -> None:
        block = self._block
        if block is None or level is None or level > len(block["levels"]):
            self.details.setText("select a basic motion to light its bones on the synthesised skeleton")
            return
        row = block["levels"][level - 1]
        feats = features_text(row["feature_shares"], None)
        text = f"Basic motion {level} moves {bones_text(row['joints']) or 'nothing'}."
        if feats:
            text += f" Alone at alpha 1 it covers: {feats}."
        used = self._used[level - 1] if level - 1 < len(self._used) else []
        if comp is not None and comp in used:
            c = row["components"][used.index(comp)]
            text = (f"Component {used.index(comp) + 1} of basic motion {level} ({100 * c['energy_share']:.1f}% of "
                    f"the style's energy) moves {bones_text(c['joints'])}.")
        self.details.setText(text)

    def select(self, level: int | None, component: int | None = None) -> None:
        """Show ``level`` (1-based; None: nothing) and ``component`` as selected, without emitting."""
        target = None
        for i in range(self.tree.topLevelItemCount()):
            top = self.tree.topLevelItem(i)
            if top is None:
                continue
            for item in [top] + [top.child(j) for j in range(top.childCount())]:
                if item is not None and item.data(0, QtCore.Qt.ItemDataRole.UserRole) == (level, component):
                    target = item
        blocked = self.tree.blockSignals(True)
        self.tree.setCurrentItem(target)  # type: ignore[arg-type]
        if target is None:
            self.tree.clearSelection()
        self.tree.blockSignals(blocked)
        self._describe(level, component)

    # -- the k plot ------------------------------------------------------------------------------
    def show_curve(self, curve: vm.StyleCurve | None, k: int | None = None) -> None:
        """Draw the k plot (None clears it) and mark ``k`` (default the last shown)."""
        self.curve = curve
        self._k = self._k if k is None else int(k)
        if self.plot is None:
            if curve is not None:
                self.build()  # the deferred start-up's plot, built with its first curve
            return
        if curve is None:
            self.energy_curve.setData([], [])
            self.feature_curve.setData([], [])
        else:
            ks = np.asarray(curve.ks, dtype=float)
            self.energy_curve.setData(ks, 100 * np.asarray(curve.captured, dtype=float))
            med = [np.nan if v is None else 100 * v for v in curve.median_share]
            self.feature_curve.setData(ks, np.asarray(med, dtype=float), connect="finite")
            # from a round number under the lowest point: the curves' flattening is what to see
            low = float(np.nanmin([*med, 100 * min(curve.captured)]))
            self.plot.setYRange(10 * np.floor(min(low - 3, 90) / 10), 105, padding=0)
        self._show_k()

    def _show_k(self) -> None:
        if self.plot is None:
            return
        k = self._k
        on_plot = k is not None and k in vm.CURVE_KS
        self.k_line.setVisible(on_plot)
        if on_plot:
            self.k_line.setValue(k)
        off = "" if on_plot or k is None else f"  (k = {k} is past the plot)"
        if self.curve is None and self._block is not None:
            off = "  (computing...)"
        self.plot.setTitle(f"share of the style gap covered against k{off}", size="9pt")


# -- wiring into the window (kept here: main_window.py stays wiring of one line) ----------------
def install_style_panel(w: Any) -> StylePanel:
    """Add the panel's dock to window ``w`` beside the right-hand docks, its View menu entry, the
    k plot's worker, and connect it to the model. Returns the panel."""
    from motionviewer.gui.workers import Worker

    from motionviewer.gui.controls import in_scroll_area

    panel = StylePanel(defer=w.defer_plots)
    w.style_panel_dock = dock = QtWidgets.QDockWidget(TITLE, w)
    dock.setObjectName(TITLE.replace(" ", "_"))  # the window's saved state finds it by this name
    dock.setWidget(in_scroll_area(panel, 0))  # scrolled rather than squeezed: at 1280 x 720 its labels overlapped the list
    w.addDockWidget(QtCore.Qt.DockWidgetArea.RightDockWidgetArea, dock)
    w.tabifyDockWidget(w.style_dock, dock)
    w.metrics_dock.raise_()
    _add_view_action(w, dock)
    m = w.model
    panel.worker = worker = Worker(w)
    m.background = lambda job: worker.submit(job)
    worker.finished.connect(lambda _generation, made: m.style_curve_done(made))
    worker.failed.connect(lambda _generation, message: m.style_curve_failed(message))
    m.subscribe(lambda e: _on_result(w, panel, e), vm.ResultReady)
    m.subscribe(lambda e: panel.show_curve(e.curve), vm.StyleCurveReady)
    m.subscribe(lambda e: panel.select(*_lit(e.state)), vm.InspectorChanged)
    m.subscribe(lambda e: panel.show_curve(None), vm.PairOpened)
    m.subscribe(lambda e: _relight(w), vm.OptionsChanged)
    panel.carry_toggled.connect(m.set_carry)
    panel.level_selected.connect(lambda level, comp: _light(w, level, comp))
    return panel


def _add_view_action(w: Any, dock: QtWidgets.QDockWidget) -> None:
    """The dock's entry in the View menu, after the style meter's (a closed dock comes back there)."""
    after = w.style_dock.toggleViewAction()
    for top in w.menuBar().actions():
        menu = top.menu()
        if menu is not None and after in menu.actions():
            actions = menu.actions()
            i = actions.index(after)
            menu.insertAction(actions[i + 1] if i + 1 < len(actions) else None, dock.toggleViewAction())
            return
    log.debug("no View menu to list the style panel in")


def _lit(state: Any) -> tuple:
    """The (level, component) the inspector lights on the result, or (None, None)."""
    return (state.level, state.component) if state.enabled and state.clip == "style" else (None, None)


def _light(w: Any, level: int | None, component: int | None) -> None:
    m = w.model
    if level is None:
        if m.inspector.clip == "style":
            m.set_inspector(enabled=False)
        return
    m.set_inspector(enabled=True, clip="style", level=int(level), component=component)


def _relight(w: Any) -> None:
    """The style's bones lit again once the distance colouring is turned off (it gave the result
    its layer's colours back)."""
    from motionviewer.gui.inspector import colour_skeletons

    sel = w.inspector.selection()
    if sel is not None and sel[0] == "style":
        colour_skeletons(w.inspector, w.views)
        w.render_all()


def _on_result(w: Any, panel: StylePanel, e: Any) -> None:
    r = e.result
    block = r.metrics.get("style_components")
    style = w.model.style_basic_motions() if block is not None else None
    w.inspector.set_style(style)  # a change of synthesis form is no new decomposition
    panel.show_block(block, r.params, style)
    panel.select(*_lit(w.model.inspector))
    note = block.get("note") if block else None
    if note and note != getattr(panel, "_said", None):
        w.statusBar().showMessage(note[:1].upper() + note[1:], 15000)
    panel._said = note
