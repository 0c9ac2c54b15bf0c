"""The failures that the command line reports in one line, besides bad input.

Internal: not part of the public API (see :mod:`hte_sweep`).

Bad input (a config, an option, a path that cannot be used) is a
``ValueError("<key>: <what is wrong>")`` and exits with status 2. A failure
of the environment that the input could not have prevented (a full disk, a
lost scheduler, a damaged store file) is an :class:`EnvironmentFailure` and
exits with status 1. Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations


class EnvironmentFailure(Exception):
    """The environment failed (disk, network, damaged files): ``"<key>: <what happened>"``, exit status 1."""
