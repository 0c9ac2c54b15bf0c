"""Exposure to hand-arm vibration: a_hv, the daily exposure A(8), the hours to the EU action and limit values.

Internal: the module is not part of the public API, but :func:`exposure` and
:func:`daily_exposure` are, as ``hte_sweep.exposure`` and
``hte_sweep.daily_exposure`` (see :mod:`hte_sweep`).

>>> round(daily_exposure([(13.527, 0.5)]).a8, 2)
3.38
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import numpy as np

from hte_sweep.errors import InputError
from hte_sweep.results.dataset import provenance
from hte_sweep.study.cases import on_grid_dims
from hte_sweep.study.checks import check_hours, check_non_negative
from hte_sweep.study.models import DIRECTIONS

#: Directive 2002/44/EC, hand-arm vibration: exposure action and limit values, A(8) [m/s^2].
ACTION_VALUE = 2.5
LIMIT_VALUE = 5.0
#: The reference duration of A(8) [h].
REFERENCE_HOURS = 8.0
#: What :func:`exposure` gives.
EXPOSURE_VARIABLES = ("vibration_total_value", "daily_exposure", "hours_to_action_value", "hours_to_limit_value")


def _is_lazy(array) -> bool:
    return type(array.data).__module__.split(".")[0] == "dask"


@on_grid_dims
def exposure(ds, hours: float = REFERENCE_HOURS):
    """Vibration total value, daily exposure A(8) and hours to the action and limit values.

    ``ds`` is a results dataset (from ``simulate`` or a store, in memory or
    lazy), or any xarray Dataset with a variable ``weighted_acceleration``
    [m/s^2] (a_hw) whose ``direction`` dimension holds x, y and z (other
    directions are ignored). ``hours`` is the daily exposure time T [h].
    Returns a Dataset over the other dims (model, forcing, frequency,
    amplitude, tool_mass) with

    * ``vibration_total_value`` a_hv = sqrt(a_hwx^2 + a_hwy^2 + a_hwz^2) [m/s^2],
      which assumes that the tool drives all three directions at once, each
      with the force of its case (NaN where any of the three is NaN);
    * ``daily_exposure`` A(8) = a_hv sqrt(T / 8 h) [m/s^2];
    * ``hours_to_action_value``, ``hours_to_limit_value``: the exposure
      time at which A(8) reaches 2.5 and 5 m/s^2 (Directive 2002/44/EC),
      8 h (2.5 / a_hv)^2 and 8 h (5 / a_hv)^2 (infinite where a_hv = 0).

    A lazy dataset gives a lazy result.

    >>> import xarray as xr
    >>> ds = xr.Dataset({"weighted_acceleration": ("direction", [3.0, 4.0, 12.0])},
    ...                 coords={"direction": ["x", "y", "z"]})
    >>> out = exposure(ds, hours=2.0)
    >>> [round(out[name].item(), 4) for name in out.data_vars]
    [13.0, 6.5, 0.2959, 1.1834]
    >>> exposure(ds.sel(direction=["x", "z"]))
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: ds: weighted_acceleration has no direction 'y' (it has x, z); a_hv needs x, y and z
    """
    import xarray as xr

    if not isinstance(ds, xr.Dataset):
        raise InputError(f"ds: expected an xarray Dataset, got {type(ds).__name__}")
    hours = check_hours(hours)
    name = "weighted_acceleration"
    if name not in ds.data_vars:
        have = ", ".join(map(str, ds.data_vars)) or "none"
        raise InputError(f"ds: no variable {name!r} (the W_h-weighted rms acceleration a_hw [m/s^2]); it has: {have}")
    a_hw = ds[name]
    if "direction" not in a_hw.dims:
        raise InputError(f"ds: {name} has no 'direction' dimension; its dims are {', '.join(map(str, a_hw.dims))}")
    present = [str(d) for d in a_hw["direction"].values]
    for d in DIRECTIONS:
        if present.count(d) != 1:
            have = "it has " + ", ".join(present) if present else "it has none"
            what = f"no direction {d!r}" if d not in present else f"direction {d!r} {present.count(d)} times"
            raise InputError(f"ds: {name} has {what} ({have}); a_hv needs x, y and z")
    xyz = a_hw.sel(direction=list(DIRECTIONS))
    if not _is_lazy(xyz) and bool((xyz < 0).any()):
        raise InputError(f"ds: {name} has negative values; an rms acceleration is >= 0")
    # numpy's stubs do not know that a ufunc of a DataArray is one (xarray's __array_ufunc__)
    a_hv = cast(xr.DataArray, np.sqrt((xyz**2).sum("direction", skipna=False)))
    with np.errstate(divide="ignore"):
        to_action = REFERENCE_HOURS * (ACTION_VALUE / a_hv) ** 2
        to_limit = REFERENCE_HOURS * (LIMIT_VALUE / a_hv) ** 2
    out = xr.Dataset(
        {
            "vibration_total_value": _described(
                a_hv,
                "vibration total value a_hv = sqrt(a_hwx^2 + a_hwy^2 + a_hwz^2)",
                "the W_h-weighted rms accelerations of x, y and z combined, as if the tool drove all three at once",
                "m/s^2",
            ),
            "daily_exposure": _described(
                a_hv * math.sqrt(hours / REFERENCE_HOURS),
                f"daily vibration exposure A(8) for {hours:g} h a day",
                "A(8) = a_hv sqrt(T / 8 h), ISO 5349-1",
                "m/s^2",
            ),
            "hours_to_action_value": _described(
                to_action,
                f"daily exposure time at which A(8) reaches the action value {ACTION_VALUE:g} m/s^2",
                f"8 h ({ACTION_VALUE:g} / a_hv)^2, Directive 2002/44/EC; infinite where a_hv = 0",
                "h",
            ),
            "hours_to_limit_value": _described(
                to_limit,
                f"daily exposure time at which A(8) reaches the limit value {LIMIT_VALUE:g} m/s^2",
                f"8 h ({LIMIT_VALUE:g} / a_hv)^2, Directive 2002/44/EC; infinite where a_hv = 0",
                "h",
            ),
        }
    )
    out.attrs.update(
        **provenance("hte-sweep daily vibration exposure"),
        exposure_hours=hours,
        action_value=ACTION_VALUE,
        limit_value=LIMIT_VALUE,
        values_source="Directive 2002/44/EC, hand-arm vibration",
        assumption="a_hv: the tool drives x, y and z at once, each direction with the force of its case",
    )
    return out


def _described(values, long_name: str, description: str, units: str):
    """``values`` with these attributes alone: not those of the a_hw it was computed from."""
    out = values.copy(deep=False)
    out.attrs = {"units": units, "long_name": long_name, "description": description}
    return out


@dataclass(frozen=True)
class DailyExposure:
    """A(8) of a day of operations: the total and each operation's partial exposure [m/s^2]."""

    a8: float
    partial: tuple[float, ...]
    hours: float

    @property
    def exceeds_action_value(self) -> bool:
        return self.a8 > ACTION_VALUE

    @property
    def exceeds_limit_value(self) -> bool:
        return self.a8 > LIMIT_VALUE


