"""Names that a study gives and that become parts of file names (of models and of waveforms), and
the one dtype of text coordinates.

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

import numpy as np

from hte_sweep.errors import InputError

FILE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]{0,63}")
RULE = "a name holds 1 to 64 letters, digits, _, -, + or . and starts with a letter or digit (it names files)"


def check_name(name: str, what: str) -> str:
    """``name`` if it may be part of a file name, else InputError ``"<what> '<name>': <the rule>"``."""
    if not FILE_NAME.fullmatch(name):
        shown = repr(name) if len(name) <= 60 else f"{name[:50]!r}... ({len(name):,} characters)"
        raise InputError(f"{what} {shown}: {RULE}")
    return name


def labels(values) -> np.ndarray:
    """``values`` as text of numpy's ``StringDType``: the dtype of every text coordinate the package
    returns, the one a zarr store's text reads back as (so a dataset in memory and the same dataset
    from its store compare equal, dtype and all).

    >>> labels(["x", "z"])
    array(['x', 'z'], dtype=StringDType())
    """
    return np.array([str(v) for v in values], dtype=np.dtypes.StringDType())


def is_text(dtype) -> bool:
    """Whether ``dtype`` (numpy's or pandas's, that of an index) holds text: :func:`labels`,
    ``object``, or fixed-width strings."""
    return getattr(dtype, "kind", None) in ("T", "O", "U", "S")


def with_labels(obj):
    """The xarray object ``obj`` with every text coordinate as :func:`labels` (``expand_dims`` and
    ``concat`` of new labels leave them ``object``)."""
    text = {
        name: labels(c.values.ravel()).reshape(c.shape)
        for name, c in obj.coords.items()
        if is_text(c.dtype) and c.dtype.kind != "T"
    }
    return obj.assign_coords({name: (obj[name].dims, values) for name, values in text.items()}) if text else obj
