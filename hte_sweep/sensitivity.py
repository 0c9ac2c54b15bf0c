"""Sobol sensitivity of the energies and D_K to the model coefficients, run by the sweep engine.

Internal: not part of the public API (see :mod:`hte_sweep`).

A config's ``sensitivity`` section names parameters (scale keys as for
``parameters``, each with uniform bounds of its scale factor), the base
sample count N, a seed and the outputs. :func:`parse` checks it;
:meth:`Sensitivity.axis` draws the Saltelli sample with
``SALib.sample.sobol.sample`` (N (2D + 2) rows for D parameters, second
order included) and makes it one more grid dim, ``sample``.

How the samples run. The sample matrix is the ``factors`` of a
:class:`~hte_sweep.cases.ScaleAxis` whose coordinates are the sample
numbers: the grid is the Cartesian product of the config's axes and the
samples, and a case of sample s multiplies its chain's coefficients by row
s (:meth:`~hte_sweep.cases.Grid.case_scales`). So the samples are ordinary
cases of an ordinary grid: ``hte-sweep sensitivity`` hands the sweep to
:func:`hte_sweep.sweep.run` (dask batches, the resumable zarr store,
progress, amplitude scaling), which never needed to know; chunks and
batches hold blocks of samples (:mod:`hte_sweep.sweep.plan`). A
Cartesian product of D scale dims would need n^D cases, and a separate
loop of ``simulate`` calls would lose the store, the resume and the
cluster: the sample dim needs neither. Only once every batch is done,
:func:`indices` reads the outputs per sample, in sample order, and
:func:`write_indices` adds the group ``sensitivity`` to the store.

SALib's two pitfalls are handled here. Its submodules are imported by
their full path (``from SALib.sample import sobol``): ``import SALib.sample``
alone does not make ``SALib.sample.sobol`` available (SALib issue #663).
``SALib.analyze.sobol.analyze`` never sees the inputs: it takes the blocks
A, AB_j, BA_j, B of the outputs from their positions in Y (issue #665), so
Y must be in exactly the row order of the sample. The sample dim keeps that
order (its coordinate is the row number, never sorted), the outputs are
read along it, and :func:`check_order` verifies the block structure of the
stored matrix before any analysis. The sample is drawn with a fixed seed
(scrambled Sobol' points differ on every call otherwise), and the bootstrap
of the confidence intervals with ``seed + 1``: ``analyze`` ignores a seed
of 0.

>>> from hte_sweep.models import builtin_library
>>> spec = parse({"parameters": {"iso10068_2012_model1:z:k2": [0.8, 1.2]}, "samples": 16, "seed": 3},
...              builtin_library(), ("iso10068_2012_model1",), ("z",))
>>> axis = spec.axis()
>>> axis.dim, axis.factors.shape   # N (2D + 2) rows
('sample', (64, 1))
>>> check_order(axis.factors, 16)
"""

from __future__ import annotations

import hashlib
import json
import math
import warnings
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

import numpy as np
import xarray as xr

from .cases import PARAMETER_DIM, SAMPLE_DIM, ScaleAxis, Target, grid_dims_of
from .errors import InputError, hint

GROUP = "sensitivity"
MIN_SAMPLES = 16
MAX_PARAMETERS = 30
NUM_RESAMPLES = 100  # bootstrap resamples of the confidence intervals
CONF_LEVEL = 0.95
DRIVER_THRESHOLD = 0.05  # a parameter "drives" an output where its total index ST is at least this
SECOND_DIM = "parameter_2"
INDICES = ("S1", "S1_conf", "ST", "ST_conf", "S2", "S2_conf")
KINDS_ALL = ("inertia", "dissipation", "elasticity", "all")
# quantity -> (per model, units, meaning)
QUANTITIES = {
    **{f"energy_{k}": (True, "J", f"E_{k[:3].upper()} of the direction" if k != "all" else
                       "E_INE + E_DIS + E_ELA of the direction") for k in KINDS_ALL},
    "input_energy": (True, "J", "integral of |F v_tool|"),
    "absorbed_power": (True, "W", "mean power absorbed in all the dampers"),
    **{f"dk_{k}": (False, "%", f"D_K of {k if k != 'all' else 'the energy input (all kinds)'}") for k in KINDS_ALL},
}
KEYS = ("parameters", "samples", "seed", "outputs", "pair")


