"""The version of the numbers: what decides whether a store made by another release can be resumed.

Internal: not part of the public API (see :mod:`hte_sweep`).

A store's config hash covers :data:`NUMERICS_VERSION`, not the package's
version: a release that computes every number a store holds as the last
one did (a new command, a report, a faster path to the same bits) resumes
and extends the stores of earlier releases, and a release whose numbers
differ in any bit (an integrator, the energy quadrature, ``dt: auto``, a
model's coefficients, a variable) raises it, so that its stores are of
another config and are computed afresh. It is raised by hand with such a
change, and the CHANGELOG says so; the tests that compare the numbers with
their references and with each other (the same case in any batch, by any
integrator path) find the changes it is raised for. The store records the
package release that wrote each batch (``hte-sweep validate`` lists them).
"""

NUMERICS_VERSION = 3
