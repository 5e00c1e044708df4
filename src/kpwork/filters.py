"""The seed's low-pass filter for joint-angle estimates (seed 002 §5.2, eq. 5.2), run causally.

``scipy.signal.butter(2, 0.7, fs=5)`` (bilinear transform with prewarping, as MATLAB's
``butter``) gives the thesis's coefficients; the filter runs causally (``lfilter``, past
samples only), as a controller must, and therefore delays the signal.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

# seed 002 eq. 5.2: H(z) = (0.1174 + 0.2347 z^-1 + 0.1174 z^-2) / (1 - 0.8252 z^-1 + 0.2946 z^-2)
EQ_5_2_B = np.array([0.1174, 0.2347, 0.1174])
EQ_5_2_A = np.array([1.0, -0.8252, 0.2946])


def butterworth(order: int = 2, cutoff_hz: float = 0.7, fs_hz: float = 5.0):
    """Digital low-pass Butterworth ``(b, a)`` (transfer-function coefficients, z^-1 powers).

    Raises ValueError unless ``0 < cutoff_hz < fs_hz / 2`` and ``order >= 1``.
    """
    if order < 1 or not 0 < cutoff_hz < fs_hz / 2:
        raise ValueError(
            f"need order >= 1 and 0 < cutoff_hz < fs_hz/2; got order={order}, "
            f"cutoff_hz={cutoff_hz}, fs_hz={fs_hz}"
        )
    return signal.butter(order, cutoff_hz, btype="low", fs=fs_hz)


def filter_causal(x: np.ndarray, b: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Filter (T, ...) samples along axis 0 with past samples only.

    The filter starts in its steady state for ``x[0]`` (as if the signal had rested there),
    so a signal that starts at rest has no start-up transient.
    """
    x = np.asarray(x, dtype=float)
    zi = signal.lfilter_zi(b, a)  # (order,) steady state for a unit step
    zi = zi.reshape((-1,) + (1,) * (x.ndim - 1)) * x[:1]
    y, _ = signal.lfilter(b, a, x, axis=0, zi=zi)
    return y


def group_delay_s(b: np.ndarray, a: np.ndarray, fs_hz: float, f_hz: float = 0.0) -> float:
    """The filter's group delay in seconds at frequency ``f_hz`` (DC by default)."""
    w = np.array([max(f_hz, 1e-6)])
    _, gd = signal.group_delay((b, a), w=w, fs=fs_hz)
    return float(gd[0] / fs_hz)


def measured_delay_s(
    reference: np.ndarray,
    delayed: np.ndarray,
    fs_hz: float,
    max_lag_s: float = 3.0,
    upsample: int = 20,
) -> float:
    """Delay (s) of ``delayed`` behind ``reference`` (T,): the shift that best aligns them.

    Both are linearly interpolated ``upsample`` times finer and the lag in ``[0, max_lag_s]``
    that minimises the mean squared difference over the overlap is returned (resolution
    ``1 / (fs_hz * upsample)``). A squared-difference match, not a cross-correlation peak:
    on a finite window the correlation's peak shifts with the window's edges, the difference
    of a purely delayed copy is zero at the true lag whatever the window. NaN for a constant
    reference.
    """
    r, d = np.asarray(reference, float), np.asarray(delayed, float)
    if r.shape != d.shape or r.ndim != 1:
        raise ValueError(f"need two (T,) signals of one length, got {r.shape}, {d.shape}")
    if np.ptp(r) == 0:
        return float("nan")
    t = np.arange(len(r))
    tf = np.linspace(0, len(r) - 1, (len(r) - 1) * upsample + 1)
    r, d = np.interp(tf, t, r), np.interp(tf, t, d)
    max_lag = min(int(round(max_lag_s * fs_hz * upsample)), len(r) // 2)
    mse = [np.mean((d[k:] - r[: len(r) - k]) ** 2) for k in range(max_lag + 1)]
    return float(np.argmin(mse) / (fs_hz * upsample))
