"""The ``sensitivity`` section of a config: parameters with bounds, the sample count, seed and outputs.

Internal: not part of the public API (see :mod:`hte_sweep`).

A config's ``sensitivity`` section names parameters (scale keys as for
``parameters``, each with uniform bounds of its scale factor), the base
sample count N, a seed and the outputs. :func:`parse` checks it;
:meth:`Sensitivity.axis` draws the Saltelli sample with
``SALib.sample.sobol.sample`` (N (2D + 2) rows for D parameters, second
order included) and makes it one more grid dim, ``sample``.

How the samples run. The sample matrix is the ``factors`` of a
:class:`~hte_sweep.study.cases.ScaleAxis` whose coordinates are the sample
numbers: the grid is the Cartesian product of the config's axes and the
samples, and a case of sample s multiplies its chain's coefficients by row
s (:meth:`~hte_sweep.study.cases.Grid.case_scales`). So the samples are ordinary
cases of an ordinary grid, run by the sweep engine like any other
(:mod:`hte_sweep.sweep.sensitivity`); chunks and batches hold blocks of
samples (:mod:`hte_sweep.sweep.plan`). A Cartesian product of D scale dims
would need n^D cases: the sample dim does not.

SALib's submodules are imported by their full path (``from SALib.sample
import sobol``): ``import SALib.sample`` alone does not make
``SALib.sample.sobol`` available. ``SALib.analyze.sobol.analyze`` takes the
blocks A, AB_j, BA_j, B of the outputs from their positions in Y, so Y must
be in exactly the row order of the sample: :func:`check_order` verifies the
block structure of the stored matrix before any analysis
(:mod:`hte_sweep.analysis.sobol`). The sample is drawn with a fixed seed
(scrambled Sobol' points differ on every call otherwise).

>>> from hte_sweep.study.models import builtin_library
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
from dataclasses import dataclass

import numpy as np

from hte_sweep.errors import InputError, hint
from hte_sweep.study.build import MAX_CASES, resolve_targets
from hte_sweep.study.cases import ScaleAxis, Target
from hte_sweep.study.checks import is_number
from hte_sweep.study.models import DEFAULT_DENOMINATOR, DEFAULT_NUMERATOR

MIN_SAMPLES = 16
MAX_PARAMETERS = 30
NUM_RESAMPLES = 100  # bootstrap resamples of the confidence intervals
CONF_LEVEL = 0.95
KINDS_ALL = ("inertia", "dissipation", "elasticity", "all")
# quantity -> (per model, units, meaning)
QUANTITIES = {
    **{
        f"energy_{k}": (
            True,
            "J",
            f"E_{k[:3].upper()} of the direction" if k != "all" else "E_INE + E_DIS + E_ELA of the direction",
        )
        for k in KINDS_ALL
    },
    "input_energy": (True, "J", "integral of |F v_tool|"),
    "absorbed_power": (True, "W", "mean power absorbed in all the dampers"),
    **{f"dk_{k}": (False, "%", f"D_K of {k if k != 'all' else 'the energy input (all kinds)'}") for k in KINDS_ALL},
}
KEYS = ("parameters", "samples", "seed", "outputs", "pair")


def plural(n: int, word: str) -> str:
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
        material = {
            "keys": list(self.keys),
            "bounds": self.bounds.tolist(),
            "samples": self.samples,
            "seed": self.seed,
            "outputs": list(self.outputs),
            "pair": self.pair,
            "num_resamples": NUM_RESAMPLES,
            "conf_level": CONF_LEVEL,
        }
        return hashlib.sha256(json.dumps(material, sort_keys=True).encode()).hexdigest()

    def describe(self) -> str:
        return (
            f"sensitivity: {plural(self.n_parameters, 'parameter')}, N = {self.samples} -> "
            f"{self.n_rows} samples (N (2D + 2)) per grid point, seed {self.seed}; outputs "
            f"{', '.join(self.outputs)}"
        )


def expand_wildcards(parameters: dict, lib, models, directions) -> dict:
    """``parameters`` with ``MODEL:*`` as ``MODEL:COEF`` and ``MODEL:DIRECTION:*`` as
    ``MODEL:DIRECTION:COEF`` for every coefficient of that model (in the study's directions) or
    chain that is not zero, each with the wildcard's bounds, in the order ``hte-sweep models`` lists
    them; the other keys as they are.

    >>> from hte_sweep.study.models import builtin_library
    >>> keys = expand_wildcards({"iso10068_2012_model1:x:*": [0.8, 1.2]}, builtin_library(),
    ...                         ["iso10068_2012_model1"], ["x"])
    >>> list(keys)  # k2 is 0 in x
    ['iso10068_2012_model1:x:m1', 'iso10068_2012_model1:x:m2', 'iso10068_2012_model1:x:k1', 'iso10068_2012_model1:x:c1', 'iso10068_2012_model1:x:c2']
    """
    out: dict = {}
    for key, bound in parameters.items():
        names = [key]
        if isinstance(key, str) and key.endswith(":*"):
            at = f"sensitivity.parameters.{key}"
            parts = key.split(":")
            if len(parts) not in (2, 3) or not all(parts[:-1]):
                raise InputError(f"{at}: a wildcard is MODEL:* or MODEL:DIRECTION:*")
            model = parts[0]
            if model not in models:
                raise InputError(
                    f"{at}: model {model!r} is not one of the study's models"
                    + hint(model, models, f"they are {', '.join(models)}")
                )
            chosen = list(directions)
            if len(parts) == 3:
                if parts[1] not in directions:
                    raise InputError(
                        f"{at}: direction {parts[1]!r} is not one of the study's directions"
                        + hint(parts[1], directions, f"they are {', '.join(directions)}")
                    )
                chosen = [parts[1]]
            coefficients: list[str] = []
            for direction in chosen:
                chain = lib.models[model].get(direction)
                for c in chain.coefficients() if chain is not None else ():
                    if c.value != 0 and c.name not in coefficients:
                        coefficients.append(c.name)
            if not coefficients:
                raise InputError(f"{at}: the chains it names have no coefficient other than 0")
            names = [key[:-1] + name for name in coefficients]
        for name in names:
            if name in out or (name != key and name in parameters):
                raise InputError(f"sensitivity.parameters.{name}: named twice (on its own and by a wildcard)")
            out[name] = bound
    return out


def parse(section, lib, models, directions) -> Sensitivity:
    """Check the ``sensitivity`` section of a config against the study's models and directions.

    Every problem is one ``ValueError("sensitivity.<key>: ...")``.
    """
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
        raise InputError(
            "sensitivity.parameters: expected a mapping of keys (COEF, MODEL:COEF, "
            f"MODEL:DIRECTION:COEF, MODEL:* or MODEL:DIRECTION:*) to bounds [low, high], got {parameters!r}"
        )
    parameters = expand_wildcards(parameters, lib, models, directions)
    if len(parameters) > MAX_PARAMETERS:
        raise InputError(f"sensitivity.parameters: {len(parameters)} parameters; at most {MAX_PARAMETERS}")
    keys, bounds, targets = [], [], []
    for key, bound in parameters.items():
        found = resolve_targets(key, lib, models, directions, where="sensitivity.parameters")
        at = f"sensitivity.parameters.{key}"
        if not isinstance(bound, list) or len(bound) != 2 or not all(is_number(b) for b in bound):
            raise InputError(f"{at}: expected bounds [low, high] of the scale factor, got {bound!r}")
        low, high = (float(b) for b in bound)
        if not (math.isfinite(low) and math.isfinite(high)):
            raise InputError(f"{at}: bounds must be finite, got {bound!r}")
        if low >= high:
            raise InputError(f"{at}: low must be below high, got {bound!r}")
        masses = [t for t in found if t.kind == "mass"]
        if masses and low <= 0:
            raise InputError(f"{at}: scales a mass ({masses[0].label()}): its low bound must be positive, got {low:g}")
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
    rows = samples * (2 * len(keys) + 2)
    if rows > MAX_CASES:  # before the sample is drawn: it holds rows x D numbers
        raise InputError(
            f"sensitivity.samples: N = {samples} with {plural(len(keys), 'parameter')} gives "
            f"N (2D + 2) = {rows:,} samples; a sweep holds at most {MAX_CASES:,} cases"
        )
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
            raise InputError(
                f"sensitivity.outputs[{n}]: unknown output {name!r}"
                + hint(name, QUANTITIES, f"choose from {', '.join(QUANTITIES)}")
            )
        if not QUANTITIES[name][0] and per_model_only:
            raise InputError(f"sensitivity.outputs[{n}]: {name} compares two models; the study has one")
    if len(set(outputs)) != len(outputs):
        raise InputError(f"sensitivity.outputs: each output once, got {outputs}")
    pair = section.get("pair")
    if pair is not None:
        if (
            not isinstance(pair, list)
            or len(pair) != 2
            or not all(isinstance(m, str) for m in pair)
            or pair[0] == pair[1]
        ):
            raise InputError(f"sensitivity.pair: expected [NUMERATOR, DENOMINATOR], two models, got {pair!r}")
        for m in pair:
            if m not in models:
                raise InputError(
                    f"sensitivity.pair: model {m!r} is not one of the study's models"
                    + hint(m, models, f"they are {', '.join(models)}")
                )
        pair = tuple(pair)
    elif not per_model_only:
        names = sorted(models)
        pair = (
            (DEFAULT_NUMERATOR, DEFAULT_DENOMINATOR)
            if {DEFAULT_NUMERATOR, DEFAULT_DENOMINATOR} <= set(models)
            else (names[1], names[0])
        )
    return Sensitivity(tuple(keys), np.array(bounds, dtype=float), tuple(targets), samples, seed, tuple(outputs), pair)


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
        if not (
            np.array_equal(ab[:, others], a[:, others])
            and np.array_equal(ab[:, j], b[:, j])
            and np.array_equal(ba[:, others], b[:, others])
            and np.array_equal(ba[:, j], a[:, j])
        ):
            raise ValueError(
                f"sensitivity: the sample's rows are not in SALib's order (parameter {j + 1}); "
                "the results cannot be analysed"
            )
