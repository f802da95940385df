"""The viewer's exports: screenshots (PNG), the synthesised motion (BVH, npz, CSV) and videos.

:class:`Exports` holds the dialogs and the writers; the main window owns one and calls it from
the File menu. Nothing partial is ever left behind: every writer is atomic.
"""

from __future__ import annotations

import os
from typing import Any, Sequence

import numpy as np
from qtpy import QtCore, QtGui, QtWidgets

from motionviewer.core.errors import MotionViewerError, ParameterError
from motionviewer.viewer import VIEW_NAMES

__all__ = ["Exports", "qimage_to_rgb"]


def qimage_to_rgb(image: QtGui.QImage) -> np.ndarray:
    """A QImage as an (height, width, 3) uint8 array."""
    img = image.convertToFormat(QtGui.QImage.Format.Format_RGB888)
    w, h, bpl = img.width(), img.height(), img.bytesPerLine()
    buf = np.frombuffer(img.constBits(), dtype=np.uint8, count=bpl * h).reshape(h, bpl)
    return buf[:, : 3 * w].reshape(h, w, 3).copy()


class Exports:
    """Screenshots and exports of a :class:`~motionviewer.gui.main_window.MainWindow`.

    Parameters
    ----------
    window : MainWindow
        Gives the model (``window.model``), the views, the clock, the settings and the status bar.
    """

    def __init__(self, window: Any) -> None:
        self.window = window
        #: the video export's progress dialog while it runs (tests reach it here)
        self.dialog: QtWidgets.QProgressDialog | None = None

    # -- helpers -----------------------------------------------------------------------------
        #: the export dialog's last choices (unit, axes, stretch), offered again next time
        self.options: dict[str, Any] = dict(EXPORT_DEFAULTS)

    def _start_dir(self) -> str:
        return self.window.settings.value("last_dir", "", type=str) or os.getcwd()

    def _save_path(self, title, default_name, filters):
        start = os.path.join(self._start_dir(), default_name)
        return QtWidgets.QFileDialog.getSaveFileName(self.window, title, start, filters)

    def _status(self, text: str) -> None:
        self.window.statusBar().showMessage(text, 5000)

    def _result_or_error(self, what):
        result = self.window.model.result
        if result is None:
            self.window.show_error(f"Cannot export {what}", "there is no synthesised motion yet (open two clips first)")
        return result

    # -- screenshots -------------------------------------------------------------------------
    def screenshot_dialog(self, what: str = "window") -> None:
        start = os.path.join(self._start_dir(), f"motionviewer-{what}.png")
        path, _ = QtWidgets.QFileDialog.getSaveFileName(self.window, "Save screenshot", start, "PNG image (*.png)")
        if not path:
            return
        if not path.lower().endswith(".png"):
            path += ".png"
        try:
            self.save_screenshot(path, what)
        except (MotionViewerError, OSError) as exc:
            self.window.show_error("Cannot save screenshot", str(exc))
        else:
            self._status(f"saved {path}")

    def save_screenshot(self, path: str | os.PathLike[str], what: str = "window") -> np.ndarray:
        """Write a PNG (atomically) of the whole window or one viewport; returns the RGB image.

        Parameters
        ----------
        path : str or path-like
        what : {"window", "a", "b", "synth", "plot"}

        Returns
        -------
        ndarray of uint8, shape (height, width, 3)
        """
        from motionviewer.render import write_png

        w = self.window
        if what not in ("window", "plot") + VIEW_NAMES:
            raise ParameterError(f"viewport must be one of window, a, b, synth, plot; got {what!r}")
        suffix = os.path.splitext(os.fspath(path))[1].lower()
        if suffix != ".png":  # a PNG under another name would mislead whatever opens it
            raise ParameterError(f"screenshots are PNG images: name the file .png, got {suffix or 'no suffix'!r}")
        folder = os.path.dirname(os.path.abspath(os.fspath(path)))
        if not os.path.isdir(folder):
            raise MotionViewerError(f"folder does not exist: {folder}")
        if what in VIEW_NAMES:
            img = w.views[what].screenshot()
        else:
            w.render_all()
            QtWidgets.QApplication.processEvents()
            img = qimage_to_rgb((w if what == "window" else w.plot).grab().toImage())
        write_png(path, img)
        return img

    # -- motion ------------------------------------------------------------------------------
    def export_motion_dialog(self) -> None:
        if self._result_or_error("the motion") is None:
            return
        path, chosen = self._save_path("Export synthesised motion", "synthesised.bvh",
                                       "BVH (*.bvh);;glTF binary (*.glb);;NumPy positions (*.npz);;CSV positions (*.csv)")
        if not path:
            return
        if not os.path.splitext(path)[1]:
            path += "." + ("npz" if "npz" in chosen else "csv" if "csv" in chosen else "glb" if "glb" in chosen else "bvh")
        dialog = ExportOptions(self.window, os.path.splitext(path)[1].lower(), self.options)
        if dialog.exec() != QtWidgets.QDialog.DialogCode.Accepted:
            return
        self.options = dialog.values()
        try:
            self.export_motion(path, **self.options)
        except (MotionViewerError, OSError) as exc:
            self.window.show_error("Cannot export the motion", str(exc))
        else:
            self._status(f"saved {path} (+ {os.path.basename(path)}.json)")

    def export_motion(self, path: str | os.PathLike[str], unit: str = "m", up: str = "y", forward: str = "+z",
                      stretch: bool = False) -> str:
        """Write the current synthesised motion (.bvh, .glb, .npz or .csv) and its JSON sidecar, atomically.

        ``unit``, ``up``, ``forward`` and ``stretch`` are those of ``synth --out`` (metres, Y up,
        facing +Z and rotations only by default, the same everywhere; see
        :mod:`motionviewer.core.io.axes`). The sidecar holds every parameter and metric and both
        inputs, so ``motionviewer synth --params <path>.json`` reproduces the file.
        """
        from motionviewer.core.io.export import result_record, save_motion

        model = self.window.model
        if model.result is None:
            raise MotionViewerError("there is no synthesised motion yet")
        rec = result_record(model.result, {"a": model.specs.get("a"), "b": model.specs.get("b")})
        return save_motion(model.result.motion, path, sidecar=rec, unit=unit, up=up, forward=forward,
                           stretch=stretch)

    # -- video -------------------------------------------------------------------------------
    def export_video_dialog(self) -> None:
        if self._result_or_error("a video") is None:
            return
        path, chosen = self._save_path("Export video", "motionviewer.mp4", "MP4 video (*.mp4);;GIF animation (*.gif)")
        if not path:
            return
        if not os.path.splitext(path)[1]:
            path += ".gif" if "gif" in chosen else ".mp4"
        self.export_video(path)

    def export_video(self, path: str | os.PathLike[str], size: tuple = (1200, 450), fps: float | None = None,
                     frames: Sequence[int] | None = None) -> bool:
        """Render A, B and the result side by side into ``path`` (.mp4/.gif) with a cancellable
        progress dialog. Returns True when written; False when cancelled or failed (a dialog says
        why). Nothing partial is ever left: the writer is atomic.

        Rendering runs on the GUI thread (VTK off-screen rendering next to the live viewports is
        not safe from a worker thread); the progress callback keeps the window responsive.
        """
        from motionviewer.export.video import ExportCancelled, synthesis_video

        w = self.window
        result = w.model.result
        if result is None:
            w.show_error("Cannot export a video", "there is no synthesised motion yet")
            return False
        w.clock.pause()
        dialog = QtWidgets.QProgressDialog("Rendering video...", "Cancel", 0, 100, w)
        dialog.setWindowTitle("Export video")
        dialog.setWindowModality(QtCore.Qt.WindowModality.WindowModal)
        dialog.setMinimumDuration(0)
        self.dialog = dialog

        def progress(done, total):
            dialog.setMaximum(max(total, 1))
            dialog.setValue(done)
            QtWidgets.QApplication.processEvents()
            return not dialog.wasCanceled()

        try:
            info = synthesis_video(path, result, size=size, fps=fps, frames=frames, progress=progress)
        except ExportCancelled:
            self._status("video export cancelled; nothing written")
            return False
        except (MotionViewerError, OSError) as exc:
            w.show_error("Cannot export the video", str(exc))
            return False
        finally:
            dialog.reset()
            dialog.close()
            w.render_all()
        self._status(f"saved {path} ({info['n_frames']} frames)")
        return True


