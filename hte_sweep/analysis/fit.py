"""Fitting a hand-arm chain's coefficients to measured driving-point mechanical impedance (DPMI).

Internal: not part of the public API (see :mod:`hte_sweep`), but
:func:`fit_impedance` is, as ``hte_sweep.fit_impedance``.

The fit scales the free coefficients of one direction of a starting model by
factors s_i = exp(theta_i), and minimises, over the measured frequencies,

    sum_f [log(|Z|/|Z_m|)^2 + (w_phase arg(Z/Z_m))^2] / N + W sum_i theta_i^2

(``scipy.optimize.least_squares``, trust region reflective, the factors
within ``bounds``; W the ``regularisation``, a pull toward the starting
model). The Jacobian is exact: d log Z / d theta_i = -(G^T dD_i G) / G_t,
G = D^-1 e_t, dD_i the coefficient's share of D = K - w^2 M + i w C.

The 95 % interval of a coefficient is exp(theta_i +- t sd_i) times its
starting value, sd_i from sigma^2 (J^T J)^-1 with sigma^2 the mean square
residual (N - p degrees of freedom per residual kind). A coefficient is
*not identifiable* when its share of the impedance that no other free
coefficient can take over is too small to be measured: a change of
its factor by 10 % so compensated moves Z by less than 0.01 % rms
(:data:`MIN_SENSITIVITY`), or its interval spans more than a factor of
:data:`MAX_SPAN` either way. Such coefficients are held at their starting
values one at a time (the least sensitive first) and the rest fitted
again, so that they are reported rather than left to wander.

>>> import numpy as np
>>> from hte_sweep.analysis.impedance import impedance
>>> f = np.arange(10.0, 505.0, 5.0)
>>> z = impedance("iso10068_2012_model1", "z", f).impedance.values
>>> fit = fit_impedance((f, z * 1.1), "iso10068_2012_model1", "z", name="heavier")
>>> round(fit.start_magnitude_error, 2), fit.magnitude_error < 1e-6   # |1/1.1 - 1| = 9.09 %
(9.09, True)
>>> [c.name for c in fit.coefficients if c.fitted]
['m1', 'm2', 'k1', 'c1', 'k2', 'c2']
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from hte_sweep.analysis.impedance import FREQUENCY_RANGE
from hte_sweep.engine.forcing.csvfile import NUMBER, csv_rows, read_text
from hte_sweep.errors import InputError, hint
from hte_sweep.study.models import DIRECTIONS, Chain, assemble, library, parse_library
from hte_sweep.study.yamlio import brief
from hte_sweep.study.yamlio import load as load_yaml

MAX_CSV_BYTES = 16 * 1024 * 1024  # a measured record: 99 frequencies take 4 kB per subject
# |Z| [N s/m] of a measured record, far beyond a hand's 10-1000 N s/m either way: a value outside is
# a slip of units or of a column, and the fit's ratios of Z stay within float64.
MAGNITUDE_RANGE = (1e-6, 1e9)
MIN_SENSITIVITY = 1e-3  # rms |d log Z| per unit log factor, uncompensated: 0.01 % for a 10 % change
MAX_SPAN = 10.0  # an interval wider than this factor either way does not identify a coefficient
NAME_PATTERN = re.compile(r"[A-Za-z][A-Za-z0-9_.-]*")  # a fitted model's name
SUBJECT_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")  # a subject's label, a model name's suffix
COLUMN_SETS = (("frequency", "real", "imag"), ("frequency", "magnitude", "phase"))
MEAN = ""  # the subject key of a single record, and of the mean of several


@dataclass(frozen=True)
class Measured:
    """One measured DPMI record: frequencies [Hz] (ascending) and complex Z [N s/m]."""

    frequency: np.ndarray
    impedance: np.ndarray
    source: str = "measured"


# ---------------------------------------------------------------------------
# Reading measured records
# ---------------------------------------------------------------------------


def read_measured(paths: str | os.PathLike | Sequence[str | os.PathLike]) -> dict[str, Measured]:
    """The records of measured DPMI CSV files, by subject.

    A file has a header row and the columns ``frequency`` [Hz] and either
    ``real`` and ``imag`` [N s/m] or ``magnitude`` [N s/m] and ``phase``
    [degrees], and optionally ``subject``. One file without a ``subject``
    column is one record (key ``""``); several files are a subject each
    (named by the file's stem), or by their ``subject`` column. Every
    problem is an :class:`~hte_sweep.errors.InputError` naming the file and line. A file is read as a
    forcing CSV file is (:func:`~hte_sweep.engine.forcing.csvfile.read_text`): a regular file of at
    most :data:`MAX_CSV_BYTES`, in UTF-8, cells plain decimal numbers; frequencies lie within
    :data:`~hte_sweep.analysis.impedance.FREQUENCY_RANGE` and |Z| within :data:`MAGNITUDE_RANGE`.
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = [paths]
    paths = list(paths)
    if not paths:
        raise InputError("measured: no file given")
    records: dict[str, tuple[list[float], list[complex], str, list[int]]] = {}
    for path in paths:
        where = f"measured: {str(path)!r}"
        rows = csv_rows(read_text(path, "measured", MAX_CSV_BYTES), repr(str(path)), "measured")
        if not rows:
            raise InputError(f"{where}: empty; expected a header row and one row per frequency")
        line, header = rows[0][0], [c.strip().lower() for c in rows[0][1]]
        columns = next((cs for cs in COLUMN_SETS if set(cs) <= set(header)), None)
        if columns is None or len(set(header)) != len(header):
            raise InputError(
                f"{where} line {line}: expected the columns frequency,real,imag or frequency,magnitude,phase "
                f"(and optionally subject), got {brief(','.join(header))}"
            )
        index = {c: header.index(c) for c in (*columns, "subject") if c in header}
        stem = os.path.splitext(os.path.basename(str(path)))[0]
        default = MEAN if len(paths) == 1 else stem
        seen_here: set[str] = set()
        for line, row in rows[1:]:
            if len(row) != len(header):
                raise InputError(f"{where} line {line}: expected {len(header)} cells, got {len(row)}")
            subject = row[index["subject"]].strip() if "subject" in index else default
            if subject != MEAN and not SUBJECT_PATTERN.fullmatch(subject):
                raise InputError(
                    f"{where} line {line}, column subject: a subject is letters, digits, _, . or -, got {brief(subject)}"
                )
            values = []
            for column in columns:
                cell = row[index[column]].strip()
                value = float(cell) if NUMBER.fullmatch(cell) else math.nan  # float() also takes "1_0"
                if not math.isfinite(value):
                    raise InputError(f"{where} line {line}, column {column}: expected a number, got {brief(cell)}")
                values.append(value)
            f, a, b = values
            if f <= 0:
                raise InputError(f"{where} line {line}, column frequency: must be positive [Hz], got {f!r}")
            low, high = FREQUENCY_RANGE
            if not low <= f <= high:
                raise InputError(
                    f"{where} line {line}, column frequency: must be within {low:g} to {high:g} Hz, got {f:g}"
                )
            if columns[1] == "real":
                z = complex(a, b)
            else:
                if a <= 0:
                    raise InputError(f"{where} line {line}, column magnitude: must be positive [N s/m], got {a!r}")
                z = a * complex(math.cos(math.radians(b)), math.sin(math.radians(b)))
            if z == 0:
                raise InputError(f"{where} line {line}: the impedance is 0; its log-magnitude is not defined")
            low, high = MAGNITUDE_RANGE
            if not low <= abs(z) <= high:
                raise InputError(f"{where} line {line}: |Z| must be within {low:g} to {high:g} N s/m, got {abs(z):.3g}")
            if subject in records and subject not in seen_here:
                raise InputError(
                    f"{where} line {line}, column subject: subject {subject!r} is also in {records[subject][2]!r}"
                )
            seen_here.add(subject)
            freqs, zs, _, lines = records.setdefault(subject, ([], [], str(path), []))
            if f in freqs:
                first = lines[freqs.index(f)]
                raise InputError(f"{where} line {line}, column frequency: {f:g} Hz repeated (first at line {first})")
            freqs.append(f)
            zs.append(z)
            lines.append(line)
        if not seen_here:
            raise InputError(f"{where}: a header but no rows")
    out = {}
    for subject, (freqs, zs, source, _) in records.items():
        order = np.argsort(freqs)
        out[subject] = Measured(np.array(freqs)[order], np.array(zs)[order], source)
    return out


def mean_record(records: Mapping[str, Measured]) -> Measured:
    """The complex mean of Z per frequency of several records, which must share their frequencies."""
    items = list(records.items())
    first_subject, first = items[0]
    for subject, record in items[1:]:
        if record.frequency.shape != first.frequency.shape or np.any(record.frequency != first.frequency):
            raise InputError(
                f"measured: subject {subject!r} ({record.source!r}) has other frequencies than subject "
                f"{first_subject!r}; their mean needs the same frequencies"
            )
    z = np.mean([record.impedance for _, record in items], axis=0)
    return Measured(first.frequency, z, f"complex mean of {len(items)} subjects")


def _as_measured(measured) -> Measured:
    if isinstance(measured, Measured):
        return measured
    try:
        import xarray as xr

        if isinstance(measured, xr.DataArray):
            if measured.dims != ("frequency",):
                raise InputError(f"measured: expected a DataArray over frequency only, got dims {measured.dims}")
            measured = (measured["frequency"].values, measured.values)
    except ImportError:  # pragma: no cover - xarray is a dependency
        pass
    if not isinstance(measured, (tuple, list)) or len(measured) != 2:
        raise InputError(
            "measured: expected (frequency, impedance), two 1-D arrays, or a DataArray over frequency, "
            f"got {type(measured).__name__}"
        )
    f = np.asarray(measured[0], dtype=float)
    z = np.asarray(measured[1], dtype=complex)
    if f.ndim != 1 or z.shape != f.shape:
        raise InputError(f"measured: frequency and impedance must be 1-D of one length, got {f.shape} and {z.shape}")
    if not np.all(np.isfinite(f) & (f > 0)):
        raise InputError("measured: frequencies must be positive and finite [Hz]")
    low, high = FREQUENCY_RANGE
    if not np.all((f >= low) & (f <= high)):
        raise InputError(f"measured: frequencies must be within {low:g} to {high:g} Hz")
    if len(np.unique(f)) != len(f):
        raise InputError("measured: a frequency is repeated")
    if not np.all(np.isfinite(z)) or np.any(z == 0):
        raise InputError("measured: every impedance must be finite and non-zero")
    low, high = MAGNITUDE_RANGE
    with np.errstate(over="ignore"):
        magnitude = np.abs(z)
    if not np.all((magnitude >= low) & (magnitude <= high)):
        raise InputError(f"measured: every |Z| must be within {low:g} to {high:g} N s/m")
    order = np.argsort(f)
    return Measured(f[order], z[order])


# ---------------------------------------------------------------------------
# The fit
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class CoefficientFit:
    """One coefficient of a fit: its start and fitted value, 95 % interval and whether data identify it."""

    name: str
    kind: str
    units: str
    start: float
    value: float
    low: float  # 95 % interval [units]; equal to value for a coefficient not fitted
    high: float
    free: bool  # asked to be fitted
    fitted: bool  # fitted (free, and not held for want of identifiability)
    identifiable: bool
    note: str = ""

    @property
    def factor(self) -> float:
        return self.value / self.start if self.start else 1.0


@dataclass
class FitResult:
    """A fitted direction: the coefficients, the fit quality and the fitted model, ready to be written.

    ``magnitude_error`` is the rms of |Z|/|Z_m| - 1 over the frequencies [%],
    ``phase_error`` the rms of arg(Z/Z_m) [degrees]; ``start_*`` the same for
    the starting model. :meth:`write` writes the model file.
    """

    name: str
    model: str
    direction: str
    measured: Measured
    coefficients: tuple[CoefficientFit, ...]
    chain: Chain  # the fitted direction
    start_chains: dict[str, Chain]  # the starting model's directions
    impedance: np.ndarray  # fitted Z at measured.frequency
    start_impedance: np.ndarray
    magnitude_error: float
    phase_error: float
    start_magnitude_error: float
    start_phase_error: float
    bounds: tuple[float, float]
    regularisation: float
    label: str = ""
    notes: list[str] = field(default_factory=list)

    @property
    def frequency(self) -> np.ndarray:
        return self.measured.frequency

    @property
    def unidentifiable(self) -> list[str]:
        return [c.name for c in self.coefficients if c.free and not c.identifiable]

    def description(self) -> str:
        f = self.frequency
        text = (
            f"{self.model} with direction {self.direction} fitted to measured DPMI ({self.measured.source}, "
            f"{len(f)} frequencies {f[0]:g}-{f[-1]:g} Hz): rms |Z| error {self.magnitude_error:.2f} % "
            f"(start {self.start_magnitude_error:.2f} %), rms phase error {self.phase_error:.2f} deg "
            f"(start {self.start_phase_error:.2f} deg); 95 % intervals: "
        )
        parts = []
        for c in self.coefficients:
            if c.fitted:
                parts.append(f"{c.name} {c.value:.6g} [{c.low:.6g}, {c.high:.6g}] {c.units}")
            elif c.free:
                parts.append(f"{c.name} {c.value:.6g} {c.units} held (not identifiable)")
        return text + "; ".join(parts)

    def table(self, summary: bool = True) -> str:
        """Per coefficient its start, fitted value, 95 % interval and identifiability; then (``summary``)
        the rms errors and the coefficients held."""
        rows = [("coefficient", "units", "start", "fitted", "95 % interval", "identifiable")]
        for c in self.coefficients:
            if not c.free:
                continue
            interval = f"{c.low:.5g} .. {c.high:.5g}" if c.fitted else "-"
            ident = "yes" if c.identifiable else f"no: {c.note}"
            rows.append((c.name, c.units, f"{c.start:.5g}", f"{c.value:.5g}", interval, ident))
        widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
        lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in rows]
        if not summary:
            return "\n".join(lines)
        lines.append(
            f"rms |Z| error: start {self.start_magnitude_error:.2f} %, fit {self.magnitude_error:.2f} %;  "
            f"rms phase error: start {self.start_phase_error:.2f} deg, fit {self.phase_error:.2f} deg"
        )
        return "\n".join(lines + self.notes)

    def model_text(self) -> str:
        """This fit as a model file (the form of the built-in one)."""
        return models_text([self])

    def write(self, path: str | os.PathLike) -> None:
        """Write the model file: model ``name``, the fitted direction and the starting model's others."""
        write_models(path, [self])


