"""The core stays light: importing and running it pulls in no GUI or plotting module."""

import subprocess
import sys

HEAVY = ("qtpy", "PySide6", "pyvista", "pyvistaqt", "vtk", "matplotlib", "pyqtgraph")


def test_core_pipeline_imports_nothing_heavy(tmp_path):
    code = (
        "import sys, numpy as np\n"
        "from motionviewer.core.pipeline import Session, Params\n"
        "from motionviewer.core.dtw import align\n"
        "align(np.sin(np.arange(50) / 5), np.sin(np.arange(60) / 6))\n"
        f"bad = [m for m in {HEAVY!r} if m in sys.modules]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_package_import_is_cheap():
    code = "import sys, motionviewer, motionviewer.cli; print('numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
