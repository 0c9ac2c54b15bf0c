"""The status codes of a case: the only list of them (the registry of result variables describes them).

Internal: not part of the public API (see :mod:`hte_sweep`).

A code above 0 is a failed case: the analysis leaves it out of every sum and D_K.
"""

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_RESIDUAL = 2
STATUS_NO_STEADY_STATE = 3
STATUS_NOT_COMPUTED = -1
