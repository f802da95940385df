"""BLAS threads: one for the whole process, set as cheaply as the process allows.

The matrices of this method are small, and two BLAS threads make them slower and erratic on this
kind of machine (DESIGN.md), so :func:`limit_blas_threads` limits every BLAS library loaded so far
to one thread, once, with threadpoolctl; a :class:`~motionviewer.core.pipeline.Session` calls it.

That limit comes after the libraries have started: OpenBLAS starts its worker threads when it is
loaded (with numpy, and again with scipy.linalg, which ships its own copy), and they spin for a
while waiting for work, about 170 ms of CPU on every start here and a core held on a 2-core
machine (benchmarks/startup_cli.py's two floors: ``python -c "import numpy, scipy.linalg"`` takes
0.41-0.57 s of CPU for 0.29-0.42 s of wall time; with ``OPENBLAS_NUM_THREADS=1`` its CPU time is
its wall time, 0.27-0.33 s). The command line calls
:func:`one_thread_at_load` before it imports numpy, so the libraries start with one thread instead;
:func:`limit_blas_threads` then still applies threadpoolctl's limit (whatever a library made of the
variable). The variables stay set for the rest of the process: scipy's own OpenBLAS loads only
when a stage first imports scipy (a 120 fps clip's resampling, the IHT step), often after that
limit, and reads them then; without them it started two threads there and made `synth` on two
CMU takes 0.3 s slower. The command line's only child processes are its own workers (joblib, Dask),
which limit their BLAS to one thread anyway, and Xvfb.

This module imports nothing heavy (no numpy): the command line imports it before numpy.
"""

from __future__ import annotations

import logging
import os
import sys

__all__ = ["BLAS_THREAD_VARIABLES", "one_thread_at_load", "limit_blas_threads", "limit_new_libraries"]

log = logging.getLogger(__name__)

#: what the BLAS builds numpy and scipy ship with read when they load: OpenBLAS (the wheels),
#: MKL (conda), BLIS, Accelerate. Not OMP_NUM_THREADS: that would limit OpenMP code outside BLAS
#: too, which threadpoolctl's ``user_api="blas"`` leaves alone.
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")

_blas_limited = False


def one_thread_at_load() -> bool:
    """Have the BLAS libraries start with one thread: set :data:`BLAS_THREAD_VARIABLES` to 1.

    Only before numpy and scipy are imported (a library reads the variable when it loads), and
    only the variables the environment does not set already (the user's value is kept; the
    :func:`limit_blas_threads` that follows limits the threads as before).

    Returns
    -------
    bool
        Whether the variables were set (False once numpy or scipy is imported).
    """
    if "numpy" in sys.modules or "scipy" in sys.modules:
        return False
    for name in BLAS_THREAD_VARIABLES:
        if name not in os.environ:
            os.environ[name] = "1"
    return True


def _limit_loaded_libraries() -> None:
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1, user_api="blas")
    except Exception:  # pragma: no cover - threadpoolctl is a dependency; never fail over a speed tweak
        log.debug("could not limit BLAS threads", exc_info=True)


def limit_blas_threads() -> None:
    """Limit BLAS to one thread for the whole process (once): every library loaded so far."""
    global _blas_limited
    if _blas_limited:
        return
    _limit_loaded_libraries()
    _blas_limited = True


def limit_new_libraries() -> None:
    """Apply the one-thread limit again, for BLAS libraries loaded since :func:`limit_blas_threads`.

    A module that imports scipy.linalg only when it first needs it (the decomposition's IHT and
    non-negative steps) calls this then: scipy ships its own OpenBLAS, which the first limit did
    not see. Nothing happens where no limit was asked for.
    """
    if _blas_limited:
        _limit_loaded_libraries()
