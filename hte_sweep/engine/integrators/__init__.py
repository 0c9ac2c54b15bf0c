"""The registry of integrators: the only list of them.

The command line's choices, config validation, step planning, the cost
model of run-time estimates, the README's table and the tests'
parametrisations all read :data:`INTEGRATORS`. An integrator is one module
with one class (see :mod:`.base` for the interface) and one
:func:`register` line here; code outside the package may register its own.

>>> names()
('rk4', 'newmark', 'exact', 'harmonic', 'spectral')
>>> get("rk4").order
4
>>> get("euler")
Traceback (most recent call last):
...
hte_sweep.errors.InputError: integrator: unknown 'euler'; choose one of rk4, newmark, exact, harmonic, spectral
"""

from __future__ import annotations

from hte_sweep.engine.integrators.base import Integrator, SteadyState, TimeStepping
from hte_sweep.engine.integrators.exact import Exact
from hte_sweep.engine.integrators.harmonic import Harmonic
from hte_sweep.engine.integrators.newmark import Newmark
from hte_sweep.engine.integrators.rk4 import RK4
from hte_sweep.engine.integrators.spectral import Spectral
from hte_sweep.errors import InputError, hint

INTEGRATORS: dict[str, Integrator] = {}
DEFAULT = "rk4"


def register(integrator: Integrator) -> Integrator:
    """Make ``integrator`` available by its name."""
    if integrator.name in INTEGRATORS:
        raise ValueError(f"integrator {integrator.name!r} is registered already")
    INTEGRATORS[integrator.name] = integrator
    return integrator


def names() -> tuple[str, ...]:
    return tuple(INTEGRATORS)


def get(name) -> Integrator:
    """The integrator called ``name``; ValueError naming the choices if there is none."""
    if not isinstance(name, str) or name not in INTEGRATORS:
        raise InputError(
            f"integrator: unknown {name!r}" + hint(name, INTEGRATORS, f"choose one of {', '.join(INTEGRATORS)}")
        )
    return INTEGRATORS[name]


def table() -> str:
    """The README's table of integrators, from the registry.

    >>> print(table().splitlines()[2])
    | `rk4` (default) | classical fixed-step Runge-Kutta, explicit | 4 | 10 |
    """
    lines = ["| `integrator` | what it is | order | fewest steps per period of an explicit `dt` |", "|---|---|---|---|"]
    for name, method in INTEGRATORS.items():
        label = f"`{name}`" + (" (default)" if name == DEFAULT else "")
        order = method.order if method.order is not None else "-"
        fewest = method.min_steps_per_period if isinstance(method, TimeStepping) else "-"
        lines.append(f"| {label} | {method.summary} | {order} | {fewest} |")
    return "\n".join(lines)


register(RK4())
register(Newmark())
register(Exact())
register(Harmonic())
register(Spectral())

__all__ = ["INTEGRATORS", "DEFAULT", "Integrator", "SteadyState", "TimeStepping", "get", "names", "register", "table"]
