"""The failures that the command line reports in one line, and the hints their messages give.

Internal: not part of the public API (see :mod:`hte_sweep`).

Bad input (a config, an option, a path that cannot be used) is an
:class:`InputError` (a ``ValueError``), ``"<key>: <what is wrong>"``, and
exits with status 2. A failure of the environment that the input could not
have prevented (a full disk, a lost scheduler, a damaged store file) is an
:class:`EnvironmentFailure` and exits with status 1. Anything else, a plain
``ValueError`` included, is a bug: it keeps its traceback, is followed by a
line asking to report it, and exits with status 1.

An unknown name in a message is followed by :func:`hint`: the choice it
most likely misspells, if one is close, and what the choices are.
"""

from __future__ import annotations

import difflib


class InputError(ValueError):
    """The input is wrong (a config, an option, a file it names): ``"<key>: <what is wrong>"``, exit status 2.

    A ``ValueError``, so code that catches those (and the public API's
    callers) sees no change; the command line shows only this kind, with
    :class:`EnvironmentFailure`, as one line without a traceback.
    """


class EnvironmentFailure(Exception):
    """The environment failed (disk, network, damaged files): ``"<key>: <what happened>"``, exit status 1."""


def close_match(given, choices) -> str | None:
    """The one of ``choices`` that ``given`` most likely misspells, or None.

    >>> close_match("integrater", ["models", "integrator", "dt"])
    'integrator'
    >>> close_match("euler", ["rk4", "newmark", "exact", "harmonic"]) is None
    True
    """
    if not isinstance(given, str):
        return None
    choices = [str(c) for c in choices]
    matches = difflib.get_close_matches(given, choices, n=1)
    if not matches:  # a case slip ("Z", "RK4") is below difflib's cutoff for short names
        matches = [c for c in choices if c.lower() == given.lower()][:1]
    return matches[0] if matches else None


def hint(given, choices, listing: str) -> str:
    """``"; did you mean 'x'? (<listing>)"`` if ``given`` is close to one of ``choices``, else ``"; <listing>"``.

    ``listing`` says what there is (``"allowed: a, b"``); it ends a message.

    >>> "unknown key" + hint("integrater", ["integrator", "dt"], "allowed: integrator, dt")
    "unknown key; did you mean 'integrator'? (allowed: integrator, dt)"
    >>> "unknown key" + hint("zzz", ["integrator", "dt"], "allowed: integrator, dt")
    'unknown key; allowed: integrator, dt'
    """
    match = close_match(given, choices)
    return f"; did you mean {match!r}? ({listing})" if match is not None else f"; {listing}"
