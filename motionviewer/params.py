"""The method's parameters, in one table: the public home of :class:`Params` and :data:`TABLE`.

The table itself is :mod:`motionviewer.core.params` (core's :class:`~motionviewer.core.pipeline.Session`
needs :class:`Params`, and core may import nothing outside core); everything there is
re-exported here, and ``from motionviewer.core.pipeline import Params`` keeps working.
"""

from motionviewer.core.params import (  # noqa: F401 - re-exports
    LEVEL_BASE, PARAM_RANGES, SPECS, STAGES, TABLE, Params, Spec, exchange_alpha, invalidated, names, solver_used, stage_of,
)

__all__ = ["Params", "Spec", "TABLE", "SPECS", "STAGES", "PARAM_RANGES", "LEVEL_BASE", "stage_of", "invalidated",
           "exchange_alpha", "names", "solver_used"]