#: what the export options default to: the command line's defaults (motionviewer.core.io.axes)
EXPORT_DEFAULTS = {"unit": "m", "up": "y", "forward": "+z", "stretch": False}
_FORWARDS = ("+z", "-z", "+x", "-x", "+y", "-y")


class ExportOptions(QtWidgets.QDialog):
    """Unit, up axis, forward axis and (BVH) stretch channels for a motion export.

    Parameters
    ----------
    parent : QWidget
    suffix : str
        The file's suffix (``.bvh``, ``.glb``, ``.npz``, ``.csv``): glTF is metres, Y up, facing +Z
        by its specification, so those are fixed there; stretch channels are BVH's only.
    values : dict
        The choices to start from (``unit``, ``up``, ``forward``, ``stretch``).
    """

    def __init__(self, parent: QtWidgets.QWidget | None, suffix: str, values: dict) -> None:
        super().__init__(parent)
        self.setWindowTitle("Export options")
        form = QtWidgets.QFormLayout(self)
        self.unit = self._combo(("m", "cm", "mm"), values.get("unit", "m"),
                                "file unit: metres suit Blender, glTF, Unity and three.js")
        self.up = self._combo(("y", "z"), values.get("up", "y"), "the file's up axis (Blender and Unreal use Z)")
        self.forward = self._combo(_FORWARDS, values.get("forward", "+z"), "the axis the figure faces in the file")
        self.stretch = QtWidgets.QCheckBox("per-joint position channels (exact positions; many readers refuse them)")
        self.stretch.setChecked(bool(values.get("stretch", False)))
        # the forward axis must be across the up axis: Z up (Blender, Unreal) faces -Y by default
        self.up.currentTextChanged.connect(self._on_up)
        glb, bvh = suffix == ".glb", suffix == ".bvh"
        for w in (self.unit, self.up, self.forward):
            w.setEnabled(not glb)
        self.stretch.setEnabled(bvh)
        form.addRow("unit", self.unit)
        form.addRow("up axis", self.up)
        form.addRow("facing", self.forward)
        form.addRow("", self.stretch)
        buttons = QtWidgets.QDialogButtonBox(QtWidgets.QDialogButtonBox.StandardButton.Ok
                                             | QtWidgets.QDialogButtonBox.StandardButton.Cancel)
        buttons.accepted.connect(self.accept)
        buttons.rejected.connect(self.reject)
        form.addRow(buttons)

    def _on_up(self, up: str) -> None:
        if self.forward.currentText().lstrip("+-") == up:
            self.forward.setCurrentText("-y" if up == "z" else "+z")

    @staticmethod
    def _combo(choices, current, tip):
        box = QtWidgets.QComboBox()
        box.addItems(list(choices))
        box.setCurrentText(current if current in choices else choices[0])
        box.setToolTip(tip)
        return box

    def values(self) -> dict:
        """The choices, as ``export_motion``'s keyword arguments."""
        out = {"unit": self.unit.currentText(), "up": self.up.currentText(), "forward": self.forward.currentText(),
               "stretch": self.stretch.isChecked() and self.stretch.isEnabled()}
        if not self.unit.isEnabled():  # glTF: metres, Y up, facing +Z by its specification
            out.update(unit="m", up="y", forward="+z")
        return out
