"""Waveforms from their definitions: the ``forcing`` key of a config and of ``simulate()``.

Internal: not part of the public API (see :mod:`hte_sweep`).

``forcing`` maps waveform names to definitions. A definition is a list of
components, ``{components: [{ratio: r} or {hz: f}, amplitude: a, phase: phi],
...}`` (phase in degrees), or ``{file: path.csv}``, a CSV file with a header
row and the columns ``ratio`` or ``hz``, ``amplitude`` and optionally
``phase``. Every problem is a ``ValueError("forcing.<name>...: <what is
wrong>")``.

>>> [w.name for w in parse({"rotary": {"components": [{"ratio": 1}, {"ratio": 2, "amplitude": 0.3}]}})]
['rotary']
>>> parse({"bad": {"components": [{"ratio": 0}]}})
Traceback (most recent call last):
...
hte_sweep.errors.InputError: forcing.bad.components[0].ratio: must be positive, got 0
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from hte_sweep.errors import InputError, hint
from hte_sweep.engine.forcing.sinusoids import SINE, Component, Sinusoids

DEFINITION_KEYS = ("components", "file")
COMPONENT_KEYS = ("ratio", "hz", "amplitude", "phase")
CSV_COLUMNS = ("ratio", "hz", "amplitude", "phase")
MAX_FILE_BYTES = 1_000_000
CUSTOM = "custom"  # the name of a single waveform given to simulate() without one


def _number(value, where: str, *, positive: bool = False, non_negative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: expected a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise InputError(f"{where}: must be finite, got {value!r}")
    if positive and x <= 0:
        raise InputError(f"{where}: must be positive, got {value!r}")
    if non_negative and x < 0:
        raise InputError(f"{where}: must be zero or positive, got {value!r}")
    return x


def _component(spec, where: str) -> Component:
    if not isinstance(spec, dict):
        raise InputError(f"{where}: expected a mapping such as {{ratio: 1, amplitude: 1, phase: 0}}, got {spec!r}")
    for key in spec:
        if key not in COMPONENT_KEYS:
            raise InputError(f"{where}.{key}: unknown key"
                             + hint(key, COMPONENT_KEYS, f"allowed: {', '.join(COMPONENT_KEYS)}"))
    if ("ratio" in spec) == ("hz" in spec):
        raise InputError(f"{where}: give either ratio (a multiple of the case's frequency) or hz "
                         "(an absolute frequency), " + ("not both" if "ratio" in spec else "one of them"))
    ratio = _number(spec["ratio"], f"{where}.ratio", positive=True) if "ratio" in spec else None
    hz = _number(spec["hz"], f"{where}.hz", positive=True) if "hz" in spec else None
    amplitude = _number(spec.get("amplitude", 1.0), f"{where}.amplitude", non_negative=True)
    phase = _number(spec.get("phase", 0.0), f"{where}.phase")
    return Component(ratio, hz, amplitude, math.radians(phase))


def _csv_components(path: Path, where: str) -> list[Component]:
    try:
        if path.stat().st_size > MAX_FILE_BYTES:
            raise InputError(f"{where}: {str(path)!r} is larger than {MAX_FILE_BYTES:,} bytes")
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{where}: cannot read {str(path)!r}: {exc.strerror or exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{where}: {str(path)!r} is not UTF-8 text") from None
    rows = [(n, row) for n, row in enumerate(csv.reader(io.StringIO(text)), start=1)
            if any(cell.strip() for cell in row)]
    if not rows:
        raise InputError(f"{where}: {str(path)!r} is empty; expected a header row and one row per component")
    line, header = rows[0]
    header = [cell.strip() for cell in header]
    unknown = [h for h in header if h not in CSV_COLUMNS]
    if unknown:
        looks_numeric = all(_is_number_text(h) for h in header)
        what = ("has no header row" if looks_numeric else f"line {line}: unknown column {unknown[0]!r}")
        raise InputError(f"{where}: {str(path)!r} {what}; expected the columns ratio or hz, amplitude and "
                         "optionally phase")
    if "amplitude" not in header or ("ratio" in header) == ("hz" in header) or len(set(header)) != len(header):
        raise InputError(f"{where}: {str(path)!r} line {line}: expected the columns ratio or hz, amplitude "
                         f"and optionally phase, got {', '.join(header)}")
    components = []
    for line, row in rows[1:]:
        if len(row) != len(header):
            raise InputError(f"{where}: {str(path)!r} line {line}: expected {len(header)} cells, got {len(row)}")
        values = {}
        for column, cell in zip(header, row):
            try:
                values[column] = float(cell)
            except ValueError:
                raise InputError(f"{where}: {str(path)!r} line {line}, column {column}: expected a number, "
                                 f"got {cell.strip()[:40]!r}") from None
        components.append(_component(values, f"{where}: {str(path)!r} line {line}"))
    if not components:
        raise InputError(f"{where}: {str(path)!r} has a header but no components")
    return components


def _is_number_text(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def waveform(name, spec, base: Path = Path(".")) -> Sinusoids:
    """The waveform ``name`` of definition ``spec``; a ``file`` is found relative to ``base``."""
    if not isinstance(name, str) or not name:
        raise InputError(f"forcing: waveform names must be non-empty strings, got {name!r}")
    where = f"forcing.{name}"
    if not isinstance(spec, dict):
        raise InputError(f"{where}: expected a mapping with components or file, got {spec!r}")
    for key in spec:
        if key not in DEFINITION_KEYS:
            raise InputError(f"{where}.{key}: unknown key"
                             + hint(key, DEFINITION_KEYS, f"allowed: {', '.join(DEFINITION_KEYS)}"))
    if ("components" in spec) == ("file" in spec):
        raise InputError(f"{where}: give either components or file" + (", not both" if spec else ""))
    if "file" in spec:
        if not isinstance(spec["file"], str) or not spec["file"]:
            raise InputError(f"{where}.file: expected a file name, got {spec['file']!r}")
        path = Path(spec["file"])
        components = _csv_components(path if path.is_absolute() else base / path, f"{where}.file")
    else:
        listed = spec["components"]
        if not isinstance(listed, list):
            raise InputError(f"{where}.components: expected a list of components, got {listed!r}")
        if not listed:
            raise InputError(f"{where}.components: must not be empty")
        components = [_component(c, f"{where}.components[{k}]") for k, c in enumerate(listed)]
    return Sinusoids(name, tuple(components))


def parse(spec, base: Path = Path("."), single: bool = False) -> tuple[Sinusoids, ...]:
    """The waveforms of a ``forcing`` mapping (None: the sine alone).

    With ``single``, ``spec`` may also be one definition (``{components: ...}``
    or ``{file: ...}``) or a list of components, named :data:`CUSTOM`.
    """
    if spec is None:
        return (SINE,)
    if single and isinstance(spec, list):
        spec = {CUSTOM: {"components": spec}}
    elif single and isinstance(spec, dict) and spec and set(spec) <= set(DEFINITION_KEYS) \
            and not any(isinstance(v, dict) for v in spec.values()):
        spec = {CUSTOM: spec}
    if not isinstance(spec, dict):
        raise InputError(f"forcing: expected a mapping of waveform names to definitions, got {spec!r}")
    if not spec:
        raise InputError("forcing: must not be empty")
    return tuple(waveform(name, definition, base) for name, definition in spec.items())
