"""The forcing kind ``sine``: F0 sin(2 pi f t) at the case's frequency, the forcing without ``forcing``.

Internal: not part of the public API (see :mod:`hte_sweep`).

``{sine: {}}`` (or ``sine:`` alone in YAML) equals ``{components: [{ratio: 1}]}``.
"""

from __future__ import annotations

from pathlib import Path

from hte_sweep.engine.forcing.base import ForcingKind
from hte_sweep.engine.forcing.sinusoids import SINE, Sinusoids


class Sine(ForcingKind):
    name = "sine"
    summary = "F0 sin(2 pi f t) at the case's `frequency`, as `{components: [{ratio: 1}]}`; the default"

    def parse(self, name: str, value, where: str, base_dir: Path) -> Sinusoids:
        self.section(value, where)
        return Sinusoids(name, SINE.components)