def daily_exposure(operations) -> DailyExposure:
    """Daily exposure A(8) of several operations, each (a_hv [m/s^2], hours).

    A_i(8) = a_i sqrt(T_i / 8 h) per operation and
    A(8) = sqrt(sum_i a_i^2 T_i / 8 h) = sqrt(sum_i A_i(8)^2) for the day
    (ISO 5349-1). ``hours`` of the result is sum_i T_i, at most 24.
    Errors name the operation by its 0-based index and the field.

    >>> day = daily_exposure([(4.0, 2.0), (8.0, 0.5), (2.0, 4.0)])
    >>> round(day.a8, 4), day.partial[:2], day.hours
    (3.1623, (2.0, 2.0), 6.5)
    >>> day.exceeds_action_value, day.exceeds_limit_value
    (True, False)
    >>> daily_exposure([(4.0, 2.0), (8.0, -0.5)])
    Traceback (most recent call last):
    ...
    hte_sweep.errors.InputError: operations[1].hours: must be a positive, finite number of hours, got -0.5
    """
    if isinstance(operations, (str, bytes)) or not hasattr(operations, "__len__"):
        raise InputError(f"operations: expected a list of (a_hv [m/s^2], hours), got {operations!r}")
    if len(operations) == 0:
        raise InputError("operations: empty; give at least one (a_hv [m/s^2], hours)")
    partial, total_hours = [], 0.0
    for i, op in enumerate(operations):
        try:
            a_hv, hours = op
        except (TypeError, ValueError):
            raise InputError(f"operations[{i}]: expected (a_hv [m/s^2], hours), got {op!r}") from None
        a_hv = check_non_negative(a_hv, f"operations[{i}].a_hv")
        hours = check_hours(hours, f"operations[{i}].hours")
        partial.append(a_hv * math.sqrt(hours / REFERENCE_HOURS))
        total_hours += hours
    if total_hours > 24.0:
        raise InputError(f"operations: the hours add up to {total_hours:g}, more than a day (24 h)")
    return DailyExposure(math.sqrt(math.fsum(p * p for p in partial)), tuple(partial), total_hours)