def _coefficient_jacobian(chain: Chain, names: Sequence[str], w: np.ndarray):
    """The share dD / d theta_i of each named coefficient in D = K - w^2 M + i w C, (p, F, n, n)."""
    n = chain.n_points
    out = np.zeros((len(names), len(w), n, n), dtype=complex)
    where = {}
    for p, (mass_names, values) in enumerate(zip(chain.mass_names, chain.point_masses)):
        for name, value in zip(mass_names, values):
            where[name] = ("mass", p, -1, value)
    for e in chain.elements:
        where[e.k_name] = ("k", e.i, e.j, e.k)
        where[e.c_name] = ("c", e.i, e.j, e.c)
    for q, name in enumerate(names):
        kind, i, j, value = where[name]
        if kind == "mass":
            out[q, :, i, i] = -(w**2) * value
            continue
        factor = value * (1j * w if kind == "c" else np.ones_like(w))
        out[q, :, i, i] += factor
        if j >= 0:
            out[q, :, j, j] += factor
            out[q, :, i, j] -= factor
            out[q, :, j, i] -= factor
    return out


def _log_impedance(chain: Chain, free: Sequence[str], w: np.ndarray, jacobian: bool):
    """log Z at ``w`` and, if asked, d log Z / d theta for the ``free`` coefficients (F, p)."""
    system = assemble(chain, 0.0)
    n, t = system.n_points, chain.tool_point
    dynamic = (
        system.stiffness[None]
        - w[:, None, None] ** 2 * np.diag(system.mass)[None]
        + 1j * w[:, None, None] * (system.damping[None])
    )
    unit = np.zeros((len(w), n, 1), dtype=complex)
    unit[:, t, 0] = 1.0
    g = np.linalg.solve(dynamic, unit)[:, :, 0]  # D is symmetric: G = D^-1 e_t is row t of D^-1 as well
    log_z = -np.log(1j * w * g[:, t])
    if not jacobian:
        return log_z, None
    d = _coefficient_jacobian(chain, free, w)
    dg_t = np.einsum("fi,pfij,fj->fp", g, d, g)  # G^T dD G = -d G_t
    return log_z, dg_t / g[:, t, None]  # d log Z = -d G_t / G_t


