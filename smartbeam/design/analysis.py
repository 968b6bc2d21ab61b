"""Figures of merit used by the report, the benchmarks and the tests: of signals, and of feedback loops."""
from __future__ import annotations

import numpy as np

__all__ = ["settling_time", "integrated_squared", "dominant_frequency", "loop_response", "loop_margins"]

_trapezoid = np.trapezoid  # numpy >= 2 (pyproject.toml); np.trapz is gone from numpy 2.4


def settling_time(time: np.ndarray, signal: np.ndarray, reference: float, band: float = 0.02) -> float:
    """First time after which ``|signal|`` stays within ``band · |reference|`` [s].

    Returns ``inf`` if the signal is still outside the band at the last sample.

    Parameters
    ----------
    time : ndarray
        Sample times [s], ascending.
    signal : ndarray
        The signal at ``time``.
    reference : float
        The value the band is relative to (such as the initial displacement).
    band : float, optional
        The band's half-width relative to ``|reference|`` (default 2 %).

    Returns
    -------
    float
        [s]; ``time[0]`` if the signal is always within the band.
    """
    outside = np.flatnonzero(np.abs(signal) > band * abs(reference))
    if outside.size == 0:
        return float(time[0])
    last = outside[-1]
    return float("inf") if last + 1 >= len(time) else float(time[last + 1])


def integrated_squared(time: np.ndarray, signal: np.ndarray) -> float:
    """``∫ signal² dt`` by the trapezoidal rule.

    Parameters
    ----------
    time : ndarray
        Sample times [s].
    signal : ndarray
        The signal at ``time``.

    Returns
    -------
    float
        [signal unit² · s].
    """
    return float(_trapezoid(np.asarray(signal) ** 2, time))


def dominant_frequency(time: np.ndarray, signal: np.ndarray) -> float:
    """Frequency [Hz] of the dominant oscillation, from the mean period between
    upward zero crossings (linear interpolation between samples).

    Parameters
    ----------
    time : ndarray
        Sample times [s].
    signal : ndarray
        The signal at ``time``.

    Returns
    -------
    float
        [Hz].

    Raises
    ------
    ValueError
        If the signal (less its mean) has fewer than two upward zero crossings.
    """
    s = np.asarray(signal) - np.mean(signal)
    k = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    if k.size < 2:
        raise ValueError("dominant_frequency needs at least two upward zero crossings")
    tc = time[k] - s[k] * (time[k + 1] - time[k]) / (s[k + 1] - s[k])
    return float((k.size - 1) / (tc[-1] - tc[0]))


def loop_response(L, n_grid: int = 20000):
    """``(ω, L(e^{jωT}))`` on a grid from 0.01 Hz to the Nyquist frequency, refined around every pole.

    Evaluated exactly through the eigendecomposition of the loop's ``A`` (``L(z) = C V (z − Λ)⁻¹ V⁻¹ B``):
    the lightly damped modes have resonances a few mHz wide, which a plain grid would miss.

    Parameters
    ----------
    L : control.StateSpace
        The discrete-time SISO loop (``L.dt`` its sample period).
    n_grid : int, optional
        The number of points of the logarithmic base grid.

    Returns
    -------
    w : ndarray
        Angular frequencies [rad/s], ascending.
    resp : ndarray of complex
        ``L(e^{jωT})`` at ``w``.
    """
    T = L.dt
    lam, V = np.linalg.eig(L.A)
    left = (L.C @ V)[0]
    right = np.linalg.solve(V, L.B)[:, 0]
    w_nyq = np.pi / T
    grid = [np.geomspace(2 * np.pi * 0.01, w_nyq, n_grid)]
    for z in lam:  # around each pole's frequency, on the scale of its distance to the unit circle
        w0, d = abs(np.angle(z)) / T, max(abs(1.0 - abs(z)), 1e-9) / T
        if 0 < w0 < w_nyq:
            grid.append(np.clip(w0 + d * np.linspace(-20, 20, 401), 1e-3, w_nyq))
    w = np.unique(np.concatenate(grid))
    zs = np.exp(1j * w * T)
    resp = (left[None, :] / (zs[:, None] - lam[None, :])) @ right + float(np.asarray(L.D).ravel()[0])
    return w, resp


def loop_margins(L):
    """``(gain margin, downward gain margin, phase margin [deg], modulus margin)`` of the negative-feedback
    loop ``L``, meaningful for a stable closed loop.

    Gain margin: the smallest ``1/|L| > 1`` where ``L`` crosses the negative real axis (the factor by which
    the loop gain may grow; inf if none); downward gain margin: the largest ``1/|L| < 1`` there (the factor
    it may shrink to, for a conditionally stable loop; 0 if none); phase margin: the smallest angle between
    ``L`` and −1 where ``|L| = 1`` (180° if it never crosses); modulus margin ``s_m = min |1 + L|`` (the
    distance of the Nyquist curve to −1; it guarantees a gain margin of at least ``1/(1 − s_m)`` and a phase
    margin of at least ``2 asin(s_m/2)``). From :func:`loop_response`, crossings not interpolated (about 1°
    and 1 % in these loops). (python-control's ``stability_margins`` gave signed phase margins and an
    infinite ``s_m`` on the lightly damped beam loops.)

    Parameters
    ----------
    L : control.StateSpace
        The discrete-time SISO loop.

    Returns
    -------
    gm, gm_down, pm, sm : float
        Gain margin, downward gain margin, phase margin [deg] and modulus margin.
    """
    _, resp = loop_response(L)
    mag, ang = np.abs(resp), np.angle(resp)
    sm = float(np.min(np.abs(1 + resp)))
    im = resp.imag
    idx = np.nonzero((np.sign(im[:-1]) != np.sign(im[1:])) & (resp.real[:-1] < 0))[0]
    inv = 1.0 / mag[idx]
    gm = float(inv[inv > 1].min()) if np.any(inv > 1) else float("inf")
    gm_down = float(inv[inv < 1].max()) if np.any(inv < 1) else 0.0
    jdx = np.nonzero(np.sign(mag[:-1] - 1) != np.sign(mag[1:] - 1))[0]
    pm = float(np.min(180.0 - np.degrees(np.abs(ang[jdx])))) if jdx.size else 180.0
    return gm, gm_down, pm, sm
