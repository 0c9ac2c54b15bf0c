"""Forcings: what drives the tool point of a case, and the registry of the kinds that define them.

:data:`SINE`, F0 sin(2 pi f t), is the forcing of every case unless a
study names others. A config's ``forcing`` maps waveform names to
definitions, each ``{KIND: value}`` with KIND one of :data:`FORCING_KINDS`,
the only list of them (docs/waveforms.md). A kind is one class behind
:class:`~.base.ForcingKind` (its module reads its section into a
:class:`~.base.Forcing`) and one :func:`register` line here; code outside
the package may register its own. :func:`parse` dispatches through the
registry; every problem is an ``InputError("forcing.<name>...: <what is wrong>")``.

>>> names()
('components', 'file', 'random', 'recording', 'sine')
>>> [w.name for w in parse({"rotary": {"components": [{"ratio": 1}, {"ratio": 2, "amplitude": 0.3}]}})]
['rotary']
>>> parse({"bad": {"components": [{"ratio": 0}]}})
Traceback (most recent call last):
...
hte_sweep.errors.InputError: forcing.bad.components[0].ratio: must be positive, got 0
>>> parse({"w": {"sines": {}}})
Traceback (most recent call last):
...
hte_sweep.errors.InputError: forcing.w.sines: unknown key; did you mean 'sine'? (allowed: components, file, random, recording...)
"""

from __future__ import annotations

from pathlib import Path

from hte_sweep.engine.forcing.base import FORCE_NAMES, Forcing, ForcingKind
from hte_sweep.engine.forcing.components import Components
from hte_sweep.engine.forcing.csvfile import File
from hte_sweep.engine.forcing.random import Random, RandomForce, Spectrum
from hte_sweep.engine.forcing.recording import RecordedForce, Recording
from hte_sweep.engine.forcing.sampled import Sampled
from hte_sweep.engine.forcing.sine import Sine
from hte_sweep.engine.forcing.sinusoids import MAX_COMPONENTS, MAX_HARMONIC, SINE, Component, Sinusoids
from hte_sweep.engine.names import check_name
from hte_sweep.errors import InputError, hint

FORCING_KINDS: dict[str, ForcingKind] = {}
DEFAULT = "sine"  # the kind, and the name, of the waveform of a study without ``forcing``
CUSTOM = "custom"  # the name of a single waveform given to simulate() without one


def register(kind: ForcingKind) -> ForcingKind:
    """Make ``kind`` available as the key ``kind.name`` of a waveform's definition."""
    if kind.name in FORCING_KINDS:
        raise ValueError(f"forcing kind {kind.name!r} is registered already")
    FORCING_KINDS[kind.name] = kind
    return kind


def names() -> tuple[str, ...]:
    return tuple(FORCING_KINDS)


def get(name) -> ForcingKind:
    """The forcing kind called ``name``; InputError naming the kinds if there is none.

    >>> get("sines")
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: forcing: unknown kind 'sines'; did you mean 'sine'? (choose one of components, file, random, recording, sine...)
    """
    if not isinstance(name, str) or name not in FORCING_KINDS:
        raise InputError(
            f"forcing: unknown kind {name!r}" + hint(name, FORCING_KINDS, f"choose one of {', '.join(FORCING_KINDS)}")
        )
    return FORCING_KINDS[name]


def table() -> str:
    """The docs' table of forcing kinds, from the registry.

    >>> print(table().splitlines()[2 + names().index("sine")])
    | `sine` | F0 sin(2 pi f t) at the case's `frequency`, as `{components: [{ratio: 1}]}`; the default | - |
    """
    lines = ["| kind | definition | keys |", "|---|---|---|"]
    for name, kind in FORCING_KINDS.items():
        keys = ", ".join(f"`{key}`" for key in kind.keys) or "-"
        lines.append(f"| `{name}` | {kind.summary} | {keys} |")
    return "\n".join(lines)


def _alternatives(names_: list[str]) -> str:
    return names_[0] if len(names_) == 1 else f"{', '.join(names_[:-1])} or {names_[-1]}"