def _plural(n: int, word: str) -> str:
    return f"{n} {word}{'' if n == 1 else 's'}"


@dataclass(frozen=True)
class Sensitivity:
    """A checked ``sensitivity`` section: parameters with their bounds and targets, N, seed, outputs."""

    keys: tuple[str, ...]
    bounds: np.ndarray  # (D, 2): low, high scale factor
    targets: tuple[tuple[Target, ...], ...]
    samples: int  # N, the base sample count
    seed: int
    outputs: tuple[str, ...]  # quantities of QUANTITIES
    pair: tuple[str, str] | None  # (numerator, denominator) of the D_K outputs

    @property
    def n_parameters(self) -> int:
        return len(self.keys)

    @property
    def n_rows(self) -> int:
        """Rows of the sample: N (2D + 2)."""
        return self.samples * (2 * self.n_parameters + 2)

    def problem(self) -> dict:
        return {"num_vars": self.n_parameters, "names": list(self.keys), "bounds": self.bounds.tolist()}

    def matrix(self) -> np.ndarray:
        """The Saltelli sample of the scale factors, (N (2D + 2), D), in SALib's row order."""
        from SALib.sample import sobol as sobol_sample  # the full path: SALib issue #663

        return sobol_sample.sample(self.problem(), self.samples, calc_second_order=True, seed=self.seed)

    def axis(self) -> ScaleAxis:
        return ScaleAxis.samples(self.keys, self.matrix(), self.targets)

    def digest(self) -> str:
        """What fixes the indices (besides the samples' results): recorded with them in the store."""
        material = {"keys": list(self.keys), "bounds": self.bounds.tolist(), "samples": self.samples,
                    "seed": self.seed, "outputs": list(self.outputs), "pair": self.pair,
                    "num_resamples": NUM_RESAMPLES, "conf_level": CONF_LEVEL}
        return hashlib.sha256(json.dumps(material, sort_keys=True).encode()).hexdigest()

    def describe(self) -> str:
        return (f"sensitivity: {_plural(self.n_parameters, 'parameter')}, N = {self.samples} -> "
                f"{self.n_rows} samples (N (2D + 2)) per grid point, seed {self.seed}; outputs "
                f"{', '.join(self.outputs)}")


def _is_number(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float))


