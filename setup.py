"""Build of the one compiled module, the exact DTW kernel (everything else is in pyproject.toml).

``optional=True``: where no C compiler is found the install still succeeds and DTW falls back to
the numpy oracle (same paths, slower; :func:`motionviewer.core.dtw_kernel.available` says which).
"""

from setuptools import Extension, setup

setup(ext_modules=[Extension("motionviewer.core._dtw", ["motionviewer/core/_dtw.c"], optional=True,
                             extra_compile_args=["-O3"]),
                   Extension("motionviewer.core._sparse", ["motionviewer/core/_sparse.c"], optional=True,
                             extra_compile_args=["-O3"]),
                   Extension("motionviewer.core._plant", ["motionviewer/core/_plant.c"], optional=True,
                             extra_compile_args=["-O3"])])
