"""Morlet continuous wavelet transform, eq. 3.2, computed in the frequency domain.

    f(s, t) = 1/sqrt(s) * sum_t' x(t') psi((t' - t) / s) dt,   psi(u) = pi^-1/4 e^{i w0 u} e^{-u^2/2}

The correlation becomes ifft(X(w) * s * Psi(s w)) with Psi(w) = pi^-1/4 sqrt(2 pi) e^{-(w - w0)^2 / 2}
for w > 0 (the analytic Morlet; w0 = 6 makes the admissibility correction negligible), so one
FFT of the signal serves all scales. With the 1/sqrt(s) of eq. 3.2 a sine of frequency f
peaks at s = (w0 + sqrt(w0^2 + 2)) / (4 pi f) (Torrence & Compo's Fourier factor), the
scale <-> frequency map used here. Signals are padded by reflection against edge ringing.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools

import numpy as np
import scipy.fft

MORLET_W0 = 6.0
# FFT threads: every core by default; a worker process of a parallel build takes one, or the
# workers' threads would fight over the same cores (the split does not change the transform)
_FFT_WORKERS = contextvars.ContextVar("fft_workers", default=-1)


@contextlib.contextmanager
def fft_workers(n: int):
    """FFT threads of morlet_cwt_power inside the block."""
    token = _FFT_WORKERS.set(int(n))
    try:
        yield
    finally:
        _FFT_WORKERS.reset(token)


def scales_for_frequencies(freqs_hz: np.ndarray, w0: float = MORLET_W0) -> np.ndarray:
    return (w0 + np.sqrt(w0 * w0 + 2.0)) / (4.0 * np.pi * np.asarray(freqs_hz, dtype=np.float64))


def log_frequencies(f_min_hz: float, f_max_hz: float, n_scales: int) -> np.ndarray:
    """The thesis' 40 frequency scales, log-spaced (a scalogram's natural axis)."""
    return np.geomspace(f_min_hz, f_max_hz, n_scales)


def morlet_cwt_power(signals: np.ndarray, rate_hz: float, scales_s: np.ndarray,
                     w0: float = MORLET_W0) -> np.ndarray:
    """Sum over signals of |f(s, t)|^2 (the inner sum of eq. 3.3).

    signals: (T, C) real, NaN-free. Returns (T, S) float64.
    """
    t_count, n_sig = signals.shape
    pad = min(t_count - 1, int(np.ceil(4.0 * scales_s.max() * rate_hz)))
    x = np.pad(signals, ((pad, pad), (0, 0)), mode="reflect") if pad > 0 else signals
    n_fft = scipy.fft.next_fast_len(x.shape[0])
    workers = _FFT_WORKERS.get()
    spec = scipy.fft.fft(x.astype(np.float32), n=n_fft, axis=0, workers=workers)      # (n_fft, C)
    filt = _filter_bank(n_fft, rate_hz, tuple(np.round(scales_s, 12)), w0)     # (n_fft, S)
    w = scipy.fft.ifft(spec[:, None, :] * filt[:, :, None], axis=0, workers=workers)[pad:pad + t_count]
    return (w.real ** 2 + w.imag ** 2).sum(axis=2, dtype=np.float64)


@functools.lru_cache(maxsize=64)
def _filter_bank(n_fft: int, rate_hz: float, scales_s: tuple, w0: float) -> np.ndarray:
    """sqrt(s) * Psi(s w) for every FFT bin and scale (zero for w <= 0: analytic wavelet)."""
    omega = 2.0 * np.pi * scipy.fft.fftfreq(n_fft, d=1.0 / rate_hz)
    s = np.asarray(scales_s)[None, :]
    bank = np.sqrt(s) * np.pi ** -0.25 * np.sqrt(2.0 * np.pi) * np.exp(-0.5 * (s * omega[:, None] - w0) ** 2)
    bank[omega <= 0] = 0.0
    return bank.astype(np.float32)
