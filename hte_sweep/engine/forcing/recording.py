"""The forcing kind ``recording``: a force recorded on a tool, read from a CSV or WAV file.

Internal: not part of the public API (see :mod:`hte_sweep`).

``{recording: {file: force.csv}}``, relative to the config file: a header row
and the columns ``time`` [s] and ``force`` (relative to F0: the case's
``amplitude`` multiplies it). Times start anywhere (the first is t = 0),
increase strictly and are uniformly spaced (to 1e-3 of a step, as printed
times round). A ``.wav`` file works too: mono, its samples taken at the
file's rate, integer PCM scaled to +-1 at full scale and floating-point
samples as they are.

The kernels interpolate the samples by cubic Hermite interpolation with
fourth-order finite-difference slopes (second-order ones at both ends): an
error of fourth order in the spacing h, about (2 pi f h)^4 / 384 of a sampled
sinusoid's amplitude (3e-5 at 20 samples per period; tests/test_random.py
measures it). A recording shorter than the study's settling time and
duration is refused (the settling time is rounded up to whole steps: a
recording a step longer than both is safe), a longer one is cut. With
``dt: auto`` the step resolves the recording's highest frequency with
power: the one below which :data:`POWER_SHARE` of its mean square lies.

``sha256``, optional, is the digest of the file's bytes: given, a file that
changed since is refused (the definition a store records carries it).
"""

from __future__ import annotations

import hashlib
import io
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from hte_sweep.engine.forcing.base import ForcingKind
from hte_sweep.engine.forcing.csvfile import number_columns
from hte_sweep.engine.forcing.sampled import Sampled
from hte_sweep.errors import InputError

MAX_RECORDING_BYTES = 200_000_000
UNIFORM_TOLERANCE = 1e-3  # of a step: times as a CSV file prints them
POWER_SHARE = 0.9999
RECORDING_KEYS = ("file", "sha256")


def slopes(w: np.ndarray) -> np.ndarray:
    """h w' at the samples ``w``: fourth-order central differences, second order at the ends.

    >>> slopes(np.arange(6.0) ** 2).tolist()  # h w' of t^2 at t = 0 .. 5 (h = 1) is 2 t
    [0.0, 2.0, 4.0, 6.0, 8.0, 10.0]
    """
    d = np.empty_like(w)
    d[2:-2] = (w[:-4] - 8.0 * w[1:-3] + 8.0 * w[3:-1] - w[4:]) / 12.0
    d[0] = (-3.0 * w[0] + 4.0 * w[1] - w[2]) / 2.0
    d[1] = (w[2] - w[0]) / 2.0
    d[-2] = (w[-1] - w[-3]) / 2.0
    d[-1] = (3.0 * w[-1] - 4.0 * w[-2] + w[-3]) / 2.0
    return d


def _csv(path: Path, where: str) -> tuple[float, np.ndarray]:
    shown, columns, lines = number_columns(path, where, ("time", "force"), "sample", MAX_RECORDING_BYTES)
    time = np.asarray(columns["time"])
    if len(time) < 2:
        raise InputError(
            f"{where}: {shown} has {len(time)} sample{'s' if len(time) != 1 else ''}; a recording needs at least 2"
        )
    steps = np.diff(time)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise InputError(
            f"{where}: {shown} line {lines[k]}: time must increase strictly, got {time[k]:g} after {time[k - 1]:g}"
        )
    h = (time[-1] - time[0]) / (len(time) - 1)
    off = np.flatnonzero(np.abs(steps - h) > UNIFORM_TOLERANCE * h)
    if off.size:
        k = int(off[0]) + 1
        raise InputError(
            f"{where}: {shown} line {lines[k]}: samples must be uniformly spaced; a step of {steps[k - 1]:g} s "
            f"against {h:g} s on average"
        )
    return float(h), np.asarray(columns["force"])


def _wav(data: bytes, shown: str, where: str) -> tuple[float, np.ndarray]:
    import scipy.io.wavfile

    try:
        rate, samples = scipy.io.wavfile.read(io.BytesIO(data))
    except (ValueError, EOFError) as exc:
        raise InputError(f"{where}: {shown} is not a WAV file scipy can read ({exc})") from None
    if samples.ndim != 1:
        raise InputError(f"{where}: {shown} has {samples.shape[1]} channels; give a mono recording")
    full_scale = {
        np.dtype("uint8"): (128.0, 128.0),
        np.dtype("int16"): (0.0, 32768.0),
        np.dtype("int32"): (0.0, 2.0**31),
    }
    if samples.dtype in full_scale:
        offset, scale = full_scale[samples.dtype]
        force = (samples.astype(float) - offset) / scale
    elif samples.dtype.kind == "f":
        force = samples.astype(float)
    else:
        raise InputError(f"{where}: {shown} has samples of type {samples.dtype}; give PCM or floating-point samples")
    if len(force) < 2:
        raise InputError(
            f"{where}: {shown} has {len(force)} sample{'s' if len(force) != 1 else ''}; a recording needs at least 2"
        )
    if not np.all(np.isfinite(force)):
        raise InputError(f"{where}: {shown} sample {int(np.argmin(np.isfinite(force)))}: not a finite number")
    if not rate > 0:
        raise InputError(f"{where}: {shown} has a sample rate of {rate}; it must be positive")
    return 1.0 / float(rate), force


