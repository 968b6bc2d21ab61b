"""Measures of a piezo patch's placement: how well the patch controls and observes the beam's modes.

:func:`placement_measures`: the modal controllability and observability Gramian measures of Hać & Liu
(1993), per mode, and the mode's Hankel singular value (what balanced truncation ranks the modes by).
:func:`first_mode_decay`: how fast a closed loop on the patch damps mode 1 (recorded with every design in
the controller FMU's build record).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg as sl

from smartbeam.runtime.model import modal_model
from smartbeam.design.compensator import closed_loop_poles
from smartbeam.design.reduction import full_modes

__all__ = ["placement_measures", "first_mode_decay"]


def placement_measures(config, n_modes: int = 3) -> dict:
    """Modal controllability and observability of the patch for the first ``n_modes`` modes (Hać & Liu 1993).

    For mode ``i`` (``η̈ + 2ζω η̇ + ω² η = bᵢ V_a``, sensor ``cᵢ η̇``) the Gramians of its 2×2 state in
    energy coordinates ``(ω η, η̇)`` (mass-normalised ``η``): ``ctrb_mode{i}`` the largest eigenvalue of the
    controllability Gramian (≈ ``bᵢ² / (4ζω)``), ``obsv_mode{i}`` of the observability Gramian
    (≈ ``cᵢ² / (4ζω)``), ``hsv_mode{i}`` the mode's Hankel singular value ``√λ_max(W_c W_o)`` (≈ ``|bᵢ cᵢ| /
    (4 ζ ω)``, coordinate-free): the input-output strength that balanced truncation ranks. With several pairs the
    same of the mode's channel from all actuators to all sensors (``bᵢ``, ``cᵢ`` rows of one entry per pair).

    Parameters
    ----------
    config : SmartBeamConfig
        The beam and its patch.
    n_modes : int
        How many of the lowest modes.

    Returns
    -------
    dict
        ``{"ctrb_mode1": ..., "obsv_mode1": ..., "hsv_mode1": ..., ...}`` for modes ``1 .. n_modes`` (fewer if the
        mesh has fewer modes).
    """
    mm = modal_model(config)
    n, m = mm.w2.shape[0], mm.n_channels
    out = {}
    for i in range(min(n_modes, n)):
        w2, c, b, cs = mm.w2[i], mm.c[i], mm.b[i, :m], mm.C[:m, n + i]
        w = np.sqrt(w2)
        # in the mode's energy coordinates (ω η, η̇), where both Gramians are nearly ∝ I for light damping
        A = np.array([[0.0, w], [-w, -c]])
        B, C = np.vstack([np.zeros(m), b]), np.column_stack([np.zeros(m), cs])
        Wc = sl.solve_continuous_lyapunov(A, -B @ B.T)
        Wo = sl.solve_continuous_lyapunov(A.T, -C.T @ C)
        out[f"ctrb_mode{i + 1}"] = float(np.linalg.eigvalsh(Wc).max())
        out[f"obsv_mode{i + 1}"] = float(np.linalg.eigvalsh(Wo).max())
        out[f"hsv_mode{i + 1}"] = float(np.sqrt(max(np.linalg.eigvals(Wc @ Wo).real.max(), 0.0)))
    return out


def first_mode_decay(config, compensator) -> float:
    """Decay rate [1/s] of the slowest closed-loop pole at mode 1's frequency with ``compensator`` and the full
    plant of ``config`` (``−ln|z| / T_s``): how well a law on this patch damps the mode that dominates the tip
    displacement (a design that drops mode 1 leaves it near the open loop's ``ζ₁ω₁``).

    Parameters
    ----------
    config : SmartBeamConfig
        The beam (its full plant).
    compensator : ObserverCompensator or DirectFeedback
        The law, with its sample period.

    Returns
    -------
    float
        The decay rate [1/s].
    """
    T = compensator.sample_period
    omega1 = float(full_modes(config)[0][0])
    z = closed_loop_poles(config, compensator)
    z = z[z.imag >= 0]
    near = np.abs(np.angle(z) - omega1 * T) <= 0.3 * omega1 * T  # the poles at mode 1's frequency
    if not near.any():
        near = np.abs(np.angle(z) - omega1 * T) == np.abs(np.angle(z) - omega1 * T).min()
    return float(-np.log(np.abs(z[near]).max()) / T)  # the slowest of them governs