def parse(section, lib, models, directions) -> Sensitivity:
    """Check the ``sensitivity`` section of a config against the study's models and directions.

    Every problem is one ``ValueError("sensitivity.<key>: ...")``.
    """
    from .study import resolve_targets

    if not isinstance(section, dict):
        raise InputError(f"sensitivity: expected a mapping with {', '.join(KEYS)}, got {section!r}")
    for key in section:
        if key not in KEYS:
            raise InputError(f"sensitivity.{key}: unknown key" + hint(key, KEYS, f"allowed: {', '.join(KEYS)}"))
    for key in ("parameters", "samples"):
        if key not in section:
            raise InputError(f"sensitivity.{key}: missing (a required key)")
    parameters = section["parameters"]
    if not isinstance(parameters, dict) or not parameters:
        raise InputError("sensitivity.parameters: expected a mapping of keys (COEF, MODEL:COEF or "
                         f"MODEL:DIRECTION:COEF) to bounds [low, high], got {parameters!r}")
    if len(parameters) > MAX_PARAMETERS:
        raise InputError(f"sensitivity.parameters: {len(parameters)} parameters; at most {MAX_PARAMETERS}")
    keys, bounds, targets = [], [], []
    for key, bound in parameters.items():
        found = resolve_targets(key, lib, models, directions, where="sensitivity.parameters")
        at = f"sensitivity.parameters.{key}"
        if not isinstance(bound, list) or len(bound) != 2 or not all(_is_number(b) for b in bound):
            raise InputError(f"{at}: expected bounds [low, high] of the scale factor, got {bound!r}")
        low, high = (float(b) for b in bound)
        if not (math.isfinite(low) and math.isfinite(high)):
            raise InputError(f"{at}: bounds must be finite, got {bound!r}")
        if low >= high:
            raise InputError(f"{at}: low must be below high, got {bound!r}")
        masses = [t for t in found if t.kind == "mass"]
        if masses and low <= 0:
            raise InputError(f"{at}: scales a mass ({masses[0].label()}): its low bound must be positive, "
                             f"got {low:g}")
        if low < 0:
            raise InputError(f"{at}: a scale factor cannot be negative, got low {low:g}")
        keys.append(key)
        bounds.append((low, high))
        targets.append(found)
    samples = section["samples"]
    if isinstance(samples, bool) or not isinstance(samples, int):
        raise InputError(f"sensitivity.samples: expected a whole number (a power of two), got {samples!r}")
    if samples < MIN_SAMPLES or samples & (samples - 1):
        raise InputError(f"sensitivity.samples: must be a power of two, at least {MIN_SAMPLES}, got {samples}")
    seed = section.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"sensitivity.seed: expected a whole number, 0 or more, got {seed!r}")
    outputs = section.get("outputs")
    per_model_only = len(models) < 2
    if outputs is None:
        outputs = [q for q, (per_model, _, _) in QUANTITIES.items() if per_model or not per_model_only]
    if not isinstance(outputs, list) or not outputs:
        raise InputError(f"sensitivity.outputs: expected a list of outputs, got {outputs!r}")
    for n, name in enumerate(outputs):
        if name not in QUANTITIES:
            raise InputError(f"sensitivity.outputs[{n}]: unknown output {name!r}"
                             + hint(name, QUANTITIES, f"choose from {', '.join(QUANTITIES)}"))
        if not QUANTITIES[name][0] and per_model_only:
            raise InputError(f"sensitivity.outputs[{n}]: {name} compares two models; the study has one")
    if len(set(outputs)) != len(outputs):
        raise InputError(f"sensitivity.outputs: each output once, got {outputs}")
    pair = section.get("pair")
    if pair is not None:
        if (not isinstance(pair, list) or len(pair) != 2 or not all(isinstance(m, str) for m in pair)
                or pair[0] == pair[1]):
            raise InputError(f"sensitivity.pair: expected [NUMERATOR, DENOMINATOR], two models, got {pair!r}")
        for m in pair:
            if m not in models:
                raise InputError(f"sensitivity.pair: model {m!r} is not one of the study's models"
                                 + hint(m, models, f"they are {', '.join(models)}"))
        pair = tuple(pair)
    elif not per_model_only:
        from .analysis import DEFAULT_DENOMINATOR, DEFAULT_NUMERATOR

        names = sorted(models)
        pair = (DEFAULT_NUMERATOR, DEFAULT_DENOMINATOR) if {DEFAULT_NUMERATOR, DEFAULT_DENOMINATOR} <= set(models) \
            else (names[1], names[0])
    return Sensitivity(tuple(keys), np.array(bounds, dtype=float), tuple(targets), samples, seed, tuple(outputs),
                       pair)


