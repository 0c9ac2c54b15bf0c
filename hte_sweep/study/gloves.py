"""Gloves between the tool's handle and the hand: their check, and a chain with the glove in it.

Internal: not part of the public API (see :mod:`hte_sweep`).

A glove is a spring ``stiffness`` k_g [N/m] and a damper ``damping`` c_g
[N s/m] between the handle and the hand's driving point (the chain's tool
point), with an optional ``mass`` m_a [kg] on the hand side. With a glove
the tool's handle is a point of its own: :func:`gloved` adds it to a chain
as a new last point, the tool and force point, joined by the glove to the
hand's tool point (``single``) or to the palm and the fingers of a tool
point of two masses (``split``, :func:`split_contact`).

>>> from hte_sweep.study.models import builtin_library
>>> chain = builtin_library().chain("iso10068_2012_model2", "z")
>>> glove = check_glove({"stiffness": 2e5, "damping": 150.0, "contact": "split"}, contact=True)
>>> full = gloved(chain, glove)
>>> full.n_points, full.tool_point, full.force_point, [c.name for c in full.coefficients()][-4:]
(5, 4, 4, ['k_glove', 'c_glove', 'k_glove_fingers', 'c_glove_fingers'])
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from hte_sweep.errors import InputError, hint
from hte_sweep.study.models import NAME_PATTERN, Chain, Element

GLOVE_KEYS = ("stiffness", "damping", "mass")
CONTACT_KEY = "contact"  # a key of a study's glove; transmissibility takes it as an argument
BARE_HAND = "none"  # the glove dim's name of the bare hand: no glove, the chain as it is
SINGLE_GLOVE = "glove"  # the name of a glove given alone
CONTACTS = ("single", "split")
GLOVE_DIM = "glove"  # the grid dim of a study with gloves
# The largest value of each glove parameter, and its units: far beyond any glove measured (k_g
# 1e4-1e6 N/m, c_g 10-1000 N s/m, m_a below 1 kg), a rigid one included. A larger value is a slip of
# units, and the glove's closed forms and the time step it needs leave float64's range.
GLOVE_LIMITS = {"stiffness": (1e12, "N/m"), "damping": (1e6, "N s/m"), "mass": (10.0, "kg")}


@dataclass(frozen=True)
class Glove:
    """A glove: k_g [N/m] and c_g [N s/m] between handle and hand, m_a [kg] on the hand side, and
    its contact (``single`` or ``split``)."""

    stiffness: float
    damping: float
    mass: float = 0.0
    contact: str = "single"

    def impedance(self, omega: np.ndarray) -> np.ndarray:
        """Z_g = c_g + k_g / (i w) [N s/m]: force over the velocity across the glove."""
        return self.damping + self.stiffness / (1j * omega)


def check_contact(contact, where: str = "contact") -> str:
    if contact not in CONTACTS:
        raise InputError(f"{where}: unknown {contact!r}" + hint(str(contact), CONTACTS, "choose single or split"))
    return contact


def check_glove(spec, where: str = "glove", contact: bool = False) -> Glove:
    """One glove from a mapping ``{stiffness, damping, mass}`` (mass 0 by default); with ``contact``,
    the mapping may also give ``contact`` (``single`` by default).

    >>> check_glove({"stiffness": 1e5, "damping": -1.0})
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: glove.damping: must be a finite number, zero or positive, got -1.0
    """
    keys = (*GLOVE_KEYS, CONTACT_KEY) if contact else GLOVE_KEYS
    if isinstance(spec, Glove):
        spec = {"stiffness": spec.stiffness, "damping": spec.damping, "mass": spec.mass} | (
            {CONTACT_KEY: spec.contact} if contact else {}
        )
    if not isinstance(spec, Mapping):
        raise InputError(f"{where}: expected a mapping of {', '.join(keys)}, got {spec!r}")
    for key in spec:
        if key not in keys:
            raise InputError(f"{where}: unknown key {key!r}" + hint(str(key), keys, f"allowed: {', '.join(keys)}"))
    values = {}
    for key in GLOVE_KEYS:
        if key not in spec:
            if key == "mass":
                values[key] = 0.0
                continue
            raise InputError(f"{where}: missing key {key!r} [{'N/m' if key == 'stiffness' else 'N s/m'}]")
        value = spec[key]
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or value < 0:
            raise InputError(f"{where}.{key}: must be a finite number, zero or positive, got {value!r}")
        limit, units = GLOVE_LIMITS[key]
        if float(value) > limit:
            raise InputError(f"{where}.{key}: must be at most {limit:g} {units} (beyond any glove), got {value:g}")
        values[key] = float(value)
    if values["stiffness"] == 0 and values["damping"] == 0:
        raise InputError(f"{where}: stiffness and damping are both zero; such a glove transmits nothing")
    chosen = check_contact(spec.get(CONTACT_KEY, "single"), f"{where}.{CONTACT_KEY}")
    return Glove(values["stiffness"], values["damping"], values["mass"], chosen)


def check_gloves(glove, contact: bool = False) -> dict[str, Glove]:
    """The gloves of ``glove``: one glove's mapping (named ``glove``), or a mapping of names to gloves
    (:func:`check_glove`; ``contact``: whether a glove may give its contact).

    >>> list(check_gloves({"soft": {"stiffness": 5e4, "damping": 50}, "hard": {"stiffness": 1e6, "damping": 300}}))
    ['soft', 'hard']
    """
    keys = (*GLOVE_KEYS, CONTACT_KEY) if contact else GLOVE_KEYS
    if glove is None:
        raise InputError(f"glove: required; a mapping of {', '.join(keys)}, or of names to such mappings")
    if isinstance(glove, Glove):
        return {SINGLE_GLOVE: check_glove(glove, contact=contact)}
    if not isinstance(glove, Mapping) or not glove:
        raise InputError(f"glove: expected a mapping of {', '.join(keys)} or of names to gloves, got {glove!r}")
    if not any(isinstance(v, (Mapping, Glove)) for v in glove.values()):
        return {SINGLE_GLOVE: check_glove(glove, contact=contact)}
    out = {}
    for name, spec in glove.items():
        if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
            raise InputError(f"glove: a glove's name must be a letter then letters, digits or _, got {name!r}")
        if name == BARE_HAND:
            raise InputError(f"glove: {name!r} is the bare hand's name (no glove, always included); choose another")
        out[name] = check_glove(spec, f"glove[{name!r}]", contact)
    return out


def check_study_gloves(glove) -> dict[str, Glove] | None:
    """The ``glove`` key of a study: None (no glove dim), or its gloves by name (:func:`check_gloves`,
    each with its ``contact``); the bare hand ``none`` is added first on the dim by the grid."""
    return None if glove is None else check_gloves(glove, contact=True)


def split_contact(chain: Chain) -> tuple[Chain, int, int]:
    """``chain`` with its tool point split into a palm point and a finger point: (chain, palm, fingers).

    The tool point must hold two masses (palm first, fingers second, as
    ISO 10068:2012 model 2 lists m3 and m4) and be the end of exactly two
    elements: the first listed stays at the palm, the second moves to the
    fingers (for model 2: k3, c3 from m1 to the palm, k4, c4 from m2 to the
    fingers). A tool point of one mass has one contact: the chain is
    returned as it is, with ``fingers`` = -1.
    """
    t = chain.tool_point
    parts = chain.point_masses[t]
    if len(parts) == 1:
        return chain, t, -1
    at_tool = [n for n, e in enumerate(chain.elements) if t in (e.i, e.j)]
    if len(parts) != 2 or len(at_tool) != 2:
        raise InputError(
            f"contact: model {chain.model!r}, direction {chain.direction!r}: a split contact needs a tool "
            f"point of two masses (palm, fingers) joined by two elements; it has {len(parts)} and {len(at_tool)}"
        )
    fingers = chain.n_points
    elements = list(chain.elements)
    e = elements[at_tool[1]]
    elements[at_tool[1]] = Element(
        fingers if e.i == t else e.i, fingers if e.j == t else e.j, e.k, e.c, e.k_name, e.c_name
    )
    names = chain.mass_names[t] if chain.mass_names else ("palm", "fingers")
    point_masses = (*chain.point_masses[:t], (parts[0],), *chain.point_masses[t + 1 :], (parts[1],))
    mass_names = (*chain.mass_names[:t], (names[0],), *chain.mass_names[t + 1 :], (names[1],))
    split = Chain(
        chain.model,
        chain.direction,
        np.array([sum(p) for p in point_masses]),
        tuple(elements),
        t,
        t,
        point_masses,
        mass_names,
    )
    return split, t, fingers


def gloved_points(chain: Chain, glove: Glove) -> tuple[Chain, int]:
    """(:func:`gloved` ``chain``, the palm's point in it)."""
    check_contact(glove.contact)
    fingers = -1
    if glove.contact == "split":
        chain, palm, fingers = split_contact(chain)
    else:
        palm = chain.tool_point
    handle = chain.n_points
    k_name, c_name = "k_glove", "c_glove"
    elements = [*chain.elements, Element(palm, handle, glove.stiffness, glove.damping, k_name, c_name)]
    if fingers >= 0:
        elements.append(
            Element(fingers, handle, glove.stiffness, glove.damping, k_name + "_fingers", c_name + "_fingers")
        )
    point_masses = list(chain.point_masses)
    point_masses[palm] = (*point_masses[palm], glove.mass)
    mass_names = list(chain.mass_names)
    mass_names[palm] = (*mass_names[palm], "m_glove")
    full = Chain(
        chain.model,
        chain.direction,
        np.array([sum(p) for p in point_masses] + [0.0]),
        tuple(elements),
        handle,
        handle,
        (*point_masses, (0.0,)),
        (*mass_names, ("m_handle",)),
    )
    return full, palm


def gloved(chain: Chain, glove: Glove | None) -> Chain:
    """``chain`` with ``glove`` between the hand and the handle (None: ``chain`` itself).

    The handle is a new last point of mass 0 (the tool's mass is added
    there when the chain is assembled): the tool point and the force point.
    The glove's spring and damper join it to the hand's tool point
    (``single``), or, with the same k_g and c_g, to the palm and to the
    fingers (``split``, :func:`split_contact`); m_a is added to the palm
    (the tool point). The chain's own force point is not used: the force
    acts on the handle.
    """
    return chain if glove is None else gloved_points(chain, glove)[0]
