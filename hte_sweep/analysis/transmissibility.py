"""Gloves between the tool's handle and the hand, and their transmissibility in the terms of ISO 10819:2013.

Internal: the module is not part of the public API, but :func:`transmissibility` is,
as ``hte_sweep.transmissibility`` (see :mod:`hte_sweep`).

A glove is a spring ``stiffness`` k_g [N/m] and a damper ``damping`` c_g
[N s/m] between the handle and the hand's driving point, with an optional
``mass`` m_a [kg] on the hand side (the glove's material, or the palm adapter
of the test). Its transmissibility is TR = a_palm / a_handle in the steady
state; ISO 10819:2013 judges it by the means of |TR| over the 1/3-octave
bands 25-200 Hz (TR_M) and 200-1250 Hz (TR_H).

>>> import warnings
>>> with warnings.catch_warnings(record=True) as caught:  # TR_H reaches 1250 Hz, beyond ISO 10068's 500 Hz
...     warnings.simplefilter("always")
...     ds = transmissibility("iso10068_2012_model1", "z", glove={"stiffness": 1e5, "damping": 100.0})
>>> caught[0].category.__name__
'ValidityRangeWarning'
>>> ds.tr_m.dims, ds.tr_m.round(3).values.tolist()  # one model and direction: scalar coordinates
(('glove',), [1.0, 0.676])
>>> ds.glove.values.tolist(), ds.meets_iso10819.values.ravel().tolist()
(['none', 'glove'], [False, True])
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import replace

import numpy as np

from hte_sweep.analysis.impedance import check_names, driving_point_impedance
from hte_sweep.engine.names import labels
from hte_sweep.errors import InputError
from hte_sweep.results.dataset import provenance
from hte_sweep.results.measures import solve_stack
from hte_sweep.study.build import ISO10068_PREFIX, ISO10068_RANGE, ValidityRangeWarning
from hte_sweep.study.cases import one_value, one_value_dims, squeezed
from hte_sweep.study.checks import check_frequencies
from hte_sweep.study.gloves import BARE_HAND, Glove, check_contact, check_gloves, gloved_points
from hte_sweep.study.models import DIRECTIONS, Chain, System, assemble, library

#: The 1/3-octave bands of ISO 10819:2013, by their true centres 10^(n/10) Hz, n = 14..31.
BAND_NUMBERS = np.arange(14, 32)
BAND_CENTRES = 10.0 ** (BAND_NUMBERS / 10.0)
#: The bands of TR_M (25-200 Hz, 10 bands) and TR_H (200-1250 Hz, 9 bands); the 200 Hz band is in both.
M_BANDS = BAND_NUMBERS <= 23
H_BANDS = BAND_NUMBERS >= 23
#: An anti-vibration glove has TR_M <= 0.90 and TR_H <= 0.60.
TR_M_LIMIT = 0.90
TR_H_LIMIT = 0.60


def glove_system(chain: Chain, glove: Glove, contact: str = "single", handle_mass: float = 0.0):
    """The hand, the glove and the handle as one system: (system, handle, palm).

    The handle is a new last point of ``handle_mass`` kg on which the force
    acts; the glove's spring and damper join it to the hand's driving point
    (``single``), or to the palm and, with the same k_g and c_g, to the
    fingers (``split``, :func:`~hte_sweep.study.gloves.split_contact`); m_a is added to the palm.
    """
    check_contact(contact)
    full, palm = gloved_points(chain, replace(glove, contact=contact))
    return assemble(full, handle_mass), full.tool_point, palm


def full_transmissibility(system: System, handle: int, palm: int, frequency) -> np.ndarray:
    """a_palm / a_handle of an assembled hand-glove-handle system driven at ``handle``: G_palm / G_handle
    with G = D^-1 e_handle, D = K - w^2 M + i w C (the ratio holds whatever drives the handle)."""
    f = np.atleast_1d(np.asarray(frequency, dtype=float))
    w = 2.0 * np.pi * f
    dynamic = (
        system.stiffness[None]
        - w[:, None, None] ** 2 * np.diag(system.mass)[None]
        + 1j * w[:, None, None] * system.damping[None]
    )
    unit = np.zeros((len(w), system.n_points, 1), dtype=complex)
    unit[:, handle, 0] = 1.0
    g = solve_stack(dynamic, unit)[:, :, 0]
    return g[:, palm] / g[:, handle]


def single_transmissibility(chain: Chain, glove: Glove, frequency) -> np.ndarray:
    """TR = Z_g / (Z_g + Z_p), Z_p = Z_hand + i w m_a, Z_hand the bare hand's DPMI at its driving point."""
    f = np.atleast_1d(np.asarray(frequency, dtype=float))
    w = 2.0 * np.pi * f
    z_hand = driving_point_impedance(assemble(chain, 0.0), chain.tool_point, f)
    z_g = glove.impedance(w)
    return z_g / (z_g + z_hand + 1j * w * glove.mass)


