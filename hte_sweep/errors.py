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
import re

# A reference in a message to another argument of the front end (``use {overwrite} to ...``), kept
# apart so that each front end names it its own way: ``--overwrite`` on the command line,
# ``overwrite=True`` from Python. A control character: no value quoted in a message holds it raw.
_REFERENCE = "\x1f"


def argument(name: str) -> str:
    """``name`` of an argument or option as a message refers to it, worded by the front end that shows it.

    >>> str(InputError("out", f"exists; use {argument('overwrite')} to replace it"))
    'out: exists; use overwrite to replace it'
    """
    return f"{_REFERENCE}{name}{_REFERENCE}"


def word(text: str, references=None) -> str:
    """``text`` with its :func:`argument` references as ``references`` maps them (a name not mapped stays).

    >>> word(f"refused without {argument('overwrite')}", {"overwrite": "--overwrite"})
    'refused without --overwrite'
    """
    references = references or {}
    parts = str(text).split(_REFERENCE)
    return "".join(references.get(p, p) if i % 2 else p for i, p in enumerate(parts))


class Keyed:
    """A one-line message ``"<key>: <what is wrong>"`` that knows its key.

    Made as ``Error(key, detail)`` or ``Error("<key>: <detail>")`` (the key is then the part before
    the first ``": "``, a name and at most one word after it: ``format netcdf``). ``str()`` gives the message with every name as the
    library names it (a study key, an argument); :meth:`worded` names them as a front end does.
    """

    def __init__(self, *args):
        if len(args) == 2:
            key, detail = args
            raw = f"{key}: {detail}"
        else:
            (raw,) = args
            key, sep, detail = str(raw).partition(": ")
            if not sep or not key or key[0].isspace() or len(key.split()) > 2:  # a sentence, not a key
                key, detail = None, str(raw)
        super().__init__(raw)
        self.key, self.detail = key, detail

    def __str__(self) -> str:
        return self.worded()

    def worded(self, keys=None, references=None) -> str:
        """The message with its key's leading name as ``keys`` maps it (``{"out": "--out"}``) and its
        :func:`argument` references as ``references`` maps them (default: ``keys``; a name not
        mapped stays as it is).

        >>> InputError("format", "unknown 'png'").worded({"format": "--format"})
        "--format: unknown 'png'"
        """
        keys = keys or {}
        references = keys if references is None else references
        detail = word(self.detail, references)
        if self.key is None:
            return detail
        name, blank, rest = str(self.key).partition(" ")
        head = re.match(r"[A-Za-z_]\w*", name)
        if head and head.group(0) in keys:
            name = keys[head.group(0)] + name[head.end() :]
        return f"{name}{blank}{rest}: {detail}"


class InputError(Keyed, ValueError):
    """The input is wrong (a config, an option, a file it names): ``"<key>: <what is wrong>"``, exit status 2.

    A ``ValueError``, so code that catches those (and the public API's
    callers) sees no change; the command line shows only this kind, with
    :class:`EnvironmentFailure`, as one line without a traceback. Its
    ``key`` is the study key, argument or option at fault (``duration``,
    ``out``, ``format``), which each front end words its own way.

    >>> exc = InputError("duration: must be a positive number of seconds, got 0")
    >>> exc.key, exc.detail
    ('duration', 'must be a positive number of seconds, got 0')
    """


class EnvironmentFailure(Keyed, Exception):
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
