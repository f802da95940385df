"""motionviewer: explore motion style by sparse coding decomposition.

Importing the package is cheap: it pulls in nothing heavy (no numpy, Qt or VTK) so that
``motionviewer --help`` starts fast. The library lives in :mod:`motionviewer.core`.
"""

__version__ = "0.1.0"
