"""Taking results out of motionviewer beyond the motion files of :mod:`motionviewer.core.io`:
videos of skeletons side by side (:mod:`motionviewer.export.video`).

Outside :mod:`motionviewer.core` because it renders (PyVista, through
:mod:`motionviewer.render`) and encodes (imageio with the ffmpeg that imageio-ffmpeg ships).
"""