def _scaled(chain: Chain, free: Sequence[str], theta: np.ndarray) -> Chain:
    return chain.scaled({name: float(math.exp(x)) for name, x in zip(free, theta)})


def _errors(z: np.ndarray, zm: np.ndarray) -> tuple[float, float]:
    ratio = z / zm
    magnitude = 100.0 * float(np.sqrt(np.mean((np.abs(ratio) - 1.0) ** 2)))
    phase = float(np.degrees(np.sqrt(np.mean(np.angle(ratio) ** 2))))
    return magnitude, phase


def check_free(chain: Chain, free) -> list[str]:
    """The names of ``free`` (a list, or one string with commas; None: every coefficient) in chain order."""
    known = [c.name for c in chain.coefficients()]
    if free is None:
        return known
    names = [free] if isinstance(free, str) else list(free)
    names = [n.strip() for name in names for n in str(name).split(",") if n.strip()]
    if not names:
        raise InputError("free: no coefficient given")
    for name in names:
        if name not in known:
            raise InputError(
                f"free: model {chain.model!r}, direction {chain.direction!r} has no coefficient {brief(name)}"
                + hint(name, known, f"it has {', '.join(known)}")
            )
        if names.count(name) > 1:
            raise InputError(f"free: {name!r} given twice")
    return [n for n in known if n in names]


