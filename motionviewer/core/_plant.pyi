"""Types of the compiled pentadiagonal solver (``_plant.c``, built by setup.py), for type checkers."""

def penta(*args: object) -> None:
    """``penta(d0, o1, o2, b, D, l1, l2, n, r)``: solve in place (numpy arrays as buffers, sizes
    as :func:`motionviewer.core.contacts.solve_pentadiagonal` makes them)."""
