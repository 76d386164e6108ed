"""Receptance identification from time series: periodic multisine and H1 estimators.

The user-facing check of a track FMU: drive it with a broadband force through a
co-simulation master, read the rail displacement, and recover the receptance
H(f) = displacement / force [m/N] to compare with the analytical solution.

    ms = design_multisine(20.0, 2000.0, step_size=2e-5)        # lines every 5 Hz
    force = ms.signal(4)                                       # [N], held per step
    f, h = receptance_from_multisine(ms, force, displacement)  # [Hz], [m/N]

Multisine (preferred): once the transient has died out, the ratio of the DFTs of one
period of response and force at the excited lines is exact (no leakage, no window);
Schroeder phases keep the crest factor low.  The zero-order hold of the master (sinc(f h)
and a half-step delay) is divided out exactly (:func:`zero_order_hold_factor`); its
aliases are not (``docs/time_stepping.md`` gives their size).  Timing: a master reads the
outputs after each doStep, so ``response[k]`` is the value one step after ``force[k]``
(``timing="end"``, the default).  H1 (:func:`h1_receptance`) is the alternative for random
excitation, with leakage and variance the multisine has not.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal as sig

__all__ = [
    "Multisine",
    "design_multisine",
    "zero_order_hold_factor",
    "receptance_from_multisine",
    "periodicity_error",
    "h1_receptance",
]


@dataclass(frozen=True)
class Multisine:
    """A periodic multisine force held per communication step.

    step_size h [s]; samples_per_period N; lines: DFT bin numbers k_l (0 < k_l < N/2);
    amplitudes A_l [N]; phases phi_l [rad]."""

    step_size: float
    samples_per_period: int
    lines: np.ndarray
    amplitudes: np.ndarray
    phases: np.ndarray

    @property
    def period(self) -> float:
        """T = N h [s]."""
        return self.samples_per_period * self.step_size

    @property
    def frequency_resolution(self) -> float:
        """df = 1 / T [Hz]."""
        return 1.0 / self.period

    @property
    def frequencies(self) -> np.ndarray:
        """Excited frequencies f_l = k_l df [Hz]."""
        return self.lines * self.frequency_resolution

    @property
    def rms(self) -> float:
        """RMS value of the force [N]."""
        return float(np.sqrt(np.sum(self.amplitudes**2) / 2))

    def signal(self, n_periods: int = 1) -> np.ndarray:
        """Force samples u_k [N], k = 0 .. n_periods N - 1 (each held over one step)."""
        n = self.samples_per_period
        spectrum = np.zeros(n // 2 + 1, dtype=complex)
        spectrum[self.lines] = 0.5 * n * self.amplitudes * np.exp(1j * self.phases)
        one = np.fft.irfft(spectrum, n)
        return np.tile(one, int(n_periods))


def design_multisine(f_min: float, f_max: float, step_size: float, *, frequency_resolution: float = 5.0,
                     n_lines: int | None = None, rms: float = 1.0e4, phases: str = "schroeder",
                     seed: int | None = None) -> Multisine:
    """Flat-amplitude multisine from f_min to f_max [Hz] for communication step h [s].

    frequency_resolution df [Hz] (1 / period; must give an integer number of steps per
    period); n_lines: number of log-spaced lines (None: every line of the band); rms:
    force RMS [N]; phases: 'schroeder' (low crest factor) or 'random' (uniform, ``seed``).
    """
    if not (math.isfinite(step_size) and step_size > 0):
        raise ValueError(f"step_size must be positive and finite [s], got {step_size!r}")
    if not (0 < f_min < f_max):
        raise ValueError(f"need 0 < f_min < f_max [Hz], got f_min={f_min!r}, f_max={f_max!r}")
    if not f_max < 0.5 / step_size:
        raise ValueError(f"f_max={f_max!r} Hz must lie below the Nyquist frequency {0.5 / step_size:g} Hz "
                         f"of step_size={step_size!r} s")
    n = 1.0 / (frequency_resolution * step_size)
    if abs(n - round(n)) > 1e-6 * n:
        raise ValueError(f"1 / (frequency_resolution * step_size) = {n!r} must be an integer number of steps")
    n = int(round(n))
    k_min, k_max = int(math.ceil(f_min / frequency_resolution - 1e-9)), int(math.floor(f_max / frequency_resolution + 1e-9))
    if k_min < 1 or k_max <= k_min:
        raise ValueError(f"the band {f_min}-{f_max} Hz holds fewer than two lines at df={frequency_resolution} Hz")
    if n_lines is None:
        lines = np.arange(k_min, k_max + 1)
    else:
        lines = np.unique(np.round(np.geomspace(k_min, k_max, int(n_lines))).astype(int))
    count = lines.size
    if phases == "schroeder":
        idx = np.arange(1, count + 1)
        phi = -np.pi * idx * (idx - 1) / count
    elif phases == "random":
        phi = np.random.default_rng(seed).uniform(0, 2 * np.pi, count)
    else:
        raise ValueError(f"phases must be 'schroeder' or 'random', got {phases!r}")
    amp = np.full(count, rms * np.sqrt(2.0 / count))
    return Multisine(float(step_size), n, lines, amp, phi)


def zero_order_hold_factor(frequencies_hz, step_size: float, timing: str = "end") -> np.ndarray:
    """What a zero-order-held input does to a response identified from samples (n = 0
    term): sinc(f h) exp(-i pi f h) for responses sampled at the step start t_k
    (``timing="start"``), sinc(f h) exp(+i pi f h) for responses read after the step
    (``timing="end"``, sample k at t_{k+1}).  f [Hz], h [s]; dimensionless."""
    f = np.asarray(frequencies_hz, dtype=float)
    if timing == "start":
        sign = -1.0
    elif timing == "end":
        sign = 1.0
    else:
        raise ValueError(f"timing must be 'start' or 'end', got {timing!r}")
    return np.sinc(f * step_size) * np.exp(sign * 1j * np.pi * f * step_size)


def _periods(x, n, count):
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size < n * count:
        raise ValueError(f"need at least {count} whole periods of {n} samples, got {x.size} samples")
    return x[x.size - n * count:].reshape(count, n)


def receptance_from_multisine(multisine: Multisine, force, response, *, n_periods: int = 1,
                              timing: str = "end", correct_hold: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Receptance [m/N] at the multisine lines from the last ``n_periods`` whole periods
    of force samples [N] and response samples [m] (periodic steady state; check with
    :func:`periodicity_error`).  Returns (frequencies [Hz], H).  The force used is the
    measured sequence (what the FMU got), so force and response must be aligned as
    described by ``timing``.  ``correct_hold`` divides by :func:`zero_order_hold_factor`."""
    n = multisine.samples_per_period
    u = _periods(force, n, n_periods).mean(axis=0)
    y = _periods(response, n, n_periods).mean(axis=0)
    U = np.fft.rfft(u)[multisine.lines]
    Y = np.fft.rfft(y)[multisine.lines]
    h = Y / U
    f = multisine.frequencies
    if correct_hold:
        h = h / zero_order_hold_factor(f, multisine.step_size, timing)
    return f, h


