"""Sub-commands of the ``motionviewer`` command line: one module each, with ``register(subparsers)``."""