def check_order(matrix: np.ndarray, samples: int) -> None:
    """Refuse a sample matrix whose rows are not in SALib's order (blocks of A, AB_1..AB_D,
    BA_1..BA_D, B per base sample), which ``SALib.analyze.sobol.analyze`` assumes of its outputs."""
    matrix = np.asarray(matrix)
    n_rows, d = matrix.shape
    step = 2 * d + 2
    if n_rows != samples * step:
        raise ValueError(f"sensitivity: the sample has {n_rows} rows; N (2D + 2) = {samples * step} expected")
    blocks = matrix.reshape(samples, step, d)
    a, b = blocks[:, 0], blocks[:, -1]
    for j in range(d):
        ab, ba = blocks[:, 1 + j], blocks[:, 1 + d + j]
        others = np.arange(d) != j
        if not (np.array_equal(ab[:, others], a[:, others]) and np.array_equal(ab[:, j], b[:, j])
                and np.array_equal(ba[:, others], b[:, others]) and np.array_equal(ba[:, j], a[:, j])):
            raise ValueError(f"sensitivity: the sample's rows are not in SALib's order (parameter {j + 1}); "
                             "the results cannot be analysed")


# --- the outputs of every sample -------------------------------------------------------


def output_label(quantity: str, model: str | None) -> str:
    """``MODEL:QUANTITY`` for a quantity of one model, the quantity alone for D_K."""
    return f"{model}:{quantity}" if model is not None else quantity


def outputs(ds: xr.Dataset, spec: Sensitivity) -> dict[str, tuple[xr.DataArray, str | None, str]]:
    """Every output, lazily: label -> (values with dims direction (with "total" for several), the
    grid dims without model and direction, the sample dim last; the model or pair; the quantity)."""
    from .analysis import TOTAL_DIRECTION, dk, energy_with_sums
    from .variables import STATUS_NOT_COMPUTED, STATUS_OK

    several = ds.sizes["direction"] > 1
    dims = ("direction",) + tuple(d for d in grid_dims_of(ds) if d not in ("model", "direction"))

    def with_total(values: xr.DataArray) -> xr.DataArray:
        if not several or TOTAL_DIRECTION in values.indexes["direction"]:
            return values
        total = values.sum("direction", skipna=False).expand_dims(direction=[TOTAL_DIRECTION])
        return xr.concat([values, total], dim="direction")

    found: dict[str, tuple[xr.DataArray, str | None, str]] = {}
    energy = None
    for quantity in spec.outputs:
        per_model = QUANTITIES[quantity][0]
        if per_model:
            if quantity.startswith("energy_"):
                energy = energy_with_sums(ds) if energy is None else energy
                values = energy.sel(kind=quantity[len("energy_"):], drop=True)
                if not several:
                    values = values.sel(direction=[d for d in values.indexes["direction"] if d != TOTAL_DIRECTION])
            elif quantity == "input_energy":
                values = with_total(ds["input_energy"].where(ds["status"] == STATUS_OK))
            else:
                # A measure of the steady state: only a case not computed yet has none.
                values = with_total(ds[quantity].where(ds["status"] != STATUS_NOT_COMPUTED))
            for model in (str(m) for m in ds.indexes["model"]):
                found[output_label(quantity, model)] = (values.sel(model=model, drop=True).transpose(*dims), model,
                                                        quantity)
        else:
            numerator, denominator = spec.pair
            values = dk(ds, numerator, denominator).sel(kind=quantity[len("dk_"):], drop=True)
            if not several:
                values = values.sel(direction=[d for d in values.indexes["direction"] if d != TOTAL_DIRECTION])
            found[output_label(quantity, None)] = (values.transpose(*dims), f"{numerator}/{denominator}", quantity)
    return found