def waveform(name, spec, base: Path = Path(".")) -> Forcing:
    """The waveform ``name`` of definition ``spec``, ``{KIND: value}``; files are found relative to ``base``."""
    if not isinstance(name, str):
        raise InputError(f"forcing: waveform names must be non-empty strings, got {name!r}")
    check_name(name, "forcing: waveform name")
    where = f"forcing.{name}"
    if not isinstance(spec, dict):
        raise InputError(f"{where}: expected a mapping with {_alternatives(list(FORCING_KINDS))}, got {spec!r}")
    for key in spec:
        if key not in FORCING_KINDS:
            raise InputError(
                f"{where}.{key}: unknown key" + hint(key, FORCING_KINDS, f"allowed: {', '.join(FORCING_KINDS)}")
            )
    given = list(spec)
    if len(given) != 1:
        raise InputError(
            f"{where}: give "
            + (
                f"one of {_alternatives(list(FORCING_KINDS))}"
                if not given
                else f"either {given[0]} or {given[1]}, not both"
                if len(given) == 2
                else f"only one of {', '.join(given)}"
            )
        )
    (kind,) = given
    return FORCING_KINDS[kind].parse(name, spec[kind], f"{where}.{kind}", base)


def _is_definition(spec) -> bool:
    """Whether ``spec`` reads as one waveform's definition: a non-empty mapping of kinds alone."""
    return isinstance(spec, dict) and bool(spec) and all(isinstance(k, str) and k in FORCING_KINDS for k in spec)


def _is_own_section(kind, value) -> bool:
    """Whether ``value`` reads as the section of the kind ``kind`` (``{recording: {file: ...}}``: the
    section of ``recording``, not a waveform named recording defined by a file)."""
    keys = FORCING_KINDS[kind].keys if kind in FORCING_KINDS else ()
    return isinstance(value, dict) and bool(value) and all(key in keys for key in value)


def is_one_definition(spec) -> bool:
    """Whether ``spec``, a ``forcing`` argument, is one waveform (None, a definition, a list of
    components) rather than a mapping of waveform names to definitions.

    >>> is_one_definition(None), is_one_definition({"sine": {}}), is_one_definition({"a": {"sine": {}}})
    (True, True, False)
    """
    if spec is None or isinstance(spec, list):
        return True
    return _is_definition(spec) and not any(_is_definition(v) and not _is_own_section(k, v) for k, v in spec.items())


def parse(spec, base: Path = Path("."), single: bool = False) -> tuple[Forcing, ...]:
    """The waveforms of a ``forcing`` mapping (None: the sine alone, :data:`DEFAULT`).

    With ``single``, ``spec`` may also be one definition (``{KIND: value}``)
    or a list of components, named :data:`CUSTOM`.

    >>> parse({"sine": {}}, single=True) == (Sinusoids(CUSTOM, SINE.components),)
    True
    """
    if spec is None:
        return (waveform(DEFAULT, {DEFAULT: {}}),)
    if single and isinstance(spec, list):
        spec = {CUSTOM: {"components": spec}}
    elif single and is_one_definition(spec):
        spec = {CUSTOM: spec}
    if not isinstance(spec, dict):
        raise InputError(f"forcing: expected a mapping of waveform names to definitions, got {spec!r}")
    if not spec:
        raise InputError("forcing: must not be empty")
    return tuple(waveform(name, definition, base) for name, definition in spec.items())


register(Components())
register(File())
register(Random())
register(Recording())
register(Sine())

__all__ = [
    "CUSTOM",
    "DEFAULT",
    "FORCE_NAMES",
    "FORCING_KINDS",
    "MAX_COMPONENTS",
    "MAX_HARMONIC",
    "SINE",
    "Component",
    "Forcing",
    "ForcingKind",
    "RandomForce",
    "RecordedForce",
    "Sampled",
    "Sinusoids",
    "Spectrum",
    "get",
    "names",
    "parse",
    "register",
    "table",
    "waveform",
]
