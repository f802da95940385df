"""Types of the compiled pentadiagonal solver (``_plant.c``, built by setup.py), for type checkers."""

def legs(*args: object) -> None:
    """``legs(pos, F, N, hip, knee, ankle, toe or -1, ankle_targets, toe_targets, l_thigh, l_shank, l_foot,
    floor_ankle, floor_toe, negligible)``: one leg of :func:`motionviewer.core.contacts.plant_feet`, in place."""

def penta(*args: object) -> None:
    """``penta(d0, o1, o2, b, D, l1, l2, n, r)``: solve in place (numpy arrays as buffers, sizes
    as :func:`motionviewer.core.contacts.solve_pentadiagonal` makes them)."""