def periodicity_error(multisine: Multisine, response) -> float:
    """Largest relative change of the response spectrum at the lines between the last
    two periods, max |Y_last - Y_previous| / |Y_last| [-]: how far from the periodic
    steady state the last period still is."""
    n = multisine.samples_per_period
    y = _periods(response, n, 2)
    Y = np.fft.rfft(y, axis=1)[:, multisine.lines]
    return float(np.max(np.abs(Y[1] - Y[0]) / np.abs(Y[1])))


def h1_receptance(force, response, step_size: float, *, nperseg: int = 4096, timing: str = "end",
                  correct_hold: bool = True, window: str = "hann") -> tuple[np.ndarray, np.ndarray]:
    """H1 estimate S_uy / S_uu [m/N] (scipy.signal.csd / welch) from a broadband held
    force [N] and the response [m] sampled every step h [s].  Returns (frequencies [Hz]
    from 0 to 1/(2h), H1); the hold correction as in :func:`receptance_from_multisine`."""
    fs = 1.0 / step_size
    f, suu = sig.welch(force, fs=fs, window=window, nperseg=nperseg)
    _, suy = sig.csd(force, response, fs=fs, window=window, nperseg=nperseg)
    h = suy / suu
    if correct_hold:
        h = h / zero_order_hold_factor(f, step_size, timing)
    return f, h
