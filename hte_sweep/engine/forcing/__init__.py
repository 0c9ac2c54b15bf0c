"""Forcings: what drives the tool point of a case (see :mod:`.base` for the interface).

:data:`SINE`, F0 sin(2 pi f t), is the forcing of every case unless a
study names others; :func:`parse` reads the waveforms of a ``forcing``
mapping (README, "Waveforms").
"""

from hte_sweep.engine.forcing.base import FORCE_NAMES, Forcing
from hte_sweep.engine.forcing.parse import parse
from hte_sweep.engine.forcing.sinusoids import MAX_HARMONIC, SINE, Component, Sinusoids

__all__ = ["FORCE_NAMES", "Forcing", "MAX_HARMONIC", "SINE", "Component", "Sinusoids", "parse"]
