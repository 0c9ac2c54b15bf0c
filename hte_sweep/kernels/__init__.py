"""Integrators behind one interface.

Each time-domain integrator (:mod:`.rk4`, :mod:`.newmark`, :mod:`.exact`)
provides ``parameters(systems, frequency, amplitude, dt)`` -> per-case
parameter rows and a compiled batch kernel for a point count;
:mod:`.energy` holds the in-kernel energy quadrature they share and
:mod:`.harmonic` the closed-form steady state.
"""

TIME_DOMAIN = ("rk4", "newmark", "exact")
INTEGRATORS = TIME_DOMAIN + ("harmonic",)