def check_name(name, taken) -> str:
    """``name`` for a fitted model: a letter, then letters, digits, ``_``, ``.`` or ``-``; not in ``taken``."""
    if not isinstance(name, str) or not NAME_PATTERN.fullmatch(name):
        raise InputError(f"name: a model name is a letter followed by letters, digits, _, . or -, got {brief(name)}")
    if name in taken:
        raise InputError(f"name: {name!r} is a model already; choose another name for the fitted one")
    return name


def check_bounds(bounds) -> tuple[float, float]:
    """``(low, high)`` factors on the starting values, low <= 1 <= high, low > 0."""
    if isinstance(bounds, str):
        parts = bounds.split(",")
    else:
        try:
            parts = list(bounds)
        except TypeError:
            parts = [bounds]
    if len(parts) != 2:
        raise InputError(f"bounds: expected two factors LOW,HIGH on the starting values, got {brief(bounds)}")
    values = []
    for part in parts:
        try:
            value = float(part)
        except (TypeError, ValueError):
            raise InputError(f"bounds: expected numbers, got {brief(part)}") from None
        values.append(value)
    low, high = values
    if not (math.isfinite(low) and math.isfinite(high) and 0 < low < high):
        raise InputError(f"bounds: expected 0 < LOW < HIGH, finite, got {low:g},{high:g}")
    if not low <= 1.0 <= high:
        raise InputError(f"bounds: {low:g},{high:g} excludes the starting values (factor 1)")
    return low, high


