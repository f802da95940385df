"""The desktop viewer (qtpy + pyvistaqt + pyqtgraph). Draws what :mod:`motionviewer.core` computes.

Modules: :mod:`~motionviewer.gui.app` (``run_viewer``), :mod:`~motionviewer.gui.main_window`,
:mod:`~motionviewer.gui.controls`, :mod:`~motionviewer.gui.skeleton_view`,
:mod:`~motionviewer.gui.alignment_plot`, :mod:`~motionviewer.gui.playback`,
:mod:`~motionviewer.gui.inspector`, :mod:`~motionviewer.gui.workers`. Importing this package
imports no Qt; the modules do.
"""
