"""Types of the compiled exact component step (``_sparse.c``, built by setup.py), for type
checkers: mypy cannot read a C extension, and the kernel may not be built where it runs."""

def step(*args: object) -> None:
    """The exact component step of :mod:`motionviewer.core.decomposition`, written into the
    buffers it is given (numpy arrays; see ``_kernel_components`` there for their order). The arguments
    are left loose: numpy arrays are buffers, but typeshed says so only from Python 3.12 on."""