def band_means(magnitude: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(TR_M, TR_H): the means of |TR| over the last axis (the 18 bands of :data:`BAND_CENTRES`)."""
    return magnitude[..., M_BANDS].mean(axis=-1), magnitude[..., H_BANDS].mean(axis=-1)


def transmissibility(
    models=("iso10068_2012_model1", "iso10068_2012_model2"),
    directions=DIRECTIONS,
    frequency=None,
    glove=None,
    contact="single",
    model_files=(),
):
    """Transmissibility of gloves to the palm, and their ISO 10819:2013 band means, over (glove, model, direction).

    ``glove``: one glove ``{"stiffness": k_g [N/m], "damping": c_g [N s/m],
    "mass": m_a [kg]}`` (mass 0 by default), named ``glove``, or a mapping of
    names to such gloves. The bare hand comes first on the ``glove`` dim as
    ``none`` (TR = 1). ``contact``: ``single``, the glove between the handle
    and the hand's driving point, TR = Z_g / (Z_g + Z_p) in closed form
    (Z_g = c_g + k_g / (i w), Z_p = Z_hand + i w m_a, Z_hand the DPMI of the
    chain alone); or ``split``, a glove layer of the same k_g and c_g before
    the palm and another before the fingers of a tool point of two masses
    (ISO 10068:2012 model 2: m3 and m4), solved with the full matrices (see
    docs/gloves.md); a chain whose tool point has one mass has one contact either way.

    The dataset holds ``transmissibility`` a_palm / a_handle (complex) and
    ``transmissibility_magnitude`` at ``frequency`` [Hz] (default: the 18
    band centres), ``band_transmissibility`` |TR| at the true band centres
    10^(n/10) Hz, n = 14..31, the means ``tr_m`` (25-200 Hz) and ``tr_h``
    (200-1250 Hz), and ``meets_iso10819`` (TR_M <= 0.90 and TR_H <= 0.60).
    A ValidityRangeWarning says when an ISO 10068 model is evaluated
    outside 10-500 Hz: always, since TR_H reaches 1250 Hz.
    """
    import xarray as xr

    scalar = one_value_dims({"model": models, "direction": directions, "frequency": frequency})
    models, directions, frequency = one_value(models), one_value(directions), one_value(frequency)
    models = check_names(models, "models")
    directions = check_names(directions, "directions")
    gloves = check_gloves(glove)
    check_contact(contact)
    f = BAND_CENTRES.copy() if frequency is None else np.atleast_1d(check_frequencies(frequency))
    if f.ndim != 1:
        raise InputError(f"frequency: expected a number or a 1-D array, got shape {f.shape}")
    if isinstance(model_files, (str, os.PathLike)):
        model_files = [model_files]
    lib = library(model_files)
    chains = {(m, d): lib.chain(m, d) for m in models for d in directions}  # InputError naming what is unknown
    both = np.concatenate([f, BAND_CENTRES])
    tr = np.ones((len(gloves) + 1, len(models), len(directions), len(both)), dtype=complex)
    for g, item in enumerate(gloves.values(), start=1):
        for i, model in enumerate(models):
            for j, direction in enumerate(directions):
                chain = chains[model, direction]
                if contact == "single":
                    tr[g, i, j] = single_transmissibility(chain, item, both)
                else:
                    tr[g, i, j] = full_transmissibility(*glove_system(chain, item, "split"), both)
    iso = [m for m in models if m.startswith(ISO10068_PREFIX)]
    low, high = ISO10068_RANGE
    outside = [
        text
        for text, out in ((f"below {low:g} Hz", both.min() < low), (f"above {high:g} Hz", both.max() > high))
        if out
    ]
    if iso and outside:
        warnings.warn(
            f"{' and '.join(outside)} the ISO 10068 models ({', '.join(iso)}) are outside their validity "
            f"({low:g}-{high:g} Hz); TR_H's bands reach 1250 Hz",
            ValidityRangeWarning,
            stacklevel=2,
        )
    bands = np.abs(tr[..., len(f) :])
    tr_m, tr_h = band_means(bands)
    tr = tr[..., : len(f)]
    dims = ("glove", "model", "direction")
    table = {
        name: {"stiffness": item.stiffness, "damping": item.damping, "mass": item.mass} for name, item in gloves.items()
    }
    ds = xr.Dataset(
        {
            "transmissibility": (
                (*dims, "frequency"),
                tr,
                {"long_name": "transmissibility a_palm / a_handle", "units": "1"},
            ),
            "transmissibility_magnitude": ((*dims, "frequency"), np.abs(tr), {"long_name": "|TR|", "units": "1"}),
            "band_transmissibility": (
                (*dims, "band"),
                bands,
                {"long_name": "|TR| at the ISO 10819 band centres", "units": "1"},
            ),
            "tr_m": (dims, tr_m, {"long_name": "TR_M, mean |TR| over 25-200 Hz (10 bands)", "units": "1"}),
            "tr_h": (dims, tr_h, {"long_name": "TR_H, mean |TR| over 200-1250 Hz (9 bands)", "units": "1"}),
            "meets_iso10819": (
                dims,
                (tr_m <= TR_M_LIMIT) & (tr_h <= TR_H_LIMIT),
                {"long_name": f"anti-vibration glove: TR_M <= {TR_M_LIMIT:g} and TR_H <= {TR_H_LIMIT:g}"},
            ),
        },
        coords={
            "glove": ("glove", labels([BARE_HAND, *gloves]), {"long_name": "glove"}),
            "model": ("model", labels(models), {"long_name": "hand-arm model"}),
            "direction": ("direction", labels(directions), {"long_name": "direction of vibration"}),
            "frequency": ("frequency", f, {"units": "Hz", "long_name": "frequency"}),
            "band": ("band", BAND_CENTRES, {"units": "Hz", "long_name": "1/3-octave band centre 10^(n/10)"}),
            "stiffness": ("glove", [math.inf, *(v["stiffness"] for v in table.values())], {"units": "N/m"}),
            "damping": ("glove", [0.0, *(v["damping"] for v in table.values())], {"units": "N s/m"}),
            "glove_mass": ("glove", [0.0, *(v["mass"] for v in table.values())], {"units": "kg"}),
        },
        attrs=provenance(
            "hte-sweep glove transmissibility",
            contact=contact,
            description="steady-state a_palm / a_handle through a glove (ISO 10819:2013 band means)",
        ),
    )
    return squeezed(ds, scalar)
