"""Build of the three compiled kernels (everything else is in pyproject.toml).

- ``motionviewer.core._dtw``: the exact DTW by anti-diagonals (``core/dtw_kernel.py`` calls it);
- ``motionviewer.core._sparse``: the decomposition's exact component step and the exact solver's
  iterations around it (``core/decomposition.py``);
- ``motionviewer.core._plant``: the footskate clean-up's pentadiagonal solve
  (``core/contacts.py: solve_pentadiagonal``), on every alpha change.

``optional=True``: where no C compiler is found the install still succeeds and all fall back to
their numpy paths (same results, slower; :func:`motionviewer.core.dtw_kernel.available` and
:func:`motionviewer.core.kernels.missing` say which runs, and ``synth``, ``batch`` and the viewer
say it once when the slow path runs).

The C is C99 and builds with GCC, Clang and MSVC (``core/_portable.h``); the optimisation flag is
chosen per compiler, as MSVC has no ``-O3`` (it would warn and build unoptimised). The wheels for
manylinux, macOS and Windows are built by cibuildwheel ([tool.cibuildwheel] in pyproject.toml).
"""

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

_FLAGS = {"msvc": ["/O2"]}  # every other compiler setuptools drives (unix, mingw32) takes -O3


class _BuildExt(build_ext):
    """``build_ext`` with the optimisation flag of the compiler that runs."""

    def build_extensions(self) -> None:
        flags = _FLAGS.get(self.compiler.compiler_type, ["-O3"])
        for ext in self.extensions:
            ext.extra_compile_args = flags
        super().build_extensions()


def _kernel(name: str) -> Extension:
    return Extension(f"motionviewer.core.{name}", [f"motionviewer/core/{name}.c"], optional=True,
                     depends=["motionviewer/core/_portable.h"])


setup(ext_modules=[_kernel("_dtw"), _kernel("_sparse"), _kernel("_plant")], cmdclass={"build_ext": _BuildExt})
