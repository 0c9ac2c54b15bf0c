"""Names that a study gives and that become parts of file names: of models and of waveforms.

Internal: not part of the public API (see :mod:`hte_sweep`).

``trace`` and ``plot`` name their files after the model and the waveform, so
a name must be a file name on any system: no separator, no leading dot, no
space, not too long.

>>> check_name("my-model.v2", "models: model name")
'my-model.v2'
>>> check_name("x/../../ESCAPED", "forcing: waveform name")
Traceback (most recent call last):
...
hte_sweep.errors.InputError: forcing: waveform name 'x/../../ESCAPED': a name holds 1 to 64 letters, digits, _, -, + or . and starts with a letter or digit (it names files)
"""

from __future__ import annotations

import re

from hte_sweep.errors import InputError

FILE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}")
RULE = "a name holds 1 to 64 letters, digits, _, -, + or . and starts with a letter or digit (it names files)"


def check_name(name: str, what: str) -> str:
    """``name`` if it may be part of a file name, else InputError ``"<what> '<name>': <the rule>"``."""
    if not FILE_NAME.fullmatch(name):
        shown = repr(name) if len(name) <= 60 else f"{name[:50]!r}... ({len(name):,} characters)"
        raise InputError(f"{what} {shown}: {RULE}")
    return name