def fit_impedance(
    measured,
    model: str,
    direction: str,
    *,
    name: str,
    free=None,
    bounds=(0.1, 10.0),
    regularisation: float = 0.0,
    model_files=(),
    phase_weight: float = 1.0,
) -> FitResult:
    """Fit the coefficients of one direction of ``model`` to measured DPMI.

    ``measured``: ``(frequency [Hz], Z [N s/m])``, two 1-D arrays (Z
    complex), a DataArray over ``frequency`` (e.g. a selection of
    :func:`hte_sweep.impedance`), or a record of :func:`read_measured`.
    ``free``: the coefficient names to fit (a list, or one string with
    commas; default every coefficient of the direction), each scaled by a
    factor within ``bounds`` (factors on the starting value). Residuals per
    frequency: log(|Z|/|Z_m|) and ``phase_weight`` arg(Z/Z_m) [rad];
    ``regularisation`` W >= 0 adds W (log factor)^2 per coefficient, a pull
    toward the starting model. Coefficients the data cannot identify are held
    at their starting values and flagged (see the module's text).

    Returns a :class:`FitResult`; its ``write(path)`` writes a model file
    defining ``name`` (the fitted direction plus the starting model's
    other directions), which ``model_files`` of :func:`hte_sweep.simulate`,
    :func:`hte_sweep.impedance` and sweep configs load.
    """
    from scipy.optimize import least_squares
    from scipy.stats import t as student_t

    record = _as_measured(measured)
    if isinstance(model_files, (str, os.PathLike)):
        model_files = [model_files]
    lib = library(model_files)
    check_name(name, lib.models)
    if direction not in DIRECTIONS:
        raise InputError(
            f"direction: expected one of x, y, z, got {brief(direction)}" + hint(direction, DIRECTIONS, "")
        )
    start = lib.chain(model, direction)
    names = check_free(start, free)
    low, high = check_bounds(bounds)
    if isinstance(regularisation, bool) or not isinstance(regularisation, (int, float)):
        raise InputError(f"regularisation: expected a number, got {brief(regularisation)}")
    if not (math.isfinite(regularisation) and regularisation >= 0):
        raise InputError(f"regularisation: must be zero or positive, got {regularisation!r}")
    if not (math.isfinite(phase_weight) and phase_weight > 0):
        raise InputError(f"phase_weight: must be positive, got {phase_weight!r}")
    n_freq = len(record.frequency)
    if n_freq < len(names):
        raise InputError(
            f"measured: {n_freq} frequencies for {len(names)} free coefficients; give at least as many frequencies"
        )
    w = 2.0 * np.pi * record.frequency
    log_zm = np.log(record.impedance)
    weights = np.array([1.0, phase_weight])
    start_values = {c.name: c.value for c in start.coefficients()}

    def data_residuals(chain, fitted, jac):
        log_z, d = _log_impedance(chain, fitted, w, jac)
        r = log_z - log_zm
        r = r.real + 1j * np.angle(np.exp(1j * r.imag))  # arg(Z / Z_m) in (-pi, pi]
        res = np.concatenate([r.real * weights[0], r.imag * weights[1]])
        if d is None:
            return res, None
        return res, np.concatenate([d.real * weights[0], d.imag * weights[1]])

    def solve(fitted: list[str], theta0: np.ndarray) -> np.ndarray:
        if not fitted:
            return np.zeros(0)
        scale = 1.0 / math.sqrt(n_freq)
        reg = math.sqrt(regularisation)

        def fun(theta):
            res, _ = data_residuals(_scaled(start, fitted, theta), fitted, False)
            return np.concatenate([res * scale, reg * theta]) if reg else res * scale

        def jac(theta):
            _, j = data_residuals(_scaled(start, fitted, theta), fitted, True)
            return np.vstack([j * scale, reg * np.eye(len(theta))]) if reg else j * scale

        lo, hi = math.log(low), math.log(high)
        solution = least_squares(
            fun, np.clip(theta0, lo, hi), jac=jac, bounds=(lo, hi), method="trf", x_scale=1.0,
            xtol=1e-12, ftol=1e-12, gtol=1e-12, max_nfev=2000,
        )  # fmt: skip
        return solution.x

    def assess(fitted: list[str], theta: np.ndarray):
        """sd of each log factor with the data's noise, its uncompensated sensitivity, its flag."""
        chain = _scaled(start, fitted, theta)
        res, j = data_residuals(chain, fitted, True)
        p = len(fitted)
        dof = max(2 * n_freq - p, 1)
        sigma2 = float(res @ res) / dof
        a = j.T @ j + regularisation * n_freq * np.eye(p)
        # Uncompensated sensitivity: the rms per frequency of the part of a column that no
        # combination of the other columns reproduces (0 for a zero column or an exact collinearity).
        sensitivity = np.empty(p)
        for i in range(p):
            others = np.delete(j, i, axis=1)
            part = j[:, i] - others @ np.linalg.lstsq(others, j[:, i], rcond=None)[0] if p > 1 else j[:, i]
            sensitivity[i] = float(np.sqrt(part @ part / n_freq))
        cov = sigma2 * np.linalg.pinv(a, rcond=1e-14)  # sigma^2 (J^T J + W N I)^-1
        sd = np.where(sensitivity > 0, np.sqrt(np.maximum(np.diag(cov), 0.0)), np.inf)
        tq = float(student_t.ppf(0.975, dof))
        return sd * tq, sensitivity

    fitted = list(names)
    held: dict[str, str] = {}
    theta = np.zeros(len(fitted))
    # First at the starting model, then after each fit: hold the least sensitive weak coefficient
    # (ties: the smaller one), and go on with the rest from where the last fit ended.
    solved = False
    while fitted:
        if solved:
            theta = solve(fitted, theta)
        half, sensitivity = assess(fitted, theta)
        weak = [
            i
            for i in range(len(fitted))
            if sensitivity[i] < MIN_SENSITIVITY or (solved and not half[i] < math.log(MAX_SPAN))
        ]
        if not weak:
            if solved:
                break
            solved = True
            continue
        worst = min(weak, key=lambda i: (sensitivity[i], abs(start_values[fitted[i]]), fitted[i]))
        what = fitted[worst]
        if start_values[what] == 0:
            held[what] = "its starting value is 0, which no factor moves"
        elif sensitivity[worst] < MIN_SENSITIVITY:
            held[what] = f"Z hardly depends on it (sensitivity {sensitivity[worst]:.1e})"
        else:
            held[what] = f"interval wider than x{MAX_SPAN:g} either way"
        fitted.pop(worst)
        theta = np.delete(theta, worst)
    if not fitted:
        half = np.zeros(0)

    chain = _scaled(start, fitted, theta)
    from hte_sweep.analysis.impedance import driving_point_impedance

    z = driving_point_impedance(assemble(chain, 0.0), chain.tool_point, record.frequency)
    z0 = driving_point_impedance(assemble(start, 0.0), start.tool_point, record.frequency)
    lo_b, hi_b = math.log(low), math.log(high)
    coefficients = []
    fitted_index = {n: i for i, n in enumerate(fitted)}
    for c, c0 in zip(chain.coefficients(), start.coefficients()):
        if c.name in fitted_index:
            i = fitted_index[c.name]
            at_bound = min(theta[i] - lo_b, hi_b - theta[i]) < 1e-6
            note = "at a bound: its interval is not reliable" if at_bound else ""
            coefficients.append(
                CoefficientFit(
                    c.name, c.kind, c.units, c0.value, c.value,
                    c0.value * math.exp(theta[i] - half[i]), c0.value * math.exp(theta[i] + half[i]),
                    True, True, True, note,
                )
            )  # fmt: skip
        else:
            free_ = c.name in names
            coefficients.append(
                CoefficientFit(
                    c.name, c.kind, c.units, c0.value, c.value, c.value, c.value,
                    free_, False, not free_, held.get(c.name, ""),
                )
            )  # fmt: skip
    magnitude, phase = _errors(z, record.impedance)
    start_magnitude, start_phase = _errors(z0, record.impedance)
    notes = [f"held at its starting value, not identifiable: {n}: {why}" for n, why in held.items()]
    return FitResult(
        name=name,
        model=model,
        direction=direction,
        measured=record,
        coefficients=tuple(coefficients),
        chain=chain,
        start_chains=dict(lib.models[model]),
        impedance=z,
        start_impedance=z0,
        magnitude_error=magnitude,
        phase_error=phase,
        start_magnitude_error=start_magnitude,
        start_phase_error=start_phase,
        bounds=(low, high),
        regularisation=float(regularisation),
        label=f"{name} (fitted {model} {direction})",
        notes=notes,
    )