def indices(ds: xr.Dataset, spec: Sensitivity) -> xr.Dataset:
    """First-order, total and second-order Sobol indices with their confidence intervals, per output
    and grid point, from the sample's results in ``ds`` (a store opened lazily, or ``simulate``'s
    dataset of the same grid).

    The dims are output, direction (and "total" for several), the grid dims without model,
    direction and sample, then ``parameter`` (``parameter_2`` for S2, upper triangle as SALib gives
    it). An output that no parameter changes (the same value in every sample) or that has a
    missing or failed sample gets NaN, with a note in the ``notes`` attribute.
    """
    from SALib.analyze import sobol as sobol_analyze  # the full path: SALib issue #663

    check_order(ds["sample_scale"].values, spec.samples)
    if list(ds.indexes[SAMPLE_DIM]) != list(range(spec.n_rows)):
        raise ValueError("sensitivity: the results are not in sample order; the results cannot be analysed")
    d = spec.n_parameters
    found = outputs(ds, spec)
    notes, labels, models, quantities = [], [], [], []
    per_output = {name: [] for name in INDICES}
    point_dims = point_coords = None
    for label, (values, model, quantity) in found.items():
        array = values.values  # (direction, grid point dims..., sample), in sample order
        point_dims, point_coords = values.dims[:-1], {dim: values.indexes[dim] for dim in values.dims[:-1]}
        flat = array.reshape(-1, array.shape[-1])
        result = {name: np.full((len(flat), d) if not name.startswith("S2") else (len(flat), d, d), np.nan)
                  for name in INDICES}
        for row, y in enumerate(flat):
            where = _point_text(point_dims, point_coords, np.unravel_index(row, array.shape[:-1]))
            if not np.all(np.isfinite(y)):
                notes.append(f"{label} at {where}: {int(np.sum(~np.isfinite(y)))} of {len(y)} samples missing "
                             "or failed; indices n/a")
                continue
            if np.ptp(y) == 0:
                notes.append(f"{label} at {where}: the same in every sample (no parameter changes it); indices n/a")
                continue
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                si = sobol_analyze.analyze(spec.problem(), np.ascontiguousarray(y, dtype=float),
                                           calc_second_order=True, num_resamples=NUM_RESAMPLES,
                                           conf_level=CONF_LEVEL, seed=spec.seed + 1)
            for name in INDICES:
                result[name][row] = si[name]
        shape = array.shape[:-1]
        for name in INDICES:
            per_output[name].append(result[name].reshape(shape + result[name].shape[1:]))
        labels.append(label)
        models.append(model)
        quantities.append(quantity)
    coords = {"output": ("output", np.array(labels, dtype=object), {"long_name": "output: MODEL:QUANTITY, or D_K"}),
              "output_model": ("output", np.array(models, dtype=object),
                               {"long_name": "the model of the output, or the pair NUMERATOR/DENOMINATOR of D_K"}),
              "output_quantity": ("output", np.array(quantities, dtype=object), {"long_name": "quantity"}),
              "output_units": ("output", np.array([QUANTITIES[q][1] for q in quantities], dtype=object),
                               {"long_name": "units of the output"}),
              PARAMETER_DIM: (PARAMETER_DIM, np.array(spec.keys, dtype=object),
                              {"long_name": "parameter (a scale key)"}),
              SECOND_DIM: (SECOND_DIM, np.array(spec.keys, dtype=object),
                           {"long_name": "second parameter of a second-order index"}),
              "parameter_low": (PARAMETER_DIM, spec.bounds[:, 0], {"units": "1", "long_name": "low bound of the scale factor"}),
              "parameter_high": (PARAMETER_DIM, spec.bounds[:, 1], {"units": "1", "long_name": "high bound of the scale factor"})}
    for dim in point_dims:
        coords[dim] = (dim, np.asarray(point_coords[dim]), dict(ds[dim].attrs) if dim in ds.coords else {})
    base = ("output",) + tuple(point_dims)
    long_names = {"S1": "first-order Sobol index", "ST": "total Sobol index",
                  "S2": "second-order Sobol index of (parameter, parameter_2)"}
    data_vars = {}
    for name in INDICES:
        dims = base + ((PARAMETER_DIM, SECOND_DIM) if name.startswith("S2") else (PARAMETER_DIM,))
        meaning = long_names[name.split("_")[0]]
        if name.endswith("_conf"):
            meaning = f"half-width of the {CONF_LEVEL:.0%} confidence interval of the {meaning}"
        data_vars[name] = (dims, np.stack(per_output[name]), {"units": "1", "long_name": meaning})
    attrs = {"title": "hte-sweep Sobol sensitivity indices", "method": "Saltelli sampling (SALib.sample.sobol), "
             "Sobol analysis (SALib.analyze.sobol), second order included",
             "samples": spec.samples, "n_parameters": d, "sample_rows": spec.n_rows, "seed": spec.seed,
             "bootstrap_seed": spec.seed + 1, "num_resamples": NUM_RESAMPLES, "conf_level": CONF_LEVEL,
             "salib_version": version("SALib"), "spec_digest": spec.digest(), "notes": json.dumps(notes)}
    if spec.pair is not None:
        attrs["dk_pair"] = "/".join(spec.pair)
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def _point_text(dims, coords, index) -> str:
    parts = []
    for dim, i in zip(dims, index):
        value = coords[dim][i]
        parts.append(f"{dim} {value:g}" if isinstance(value, (int, float, np.number)) else f"{dim} {value}")
    return ", ".join(parts)


