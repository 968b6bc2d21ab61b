"""Signal figures of merit used by the report and the tests."""
from __future__ import annotations

import numpy as np

__all__ = ["settling_time", "integrated_squared", "dominant_frequency"]

_trapezoid = getattr(np, "trapezoid", None) or np.trapz  # numpy >= 2 / numpy 1.x


def settling_time(time: np.ndarray, signal: np.ndarray, reference: float, band: float = 0.02) -> float:
    """First time after which ``|signal|`` stays within ``band · |reference|`` [s].

    Returns ``inf`` if the signal is still outside the band at the last sample.
    """
    outside = np.flatnonzero(np.abs(signal) > band * abs(reference))
    if outside.size == 0:
        return float(time[0])
    last = outside[-1]
    return float("inf") if last + 1 >= len(time) else float(time[last + 1])


def integrated_squared(time: np.ndarray, signal: np.ndarray) -> float:
    """``∫ signal² dt`` by the trapezoidal rule."""
    return float(_trapezoid(np.asarray(signal) ** 2, time))


def dominant_frequency(time: np.ndarray, signal: np.ndarray) -> float:
    """Frequency [Hz] of the dominant oscillation, from the mean period between
    upward zero crossings (linear interpolation between samples)."""
    s = np.asarray(signal) - np.mean(signal)
    k = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    if k.size < 2:
        raise ValueError("dominant_frequency needs at least two upward zero crossings")
    tc = time[k] - s[k] * (time[k + 1] - time[k]) / (s[k + 1] - s[k])
    return float((k.size - 1) / (tc[-1] - tc[0]))
