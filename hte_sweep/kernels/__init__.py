"""Integrators behind one interface.

Each time-domain integrator (:mod:`.rk4`, :mod:`.newmark`, :mod:`.exact`)
is a small module giving the parameter rows it needs, their values for a
case and the lines of one step; :mod:`.energy` gives the energy sums they
share, :mod:`.codegen` assembles and compiles the batch kernels, and
:mod:`.lanes` is the array plumbing above them. :mod:`.harmonic` is the
closed-form steady state.
"""

TIME_DOMAIN = ("rk4", "newmark", "exact")
INTEGRATORS = TIME_DOMAIN + ("harmonic",)
