"""Which compiled kernels are built, and the one line that says so when they are not.

``pip install`` compiles three C kernels where it finds a C compiler (``setup.py``): the exact DTW
(``core/_dtw.c``), the decomposition's exact component step and solver loop (``core/_sparse.c``)
and the foot planting's pentadiagonal solve (``core/_plant.c``). Without them the install still succeeds and the numpy paths run, with the
same results but slower (README, "Install": the measured figure). That fallback used to show only
under ``pip -v``, so a user could run many times slower without knowing; :func:`slow_path_notice`
is the one line the command line (``synth``, ``batch`` ...) prints on stderr and the viewer shows
in its status bar, once.
"""

from __future__ import annotations

import importlib

__all__ = ["KERNELS", "missing", "slow_path_notice", "HOW_TO_BUILD", "SLOWDOWN"]

#: the compiled modules of motionviewer.core and what runs in their place when one is not built
KERNELS = {"_dtw": "DTW", "_sparse": "decomposition", "_plant": "foot planting"}

#: how to get the compiled kernels (one clause, for the notice)
HOW_TO_BUILD = ("install a C compiler (gcc or clang with the Python headers, or MSVC) and reinstall: "
                "pip install --force-reinstall --no-deps motionviewer (or . in a clone)")

#: what the fallback costs, measured (README, "Install"): ``synth`` on two Bandai walks at the
#: default parameters (the difference synthesis, k = 4, f = 0.4, 7 levels), the total synth reports,
#: median of three paired runs, 532 ms against 145 ms (its decomposition stage 346-482 ms against
#: 27-46 ms); at the old defaults (f = 0.1, one level) it was 2.3x
SLOWDOWN = "3.7x"

_missing: tuple[str, ...] | None = None


def missing() -> tuple[str, ...]:
    """The compiled kernels that are not importable, e.g. ``("_dtw", "_sparse")``; empty when all are built.

    Returns
    -------
    names : tuple of str
        Module names under ``motionviewer.core`` (keys of :data:`KERNELS`), in that order.
    """
    global _missing
    if _missing is None:
        found = []
        for name in KERNELS:
            try:
                importlib.import_module(f"motionviewer.core.{name}")
            except ImportError:
                found.append(name)
        _missing = tuple(found)
    return _missing


def slow_path_notice() -> str | None:
    """One line saying that the numpy fallback runs and how to get the compiled kernels, or ``None``.

    Returns
    -------
    notice : str or None
        ``None`` when every kernel is built.
    """
    names = missing()
    if not names:
        return None
    what = " and ".join(KERNELS[n] for n in names)
    return (f"the compiled kernels are not built ({', '.join(names)}): the slower numpy path runs for {what} "
            f"(same results; synth {SLOWDOWN} as long at the defaults, more at a larger f); for the fast path "
            f"{HOW_TO_BUILD}")
