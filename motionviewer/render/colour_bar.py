"""A drawn colour bar for joints coloured by a value (the result's distance from A or B, in mm).

VTK's ``vtkScalarBarActor`` over a lookup table that holds the same ramp as
:func:`motionviewer.render.skeleton.values_to_rgb` (the colouring's own map of
:data:`~motionviewer.render.skeleton.CMAPS`), so the bar's colours are the joints'. It is
a 2D actor of one renderer (one viewport of the grid, or of an off-screen plotter) and is
updated in place: a new range (alpha moved) re-labels it without rebuilding anything.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from motionviewer.render.skeleton import values_to_rgb

__all__ = ["ColourBar"]


class ColourBar:
    """A vertical colour bar at the right edge of ``renderer``, hidden until :meth:`show`.

    Parameters
    ----------
    renderer : vtkRenderer (a pyvista Renderer)
    font_size : int
        Label size in pixels (the title one more); fixed, not scaled with the bar, so that the bar
        reads the same in a small viewport.
    """

    def __init__(self, renderer: Any, font_size: int = 12) -> None:
        import vtk

        self.lut = vtk.vtkLookupTable()
        self.cmap = ""
        self._fill("energy")
        bar = vtk.vtkScalarBarActor()
        bar.SetLookupTable(self.lut)
        bar.SetOrientationToVertical()
        bar.SetPosition(0.84, 0.12)  # normalised viewport coordinates of the lower-left corner
        bar.SetPosition2(0.14, 0.5)
        bar.SetBarRatio(0.3)
        bar.SetUnconstrainedFontSize(True)
        bar.SetTextPositionToPrecedeScalarBar()  # labels left of the bar: the right edge stays clear
        for prop, size in ((bar.GetLabelTextProperty(), font_size), (bar.GetTitleTextProperty(), font_size + 1)):
            prop.SetColor(1.0, 1.0, 1.0)
            prop.SetFontSize(size)
            prop.SetBold(False)
            prop.SetItalic(False)
            prop.SetShadow(False)
        bar.SetLabelFormat("%.4g")
        bar.SetVisibility(False)
        renderer.AddViewProp(bar)
        self.actor = bar
        self.renderer = renderer
        self.clim: tuple | None = None
        self.title = ""

    def _fill(self, cmap: str) -> None:
        if cmap == self.cmap:
            return
        n = 256
        self.lut.SetNumberOfTableValues(n)
        rgb = values_to_rgb(np.linspace(0.0, 1.0, n), cmap=cmap, clim=(0.0, 1.0)) / 255.0
        for i, (r, g, b) in enumerate(rgb):
            self.lut.SetTableValue(i, float(r), float(g), float(b), 1.0)
        self.lut.SetTableRange(0.0, 1.0)
        self.lut.Modified()
        self.cmap = cmap

    def show(self, title: str, clim: tuple, step: float | None = None, cmap: str = "energy") -> None:
        """Show the bar over ``clim`` (low, high) with ``title`` in colour map ``cmap``; labels every
        ``step`` (from the low end) when given, else five."""
        self._fill(cmap)
        lo, hi = float(clim[0]), float(clim[1])
        self.lut.SetTableRange(lo, hi if hi > lo else lo + 1.0)
        n = 5 if not step else int(round((hi - lo) / float(step))) + 1
        self.actor.SetNumberOfLabels(max(2, min(n, 11)))
        self.actor.SetTitle(str(title))
        self.actor.SetVisibility(True)
        self.clim, self.title = (lo, hi), str(title)

    def hide(self) -> None:
        self.actor.SetVisibility(False)
        self.clim = None

    @property
    def visible(self) -> bool:
        return bool(self.actor.GetVisibility())

    def labels(self) -> list:
        """The label values drawn, low to high (what the bar says, for tests and captions)."""
        if self.clim is None:
            return []
        n = self.actor.GetNumberOfLabels()
        return list(np.linspace(self.clim[0], self.clim[1], n))

    def remove(self) -> None:
        self.renderer.RemoveViewProp(self.actor)
