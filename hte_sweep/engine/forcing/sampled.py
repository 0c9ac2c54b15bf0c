"""A force given by samples: F(t) = F0 w(t), w a cubic Hermite interpolant of a sampled record.

Internal: not part of the public API (see :mod:`hte_sweep`).

A record is w_j = w(j h) and h w'(j h) at a uniform spacing h. Between two
samples the kernels take the cubic Hermite interpolant through both values
and both slopes, whose error is fourth order in h: for a sinusoid of
angular frequency omega it is at most (omega h)^4 / 384 of its amplitude,
when the slopes are exact (``random``) or of fourth order (``recording``).
The kernels read the records from a second flat array beside their tiles,
a lane's record from the offset in its row ``sgo``; every lane may have a
record of its own (:class:`~hte_sweep.engine.kernels.lanes.Lanes` lays
them out). No phase is carried from step to step: F and dF/dt at every
time are read from the record afresh, so nothing accumulates.

A sampled force is not periodic (:meth:`Sampled.harmonics` is None): its
cases run the whole duration in equal steps, and the steady-state methods
refuse it, except the ``spectral`` integrator, for the waveforms that give
a spectrum (:meth:`Sampled.spectrum`).
"""

from __future__ import annotations

from abc import abstractmethod

import numpy as np

from hte_sweep.engine.forcing.base import Forcing

# Rows of the kernel: F0 (as the kernel runs it), 1 / h, and, set by the lanes, the record's offset,
# its last interval (beyond which the last sample is held: no read past a record) and w(0).
OFFSET_ROW, LAST_ROW, START_ROW = "sgo", "sgm", "fst"


def _hermite(tag: str, time: str, force: str, dforce: str | None) -> list[str]:
    """Lines giving ``force`` (and ``dforce``) = F0 times the interpolant (and its derivative) at ``time``."""
    lines = [
        f"x_{tag} = ({time}) * sgi",
        f"j_{tag} = min(int(x_{tag}), int(sgm))",
        f"s_{tag} = x_{tag} - j_{tag}",
        f"k_{tag} = int(sgo) + 2 * j_{tag}",
        f"p0_{tag} = sig[k_{tag}]",
        f"d0_{tag} = sig[k_{tag} + 1]",
        f"p1_{tag} = sig[k_{tag} + 2]",
        f"d1_{tag} = sig[k_{tag} + 3]",
        f"c2_{tag} = 3.0 * (p1_{tag} - p0_{tag}) - 2.0 * d0_{tag} - d1_{tag}",
        f"c3_{tag} = 2.0 * (p0_{tag} - p1_{tag}) + d0_{tag} + d1_{tag}",
        f"{force} = fa * fma(s_{tag}, fma(s_{tag}, fma(s_{tag}, c3_{tag}, c2_{tag}), d0_{tag}), p0_{tag})",
    ]
    if dforce is not None:
        lines.append(f"{dforce} = fa * sgi * fma(s_{tag}, fma(s_{tag}, 3.0 * c3_{tag}, 2.0 * c2_{tag}), d0_{tag})")
    return lines


def interpolate(table: np.ndarray, h: float, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(w, dw/dt) at times ``t`` of the record ``table`` ((samples, 2): w_j and h w'_j) of spacing ``h``,
    as the kernels interpolate it."""
    x = np.asarray(t, dtype=float) / h
    j = np.minimum(x.astype(np.int64), len(table) - 2)
    s = x - j
    p0, d0, p1, d1 = table[j, 0], table[j, 1], table[j + 1, 0], table[j + 1, 1]
    c2 = 3.0 * (p1 - p0) - 2.0 * d0 - d1
    c3 = 2.0 * (p0 - p1) + d0 + d1
    return p0 + s * (d0 + s * (c2 + s * c3)), (d0 + s * (2.0 * c2 + 3.0 * s * c3)) / h


class Sampled(Forcing):
    """A force read from a sampled record (see the module docstring)."""

    sampled = True

    @abstractmethod
    def spacing(self) -> float:
        """h [s], the spacing of the record's samples."""

    @abstractmethod
    def table(self) -> np.ndarray:
        """The record, (samples, 2): w_j and h w'_j, j = 0 .. past the end of the duration by two samples."""

    def harmonics(self, frequency):
        return None

    def steady_components(self, frequency, amplitude):
        return []

    def kernel_components(self, frequency, amplitude):
        return []

    def phase_names(self):
        return []

    def kernel_key(self) -> str:
        return "sampled"

    def param_rows(self) -> list[str]:
        return ["fa", "sgi", OFFSET_ROW, LAST_ROW, START_ROW]

    def parameters(self, frequency, amplitude, dt):
        n = np.shape(amplitude)
        return {"fa": amplitude, "sgi": np.full(n, 1.0 / self.spacing())}

    def node_rows(self):
        return [("fv", "fv_0", "fv_1"), ("fd", "fd_0", "fd_1")]

    def resync_lines(self) -> list[str]:
        return _hermite("f0", "n * dt", "fv_0", "fd_0")

    def scratch_rows(self) -> list[str]:
        return ["pfm", "pf1", "pd1"]

    def prestep_lines(self) -> list[str]:
        return _hermite("fm", "(n + 0.5) * dt", "pfm", None) + _hermite("f1", "(n + 1) * dt", "pf1", "pd1")

    def step_lines(self) -> list[str]:
        return self.node_force_lines() + [
            "forcem = pfm",
            "force1 = pf1",
            "dforce1 = pd1",
            "fv_1 = force1",
            "fd_1 = dforce1",
        ]

    def node_force_lines(self) -> list[str]:
        return ["force0 = fv_0", "dforce0 = fd_0"]

    def start_force(self, params):
        return params["fa"] * params[START_ROW]

    def end_force(self, state, params):
        return state["fv"], state["fd"]

    def lines(self, frequency: float) -> tuple[np.ndarray, np.ndarray]:
        """``(omega, |F|^2)`` at unit F0 of the force's spectral lines (its record's Fourier series
        over the duration): the mean square is sum |F|^2 / 2."""
        w = self.window()
        n = len(w)
        coefficients = np.fft.rfft(w) / n
        k = np.arange(1, len(coefficients))
        squared = 4.0 * np.abs(coefficients[1:]) ** 2
        if n % 2 == 0:
            squared[-1] /= 2.0  # the Nyquist line is real: its mean square is |c|^2, not 2 |c|^2
        omega = 2 * np.pi * k / (n * self.spacing())
        keep = squared > 0
        return omega[keep], squared[keep]

    @abstractmethod
    def record_samples(self) -> int:
        """Samples of :meth:`table` (what a lane's record takes: 16 bytes each)."""

    @abstractmethod
    def period_samples(self) -> int:
        """Samples of the record that span the duration (its Fourier series' period)."""

    def window(self) -> np.ndarray:
        """The samples w_j of the counted time, the duration (after any settling time), one period of
        the spectral lines."""
        return self.table()[: self.period_samples(), 0]
