"""The forcing kind ``random``: a stationary Gaussian force of a given one-sided PSD shape.

Internal: not part of the public API (see :mod:`hte_sweep`).

``{random: {band: [f_lo, f_hi]} or {third_octaves: {25: 1.0, ...}} or {spectrum: ...},
rms: r, realisations: R, seed: s}``. The PSD shape is normalised so that the
force's rms is r F0 (r defaults to 1/sqrt(2), the rms of F0 sin): every
energy still scales as F0^2.

How a realisation is made (FFT synthesis of periodic Gaussian noise): over
the study's duration T, the lines f_k = k / T inside the spectrum each get
a cosine and a sine of independent Gaussian amplitudes of variance
S(f_k) / T, the discrete sum normalised so that the expected mean square
is r^2 exactly. The force is then a Gaussian process, stationary over the
ensemble, band-limited to the spectrum and periodic with period T (the
duration is one period: nothing repeats within a case). It is sampled with
its exact derivative by an inverse FFT at :data:`SAMPLES_PER_TOP` samples
per period of the spectrum's top frequency and interpolated by the kernels
(cubic Hermite, :mod:`.sampled`): an error below (2 pi / 20)^4 / 384 = 2.5e-5
of a line's amplitude. Realisation j of seed s draws from numpy's PCG64
seeded by the sequence (s, j): a realisation's force depends on nothing
else (not the batch, the worker, the model or the other realisations), and
every model, direction and tool mass of one realisation feels the same
force. Two random waveforms of one seed draw the same numbers line by line:
of one spectrum they have the same records, of two spectra strongly
correlated ones (give them different seeds for independent forces).

>>> w = parse_random("noise", {"band": [25, 200], "realisations": 4, "seed": 1}, "forcing.noise.random")
>>> w.realisations, w.highest_frequency(30.0), round(w.rms, 6)
(4, 200.0, 0.707107)
>>> parse_random("noise", {"band": [200, 25]}, "forcing.noise.random")
Traceback (most recent call last):
...
hte_sweep.errors.InputError: forcing.noise.random.band: f_lo must be below f_hi, got [200, 25]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np
import scipy.fft

from hte_sweep.engine.forcing.base import ForcingKind
from hte_sweep.engine.forcing.components import number
from hte_sweep.engine.forcing.csvfile import number_columns
from hte_sweep.engine.forcing.sampled import Sampled
from hte_sweep.errors import InputError

SAMPLES_PER_TOP = 20  # samples of a record per period of the spectrum's highest frequency
MAX_REALISATIONS = 10_000
MAX_SPECTRUM_POINTS = 100_000
DEFAULT_RMS = 1.0 / math.sqrt(2.0)  # of F0 sin(2 pi f t)
RANDOM_KEYS = ("band", "third_octaves", "spectrum", "rms", "realisations", "seed")
SHAPES = ("band", "third_octaves", "spectrum")
# Gauss-Legendre nodes per piece of the spectrum's quadrature, and the widest piece, relative to its
# lower edge: the responses of the hand-arm systems vary by far less than 1 % over 1 % in frequency.
QUADRATURE_NODES = 8
PIECE_WIDTH = 0.01
THIRD_OCTAVE_TOLERANCE = 0.03  # a nominal centre within 3 % of 10^(n/10) Hz is band n


def third_octave_band(nominal: float) -> int:
    """n of the band whose true centre 10^(n/10) Hz is within 3 % of ``nominal``, or -1.

    >>> third_octave_band(31.5), third_octave_band(25), third_octave_band(30)
    (15, 14, -1)
    """
    n = round(10 * math.log10(nominal))
    return n if abs(10 ** (n / 10) / nominal - 1) <= THIRD_OCTAVE_TOLERANCE else -1


@dataclass(frozen=True)
class Spectrum:
    """A one-sided PSD, linear between breakpoints within each segment, zero outside all of them.

    ``segments`` are (f_a, f_b, s_a, s_b), f_a < f_b, in increasing order and not overlapping;
    :meth:`normalised` scales it to a unit integral.
    """

    segments: tuple[tuple[float, float, float, float], ...]

    @cached_property
    def _arrays(self):
        return tuple(np.array(col, dtype=float) for col in zip(*self.segments))

    def integral(self) -> float:
        fa, fb, sa, sb = self._arrays
        return float(np.sum(0.5 * (sa + sb) * (fb - fa)))

    def scaled(self, factor: float) -> Spectrum:
        return Spectrum(tuple((a, b, factor * p, factor * q) for a, b, p, q in self.segments))

    def normalised(self) -> Spectrum:
        return self.scaled(1.0 / self.integral())

    @property
    def _powered(self):
        return [seg for seg in self.segments if seg[2] > 0 or seg[3] > 0]

    @property
    def lowest(self) -> float:
        """The lowest frequency [Hz] with power."""
        return self._powered[0][0]

    @property
    def highest(self) -> float:
        """The highest frequency [Hz] with power."""
        return self._powered[-1][1]

    def density(self, f) -> np.ndarray:
        """S(f) (0 outside the segments; a breakpoint belongs to the segment it starts)."""
        f = np.asarray(f, dtype=float)
        fa, fb, sa, sb = self._arrays
        k = np.searchsorted(fa, f, side="right") - 1
        inside = (k >= 0) & (f < fb[np.clip(k, 0, None)])
        k = np.clip(k, 0, None)
        s = sa[k] + (sb[k] - sa[k]) * (f - fa[k]) / (fb[k] - fa[k])
        return np.where(inside, s, 0.0)

    def quadrature(self) -> tuple[np.ndarray, np.ndarray]:
        """Nodes f_q [Hz] and weights w_q with sum_q w_q g(f_q) = int S g df for a smooth g: Gauss-Legendre
        on pieces of each segment at most :data:`PIECE_WIDTH` of their lower edge wide (and 1 Hz
        below 100 Hz), exact for S itself."""
        x, w = np.polynomial.legendre.leggauss(QUADRATURE_NODES)
        nodes, weights = [], []
        for a, b, sa, sb in self._powered:
            width = max(PIECE_WIDTH * a, 1.0) if a > 0 else 1.0
            pieces = max(1, math.ceil((b - a) / width))
            edges = np.linspace(a, b, pieces + 1)
            lo, hi = edges[:-1, None], edges[1:, None]
            f = 0.5 * (lo + hi) + 0.5 * (hi - lo) * x[None, :]
            s = sa + (sb - sa) * (f - a) / (b - a)
            nodes.append(f.ravel())
            weights.append((0.5 * (hi - lo) * w[None, :] * s).ravel())
        return np.concatenate(nodes), np.concatenate(weights)

    def definition(self) -> dict:
        """The spectrum as the ``spectrum`` key takes it inline: breakpoints ``hz`` and ``psd`` (of a
        spectrum read from points, whose segments join)."""
        hz = [a for a, _, _, _ in self.segments] + [self.segments[-1][1]]
        psd = [sa for _, _, sa, _ in self.segments] + [self.segments[-1][3]]
        return {"hz": hz, "psd": psd}


def _band(value, where: str) -> Spectrum:
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise InputError(f"{where}: expected [f_lo, f_hi] in Hz, got {value!r}")
    lo = number(value[0], f"{where}[0]", non_negative=True)
    hi = number(value[1], f"{where}[1]", positive=True)
    if not lo < hi:
        raise InputError(f"{where}: f_lo must be below f_hi, got {list(value)!r}")
    return Spectrum(((lo, hi, 1.0, 1.0),))


def _third_octaves(value, where: str) -> Spectrum:
    if not isinstance(value, dict) or not value:
        raise InputError(f"{where}: expected a mapping of band centres [Hz] to relative levels, such as {{25: 1.0}}")
    bands: dict[int, float] = {}
    for key, level in value.items():
        try:
            centre = float(key)
        except (TypeError, ValueError):
            raise InputError(f"{where}: band centre {key!r} is not a number") from None
        at = f"{where}[{key}]"
        n = third_octave_band(centre) if math.isfinite(centre) and centre > 0 else -1
        if n < 0:
            raise InputError(f"{at}: {key} Hz is no 1/3-octave band centre (10^(n/10) Hz: ..., 20, 25, 31.5, 40, ...)")
        if n in bands:
            raise InputError(f"{at}: band {10 ** (n / 10):.4g} Hz is given twice")
        bands[n] = number(level, at, non_negative=True)
    if not any(bands.values()):
        raise InputError(f"{where}: every level is 0; give at least one band a level")
    segments = []
    for n in sorted(bands):
        if bands[n] == 0:
            continue
        lo, hi = 10 ** ((n - 0.5) / 10), 10 ** ((n + 0.5) / 10)
        density = bands[n] ** 2 / (hi - lo)  # a level is the band's relative rms
        segments.append((lo, hi, density, density))
    return Spectrum(tuple(segments))


def _points(hz, psd, where: str, shown=lambda k, column: f"[{k}]") -> Spectrum:
    """The spectrum of breakpoints ``hz`` (strictly increasing) and ``psd`` (zero or positive)."""
    if len(hz) < 2:
        raise InputError(f"{where}: a spectrum needs at least 2 points, got {len(hz)}")
    if len(hz) > MAX_SPECTRUM_POINTS:
        raise InputError(f"{where}: {len(hz):,} points; a spectrum may have at most {MAX_SPECTRUM_POINTS:,}")
    for k in range(1, len(hz)):
        if not hz[k] > hz[k - 1]:
            raise InputError(f"{where}{shown(k, 'hz')}: hz must increase strictly, got {hz[k]:g} after {hz[k - 1]:g}")
    if not any(p > 0 for p in psd):
        raise InputError(f"{where}: every psd value is 0; give a spectrum with power")
    return Spectrum(tuple((hz[k], hz[k + 1], psd[k], psd[k + 1]) for k in range(len(hz) - 1)))


def _spectrum_file(path: Path, where: str) -> Spectrum:
    shown, values, lines = number_columns(path, where, ("hz", "psd"), "point")
    for column in ("hz", "psd"):
        for k, x in enumerate(values[column]):
            if x < 0:
                raise InputError(
                    f"{where}: {shown} line {lines[k]}, column {column}: must be zero or positive, got {x:g}"
                )
    return _points(values["hz"], values["psd"], f"{where}: {shown}", lambda k, column: f" line {lines[k]}")


def _spectrum(value, where: str, base_dir: Path) -> Spectrum:
    if isinstance(value, dict) and set(value) == {"file"}:
        name = value["file"]
        if not isinstance(name, str) or not name:
            raise InputError(f"{where}.file: expected a file name, got {name!r}")
        path = Path(name)
        return _spectrum_file(path if path.is_absolute() else base_dir / path, f"{where}.file")
    if isinstance(value, dict) and set(value) == {"hz", "psd"}:
        hz, psd = value["hz"], value["psd"]
        if not isinstance(hz, list) or not isinstance(psd, list) or len(hz) != len(psd):
            raise InputError(f"{where}: hz and psd must be lists of one length")
        hz = [number(x, f"{where}.hz[{k}]", non_negative=True) for k, x in enumerate(hz)]
        psd = [number(x, f"{where}.psd[{k}]", non_negative=True) for k, x in enumerate(psd)]
        return _points(hz, psd, where, lambda k, column: f".hz[{k}]")
    raise InputError(
        f"{where}: expected {{file: psd.csv}} (columns hz, psd) or {{hz: [...], psd: [...]}}, got {value!r}"
    )


def _count(value, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise InputError(f"{where}: expected a whole number, got {value!r}")
    if not 1 <= value <= MAX_REALISATIONS:
        raise InputError(f"{where}: must be between 1 and {MAX_REALISATIONS:,}, got {value!r}")
    return value


def parse_random(name: str, value, where: str, base_dir: Path = Path(".")) -> RandomForce:
    """The waveform ``name`` of the ``random`` section ``value``."""
    section = Random().section(value, where)
    shapes = [key for key in SHAPES if key in section]
    if len(shapes) != 1:
        raise InputError(
            f"{where}: give one of band, third_octaves or spectrum"
            + (f", not {' and '.join(shapes)}" if shapes else "")
        )
    (shape,) = shapes
    at = f"{where}.{shape}"
    spectrum = {
        "band": lambda: _band(section["band"], at),
        "third_octaves": lambda: _third_octaves(section["third_octaves"], at),
        "spectrum": lambda: _spectrum(section["spectrum"], at, base_dir),
    }[shape]()
    rms = number(section.get("rms", DEFAULT_RMS), f"{where}.rms", positive=True)
    count = _count(section.get("realisations", 1), f"{where}.realisations")
    seed = section.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"{where}.seed: expected a whole number, zero or positive, got {seed!r}")
    source = dict(section)
    if shape == "spectrum":  # the points themselves, not the file: a store holds what it was run with
        source["spectrum"] = spectrum.definition()
    elif shape == "third_octaves":
        source["third_octaves"] = {f"{float(c):g}": level for c, level in section["third_octaves"].items()}
    return RandomForce(name, spectrum.normalised(), rms, count, seed, source={"random": source})


@dataclass(frozen=True)
class RandomForce(Sampled):
    """A Gaussian force of PSD ``rms^2 shape`` (``shape`` of unit integral); see the module docstring.

    The waveform of a study is the ensemble (``index`` None), bound to the
    study's ``duration``; :meth:`realisation` gives one of its records.
    """

    name: str
    shape: Spectrum
    rms: float
    count: int
    seed: int
    source: dict = field(default_factory=dict, compare=False, hash=False)  # its definition, as parsed
    duration: float | None = None
    settle: float = 0.0  # the record spans settle + duration, periodic with period duration
    index: int | None = None

    def for_duration(self, duration: float, settle: float = 0.0) -> RandomForce:
        return replace(self, duration=float(duration), settle=float(settle))

    @property
    def realisations(self) -> int:  # type: ignore[override]  # a property of the count
        return self.count

    def realisation(self, index: int) -> RandomForce:
        return replace(self, index=int(index))

    def spectrum(self) -> Spectrum:
        return self.shape.scaled(self.rms**2)

    def highest_frequency(self, frequency):
        shape = np.shape(frequency)
        return self.shape.highest if not shape else np.full(shape, self.shape.highest)

    def frequency_span(self, frequency: float) -> list[float]:
        return [self.shape.lowest, self.shape.highest]

    def definition(self) -> dict:
        return self.source

    def peak(self) -> float:
        return 5.0 * self.rms  # a Gaussian force beyond 5 sigma is rare; only its order matters here

    @property
    def period(self) -> float:
        """The record's period [s], the study's duration."""
        assert self.duration is not None, "a random force is bound to the study's duration"
        return self.duration

    def _samples(self) -> int:
        n = scipy.fft.next_fast_len(math.ceil(self.period * SAMPLES_PER_TOP * self.shape.highest), real=True)
        return n + n % 2

    def spacing(self) -> float:
        return self.period / self._samples()

    def period_samples(self) -> int:
        return self._samples()

    def record_samples(self) -> int:
        return math.ceil((self.settle + self.period) / self.spacing() - 1e-9) + 3

    def line_count(self) -> int:
        """The lines k / T of a record inside the spectrum."""
        k = np.arange(1, self._samples() // 2)
        return int(np.count_nonzero(self.shape.density(k / self.period) > 0))

    def table(self) -> np.ndarray:
        assert self.index is not None, "a record is of one realisation"
        n, period = self._samples(), self.period
        k = np.arange(1, n // 2)
        density = self.shape.density(k / period)
        inside = density > 0
        k, density = k[inside], density[inside]
        variance = density / period
        variance *= self.rms**2 / variance.sum()  # the expected mean square is rms^2, exactly
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([self.seed, self.index])))
        a, b = rng.standard_normal((2, len(k))) * np.sqrt(variance)
        spectrum = np.zeros(n // 2 + 1, dtype=complex)
        spectrum[k] = (a - 1j * b) * (n / 2)
        w = np.fft.irfft(spectrum, n)
        h = period / n
        dw = np.fft.irfft(spectrum * (2j * np.pi * np.arange(n // 2 + 1) / period), n) * h
        wrap = np.arange(self.record_samples()) % n  # one period, then it again
        return np.stack([w[wrap], dw[wrap]], axis=1)

    def lines(self, frequency: float) -> tuple[np.ndarray, np.ndarray]:
        if self.index is not None:
            return super().lines(frequency)
        nodes, weights = self.spectrum().quadrature()
        return 2 * np.pi * nodes, 2.0 * weights


class Random(ForcingKind):
    name = "random"
    keys = RANDOM_KEYS
    summary = (
        "a stationary Gaussian force: one of `band: [f_lo, f_hi]` (flat), `third_octaves: {25: 1.0, ...}` "
        "(band rms levels) or `spectrum: {file: psd.csv}` (columns hz, psd); `rms` relative to F0 "
        "(default 1/sqrt(2)), `realisations` (default 1) and `seed` (default 0)"
    )

    def parse(self, name: str, value, where: str, base_dir: Path) -> RandomForce:
        return parse_random(name, value, where, base_dir)