def read_recording(path: Path, where: str) -> tuple[float, np.ndarray, str]:
    """(spacing [s], samples, sha256 of the file) of the recording ``path``."""
    shown = repr(str(path))
    if path.suffix.lower() == ".wav":
        try:
            data = path.read_bytes() if path.is_file() else None
        except OSError as exc:
            raise InputError(f"{where}: cannot read {shown}: {exc.strerror or exc}") from None
        if data is None:
            raise InputError(f"{where}: cannot read {shown}: no such file")
        h, force = _wav(data, shown, where)
    else:
        h, force = _csv(path, where)
    return h, force, hashlib.sha256(path.read_bytes()).hexdigest()


@dataclass(frozen=True)
class RecordedForce(Sampled):
    """The force of a recording (see the module docstring), cut to the study's ``duration``."""

    name: str
    path: str
    step: float
    samples: np.ndarray = field(compare=False, repr=False)
    digest: str
    duration: float | None = None
    settle: float = 0.0

    def for_duration(self, duration: float, settle: float = 0.0) -> RecordedForce:
        length = self.step * (len(self.samples) - 1)
        if settle + duration > length * (1 + 1e-9):
            with_settle = f" and settle {settle:g} s" if settle else ""
            raise InputError(
                f"duration: {duration:g} s{with_settle} is longer than the recording of forcing.{self.name} "
                f"({length:g} s, {len(self.samples):,} samples); shorten the duration or give a longer recording"
            )
        return replace(self, duration=float(duration), settle=float(settle))

    def window(self) -> np.ndarray:
        first = round(self.settle / self.step)
        return self.samples[first : first + self.period_samples()]

    def spacing(self) -> float:
        return self.step

    def record_samples(self) -> int:
        return len(self.samples) + 2

    def period_samples(self) -> int:
        assert self.duration is not None, "a recording is bound to the study's duration"
        return max(2, math.floor(self.duration / self.step + 1e-9))

    def table(self) -> np.ndarray:
        w = self.samples
        table = np.stack([w, slopes(w)], axis=1)
        # Two samples past the end for the interpolation at the last node: the last held.
        return np.concatenate([table, np.repeat(table[-1:] * [1.0, 0.0], 2, axis=0)])

    def highest_frequency(self, frequency):
        n = len(self.samples)
        power = np.abs(np.fft.rfft(self.samples - self.samples.mean())) ** 2
        share = np.cumsum(power[1:]) / max(power[1:].sum(), np.finfo(float).tiny)
        k = int(np.searchsorted(share, POWER_SHARE)) + 1
        top = max(k, 1) / (n * self.step)
        shape = np.shape(frequency)
        return top if not shape else np.full(shape, top)

    def frequency_span(self, frequency: float) -> list[float]:
        return [float(self.highest_frequency(frequency))]

    def peak(self) -> float:
        return float(np.max(np.abs(self.samples))) or 1.0

    def definition(self) -> dict:
        return {"recording": {"file": self.path, "sha256": self.digest}}


class Recording(ForcingKind):
    name = "recording"
    keys = RECORDING_KEYS
    summary = (
        "a recorded force: `file`, a CSV file with the columns `time` [s] and `force` (relative to F0), "
        "uniformly sampled, or a mono WAV file; optionally `sha256`, the file's digest"
    )

    def parse(self, name: str, value, where: str, base_dir: Path) -> RecordedForce:
        section = self.section(value, where)
        name_ = section.get("file")
        if not isinstance(name_, str) or not name_:
            raise InputError(f"{where}.file: expected a file name, got {name_!r}")
        path = Path(name_)
        path = path if path.is_absolute() else base_dir / path
        h, samples, digest = read_recording(path, f"{where}.file")
        expected = section.get("sha256")
        if expected is not None and expected != digest:
            raise InputError(f"{where}.sha256: {str(path)!r} has changed since (its sha256 is {digest[:12]}...)")
        return RecordedForce(name, str(path.resolve()), h, samples, digest)
