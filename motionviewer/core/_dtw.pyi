"""Types of the compiled DTW kernel (``_dtw.c``, built by setup.py), for type checkers: mypy
cannot read a C extension, and the kernel may not be built where the checker runs."""

def run(*args: object) -> tuple[float, int, int]:
    """``run(aT, bR, n, m, d, ilo, ihi, off, open_end, buf, cbuf, dirs or None, path or None)``
    -> ``(cost, jend, steps)``: buffers (numpy arrays) and sizes as :func:`dtw_kernel._prepare`
    makes them. The arguments are left loose here: numpy arrays are buffers, but typeshed says so
    only from Python 3.12 on."""
