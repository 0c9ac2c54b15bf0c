"""The forcing kind ``components``: a waveform given as a list of sinusoidal components.

Internal: not part of the public API (see :mod:`hte_sweep`).

``{components: [{ratio: r} or {hz: f}, amplitude: a, phase: phi], ...]}``,
phase in degrees (reduced modulo 360, keeping its sign: 370 is 10);
:func:`component` reads one component wherever it comes from (a config's
list or a row of a CSV file).
"""

from __future__ import annotations

import math
from pathlib import Path

from hte_sweep.engine.forcing.base import ForcingKind
from hte_sweep.engine.forcing.sinusoids import MAX_COMPONENTS, Component, Sinusoids, check_count
from hte_sweep.errors import InputError, hint

COMPONENT_KEYS = ("ratio", "hz", "amplitude", "phase")


def number(value, where: str, *, positive: bool = False, non_negative: bool = False) -> float:
    """``value`` as a finite float, or an InputError naming ``where``."""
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


def component(spec, where: str, at=None) -> Component:
    """One component ``{ratio: r} or {hz: f}, amplitude: a, phase: phi`` (degrees); ``at(name)`` is
    where a message puts the field ``name`` (default ``<where>.<name>``)."""
    at = at or (lambda name: f"{where}.{name}")
    if not isinstance(spec, dict):
        raise InputError(f"{where}: expected a mapping such as {{ratio: 1, amplitude: 1, phase: 0}}, got {spec!r}")
    for key in spec:
        if key not in COMPONENT_KEYS:
            raise InputError(
                f"{where}.{key}: unknown key" + hint(key, COMPONENT_KEYS, f"allowed: {', '.join(COMPONENT_KEYS)}")
            )
    if ("ratio" in spec) == ("hz" in spec):
        raise InputError(
            f"{where}: give either ratio (a multiple of the case's frequency) or hz "
            "(an absolute frequency), " + ("not both" if "ratio" in spec else "one of them")
        )
    ratio = number(spec["ratio"], at("ratio"), positive=True) if "ratio" in spec else None
    hz = number(spec["hz"], at("hz"), positive=True) if "hz" in spec else None
    amplitude = number(spec.get("amplitude", 1.0), at("amplitude"), non_negative=True)
    # fmod is exact: 370 gives the very numbers of 10, and a phase within +-360 stays as it is.
    phase = math.fmod(number(spec.get("phase", 0.0), at("phase")), 360.0)
    frequency_key = at("ratio" if ratio is not None else "hz")
    return Component(ratio, hz, amplitude, math.radians(phase), frequency_key)


class Components(ForcingKind):
    name = "components"
    keys = COMPONENT_KEYS
    summary = (
        f"a list of at most {MAX_COMPONENTS} components `{{ratio: r}}` (r times the case's `frequency`) or "
        "`{hz: f}`, each with `amplitude` (relative, default 1) and `phase` (degrees, default 0)"
    )

    def parse(self, name: str, value, where: str, base_dir: Path) -> Sinusoids:
        if not isinstance(value, list):
            raise InputError(f"{where}: expected a list of components, got {value!r}")
        if not value:
            raise InputError(f"{where}: must not be empty")
        check_count(len(value), where)
        return Sinusoids(name, tuple(component(c, f"{where}[{k}]") for k, c in enumerate(value)))