# ---------------------------------------------------------------------------
# The model file
# ---------------------------------------------------------------------------


def _number(x: float) -> str:
    return repr(float(x))  # shortest text that reads back as the same float (YAML 1.2: 1e-05 is a number)


def _chain_text(chain: Chain, indent: str) -> list[str]:
    def point(names, values, p):
        masses = _number(values[0]) if len(values) == 1 else "[" + ", ".join(_number(v) for v in values) + "]"
        defaults = [f"m{p + q}" for q in range(1, len(values) + 1)]
        named = "" if list(names) == defaults else (
            f", name: {names[0]}" if len(names) == 1 else ", name: [" + ", ".join(names) + "]"
        )  # fmt: skip
        return f"{{mass: {masses}{named}}}"

    points, count = [], 0
    for names, values in zip(chain.mass_names, chain.point_masses):
        points.append(point(names, values, count))
        count += len(values)
    lines = [f"{indent}points: [{', '.join(points)}]", f"{indent}elements:"]
    for e_index, e in enumerate(chain.elements, start=1):
        ends = f"[ground, {e.i + 1}]" if e.j < 0 else f"[{e.i + 1}, {e.j + 1}]"
        given = {k: v for k, v in (("k", e.k_name), ("c", e.c_name)) if v != f"{k}{e_index}"}
        named = "" if not given else ", name: {" + ", ".join(f"{k}: {v}" for k, v in given.items()) + "}"
        lines.append(f"{indent}  - {{between: {ends}, k: {_number(e.k)}, c: {_number(e.c)}{named}}}")
    lines += [f"{indent}tool_point: {chain.tool_point + 1}", f"{indent}force_point: {chain.force_point + 1}"]
    return lines


