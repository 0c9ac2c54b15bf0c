"""Forcings: what drives the tool point of a case (see :mod:`.base` for the interface).

:data:`SINE`, F0 sin(2 pi f t), is the forcing of every case unless a
study names another.
"""

from .base import FORCE_NAMES, Forcing
from .sinusoids import SINE, Component, Sinusoids

__all__ = ["FORCE_NAMES", "Forcing", "SINE", "Component", "Sinusoids"]
