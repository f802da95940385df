"""Types of the compiled exact component step (``_sparse.c``, built by setup.py), for type
checkers: mypy cannot read a C extension, and the kernel may not be built where it runs."""

def step(*args: object) -> None:
    """The exact component step of :mod:`motionviewer.core.decomposition`, written into the
    buffers it is given (numpy arrays; see ``_kernel_components`` there for their order). The arguments
    are left loose: numpy arrays are buffers, but typeshed says so only from Python 3.12 on."""

def run(*args: object) -> tuple[int, int, int, int]:
    """Up to ``n_max`` iterations of the exact solver (``decomposition._ExactRun._compiled_run``
    gives the arguments' order), updating its state buffers in place. Returns ``(done, status,
    steps, refined)``: the iterations committed; 0 (``n_max`` reached), 1 (converged) or 2 (an
    iteration the numpy side must take: a revival, a singular ``C C^T`` or a non-finite value);
    the component steps taken, and how many of them had to compute a group beyond its own cap
    because the programme took its bound (see ``decomposition._CERTIFY``)."""

def greedy(*args: object) -> int:
    """The greedy initialisation of ``decomposition._greedy_init`` (its arguments' order is there),
    written into the zeroed ``W`` (F, K) and ``C`` (K, D) it is given, before the global threshold.
    Returns how many components it made (fewer than K where the residual runs out)."""

def lsq(*args: object) -> bool:
    """The least-squares weights of ``decomposition._ls_weights`` with the compiled loop's own
    arithmetic, written transposed, (K, D), into the buffer given. False where the block of used
    components is not positive definite (the caller's pseudo-inverse then)."""
