"""Two results datasets compared case by case: which cases differ, in which variables, by how much.

Internal: not part of the public API (see :mod:`hte_sweep`); ``hte_sweep.compare`` and
``hte-sweep compare`` are its front doors.

The datasets are aligned on the grid points they share (an inner join of their coordinates), so
that a store grown by a value of an axis compares with the one it grew from. The relative difference
of a value a in the first and b in the second is |a - b| / max(|a|, |b|): 0 where both are equal
(both zero, both the same infinity, or both NaN, as a failed case holds), and infinite where one is
NaN and the other is not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import xarray as xr

from hte_sweep.errors import InputError
from hte_sweep.results.variables import VARIABLES
from hte_sweep.study.cases import scalar_grid_coords, squeezed, with_grid_dims

DEFAULT_RTOL = 1e-9


@dataclass(frozen=True)
class Comparison:
    """The relative differences of the variables of two datasets over the grid points they share.

    ``differences`` holds one variable per compared variable (its dims those of the results);
    ``cases`` counts the cases of each dataset and of the shared grid.
    """

    differences: xr.Dataset
    rtol: float
    cases: tuple[int, int, int]  # of the first dataset, of the second, shared

    def summary(self) -> list[tuple[str, int, int, float]]:
        """(variable, values compared, values beyond ``rtol``, largest relative difference) per variable."""
        rows = []
        for name, rel in self.differences.data_vars.items():
            values = np.asarray(rel.values, dtype=float)
            largest = float(values.max()) if values.size else 0.0
            rows.append((str(name), int(values.size), int(np.count_nonzero(values > self.rtol)), largest))
        return rows

    @property
    def agree(self) -> bool:
        """True if no value differs by more than ``rtol``."""
        return all(beyond == 0 for _, _, beyond, _ in self.summary())

    def largest(self, a: xr.Dataset, b: xr.Dataset, n: int = 10) -> list[dict]:
        """The ``n`` values that differ most beyond ``rtol``, largest first: each a mapping of its
        coordinates, ``variable``, ``a``, ``b`` and ``relative``."""
        found = []
        a, b = on_common_grid(a, b)
        for name, rel in self.differences.data_vars.items():
            values = np.asarray(rel.values, dtype=float).ravel()
            beyond = np.flatnonzero(values > self.rtol)
            for k in beyond[np.argsort(-values[beyond], kind="stable")][:n]:
                at = np.unravel_index(k, rel.shape)  # no index of every value: only those shown
                where = {dim: _plain(rel[dim].values[i]) for dim, i in zip(rel.dims, at)}
                found.append(
                    {
                        **where,
                        "variable": str(name),
                        "a": float(a[name].sel(where).values.item()),
                        "b": float(b[name].sel(where).values.item()),
                        "relative": float(values[k]),
                    }
                )
        return sorted(found, key=lambda row: -row["relative"])[:n]


def on_common_grid(a: xr.Dataset, b: xr.Dataset) -> tuple[xr.Dataset, xr.Dataset]:
    """``a`` and ``b`` with every grid dim as a dim (:func:`with_grid_dims`), but that a scalar grid
    coordinate of one that the other lacks (a glove picked from a study the other has none of) is
    dropped: it says where that dataset was taken, not a case to compare."""
    lone_a = [d for d in scalar_grid_coords(a) if d not in b.coords]
    lone_b = [d for d in scalar_grid_coords(b) if d not in a.coords]
    return with_grid_dims(a.drop_vars(lone_a)), with_grid_dims(b.drop_vars(lone_b))


def _plain(value):
    return value.item() if isinstance(value, np.generic) else value


def relative_difference(a, b) -> np.ndarray:
    """|a - b| / max(|a|, |b|), 0 where a and b are equal or both NaN, infinite where one is NaN.

    >>> relative_difference([1.0, 0.0, np.nan, np.nan, 2.0], [1.0, 0.0, np.nan, 1.0, 1.0]).tolist()
    [0.0, 0.0, 0.0, inf, 0.5]
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.abs(a - b) / np.maximum(np.abs(a), np.abs(b))
    rel = np.where((a == b) | (np.isnan(a) & np.isnan(b)), 0.0, rel)
    return np.where(np.isnan(a) != np.isnan(b), math.inf, rel)


def compare(a: xr.Dataset, b: xr.Dataset, rtol: float = DEFAULT_RTOL) -> Comparison:
    """Compare two results datasets (from ``simulate`` or stores) over the grid points they share.

    Every result variable of the registry that both hold is compared but ``status``, whose cases
    the others show; a case not computed in either (status "not computed") counts as NaN.

    >>> import hte_sweep
    >>> a = hte_sweep.simulate(directions="z", frequency=[30.0, 60.0], integrator="harmonic")
    >>> b = a.copy(deep=True)
    >>> b["input_energy"].loc[{"model": a.model[0], "frequency": 60.0}] *= 1.001
    >>> result = compare(a, b)
    >>> name, compared, beyond, largest = next(row for row in result.summary() if row[0] == "input_energy")
    >>> result.agree, compared, beyond, round(largest, 9)
    (False, 4, 1, 0.000999001)
    """
    for name, ds in (("a", a), ("b", b)):
        if not isinstance(ds, xr.Dataset):
            raise InputError(f"{name}: expected an xarray Dataset, got {type(ds).__name__}")
    if not (isinstance(rtol, (int, float)) and math.isfinite(rtol) and rtol >= 0):
        raise InputError(f"rtol: expected a finite number >= 0, got {rtol!r}")
    scalar = [d for d in scalar_grid_coords(a) if d in scalar_grid_coords(b)]
    a, b = on_common_grid(a, b)
    names = [n for n in VARIABLES if n != "status" and n in a.data_vars and n in b.data_vars]
    if not names:
        raise InputError("a, b: no result variable in both; are they results of hte-sweep?")
    first, second = xr.align(a[names], b[names], join="inner")
    if 0 in first.sizes.values():
        raise InputError("a, b: their grids share no grid point")
    differences = xr.Dataset(
        {
            name: (
                first[name].dims,
                relative_difference(first[name].values, second[name].transpose(*first[name].dims).values),
            )
            for name in names
        },
        coords=first.coords,
    )
    return Comparison(
        squeezed(differences, scalar), float(rtol), (_cases(a, names[0]), _cases(b, names[0]), _cases(first, names[0]))
    )


def _cases(ds: xr.Dataset, name: str) -> int:
    """The cases of ``ds``: the size of the grid dims of its variable ``name``."""
    return int(np.prod([ds.sizes[d] for d in ds[name].dims if d not in VARIABLES[name].dims], dtype=np.int64))