def _quoted(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def models_text(results: Sequence[FitResult]) -> str:
    """A model file defining each fit's model, checked by reading it back."""
    lines = ["# Hand-arm models fitted to measured driving-point mechanical impedance (hte-sweep fit).", "models:"]
    for r in results:
        lines += [
            f"  # {r.name}: {r.model}, direction {r.direction}, fitted to {r.measured.source}",
            f"  # rms |Z| error {r.magnitude_error:.2f} % (start {r.start_magnitude_error:.2f} %), "
            f"rms phase error {r.phase_error:.2f} deg (start {r.start_phase_error:.2f} deg)",
        ]
        lines += [f"  # {line}" for line in r.table(summary=False).splitlines()]
        lines += [
            f"  {r.name}:",
            f"    label: {_quoted(r.label)}",
            f"    description: {_quoted(r.description())}",
            "    directions:",
        ]
        for d, chain in r.start_chains.items():
            lines.append(f"      {d}:{'  # fitted' if d == r.direction else ''}")
            lines += _chain_text(r.chain if d == r.direction else chain, "        ")
    text = "\n".join(lines) + "\n"
    lib = parse_library(load_yaml(text, "fitted model file"), "fitted model file")
    for r in results:  # the file must give back the fitted numbers bitwise
        got = lib.chain(r.name, r.direction)
        if [c.value for c in got.coefficients()] != [c.value for c in r.chain.coefficients()]:
            raise AssertionError(f"the model file does not reproduce the coefficients of {r.name}")
    return text


def write_models(path: str | os.PathLike, results: Sequence[FitResult]) -> None:
    """Write the fits of ``results`` as one model file at ``path``."""
    names = [r.name for r in results]
    duplicate = next((n for n in names if names.count(n) > 1), None)
    if duplicate is not None:
        raise InputError(f"name: model {duplicate!r} twice")
    text = models_text(results)
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(text)