def drivers(values: xr.Dataset, threshold: float = DRIVER_THRESHOLD) -> list[tuple[str, float, float]]:
    """The parameters that drive one output at one grid point (``values`` with dim parameter alone):
    (key, ST, S1) with ST >= ``threshold``, largest first."""
    st, s1 = values["ST"].values, values["S1"].values
    keys = [str(k) for k in values.indexes[PARAMETER_DIM]]
    order = np.argsort(-np.nan_to_num(st, nan=-1.0), kind="stable")
    return [(keys[j], float(st[j]), float(s1[j])) for j in order if np.isfinite(st[j]) and st[j] >= threshold]


# --- the store ----------------------------------------------------------------------


def read_indices(path) -> xr.Dataset | None:
    """The indices in the store at ``path``, or None where they are not (complete) yet."""
    import zarr

    try:
        group = zarr.open_group(Path(path) / GROUP, mode="r")
    except (FileNotFoundError, KeyError, ValueError, OSError, TypeError):
        return None
    if not group.attrs.get("complete"):
        return None
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*consolidated metadata.*")
        return xr.open_zarr(path, group=GROUP, consolidated=False)


def write_indices(path, values: xr.Dataset) -> None:
    """Write the indices as the group ``sensitivity`` of the store at ``path`` (replacing any there),
    then mark them complete and consolidate the store's metadata again."""
    import zarr

    from .sweep import store

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Consolidated metadata is currently not part")
        values.attrs["complete"] = 0
        values.to_zarr(path, group=GROUP, mode="w", zarr_format=3, consolidated=False)
        zarr.open_group(Path(path) / GROUP, mode="r+").attrs["complete"] = 1
    store.consolidate(Path(path))


def is_current(path, spec: Sensitivity) -> bool:
    """Whether the store at ``path`` holds complete indices of ``spec``."""
    found = read_indices(path)
    return found is not None and found.attrs.get("spec_digest") == spec.digest()


def run(sweep, *, scheduler=None, overwrite: bool = False, progress=None, echo=print):
    """Run the samples of ``sweep`` (a config with a ``sensitivity`` section) on the sweep engine,
    then, once every sample is in the store, compute and write the indices (unless the store holds
    those of this section already). Returns the run's summary and whether indices were written."""
    from .sweep import run as run_sweep

    spec = sweep.sensitivity
    summary = run_sweep(sweep, scheduler=scheduler, overwrite=overwrite, progress=progress, echo=echo)
    if summary.interrupted:
        return summary, False
    if not overwrite and summary.work == 0 and is_current(sweep.output, spec):
        echo(f"indices: up to date in {sweep.output} (group {GROUP})")
        return summary, False
    echo(f"indices: {_plural(len(spec.outputs), 'output')} x {_plural(spec.n_parameters, 'parameter')}, "
         f"N = {spec.samples}, {NUM_RESAMPLES} bootstrap resamples ...")
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*consolidated metadata.*")
        ds = xr.open_zarr(sweep.output)
    values = indices(ds, spec)
    write_indices(sweep.output, values)
    echo(f"indices: written to {sweep.output} (group {GROUP})")
    return summary, True

