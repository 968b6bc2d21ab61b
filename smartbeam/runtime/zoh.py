"""Exact zero-order hold of damped modal oscillators, in closed form (numpy only).

Each mass-normalised mode of the beam is a damped oscillator

    η̈ + c η̇ + ω² η = bᵀ u,        state s = [η, η̇],

whose exact ZOH over a step ``h`` (inputs held) is ``s⁺ = Φ s + Γ u`` with

    Φ = [[1 − ω² G, g], [−ω² g, g′]],   Γ = [G, g]ᵀ bᵀ,

where ``g(h)`` is the oscillator's impulse response (``η`` after a unit
``η̇(0)``), ``g′`` its derivative and ``G(h) = ∫₀ʰ g`` (``η`` after a unit
held force). This module computes ``g``, ``g′``, ``G`` and ``Φ₁₁`` for many
modes at once, to full double precision in every regime:

* ``ρ = h·max|λ| ≤ 1`` (short steps; λ the oscillator's eigenvalues): their
  Taylor series in ``h`` (recurrence from the ODE), all of whose terms are
  smaller than the first, so no digits cancel;
* under-damped modes (``ζ < 1``) over longer steps: ``e^{−σh}`` with ``cos``
  and ``sin`` of ``ω_d h`` (half-angle forms for ``1 − cos``);
* near-critical modes (``|μ| h ≤ 1`` with ``μ² = σ² − ω²``): series in ``μ²h²``
  of ``cosh(μh)`` and ``sinh(μh)/μ``, continuous through ``ζ = 1``;
* over-damped modes: the two real exponentials with the slow eigenvalue
  ``λ₁ = −ω²/(σ + μ)`` formed without cancellation, ``expm1`` for small
  exponents — so the stiff, strongly over-damped high modes of fine meshes
  stay accurate.

``σ = c/2`` is the decay rate. No scipy: this runs inside the FMUs.
"""
from __future__ import annotations

import numpy as np

__all__ = ["oscillator_zoh", "modal_zoh"]

_TAYLOR_TERMS = 28  # ρ ≤ 1: the last term is below ρ^27/27! < 1e-28 of the first


def _taylor(w2, c, h):
    """g, g′, G by their Taylor series in h (for ρ = h max|λ| ≤ 1)."""
    # a_k = g_k h^k / k! with g_0 = 0, g_1 = 1, g_{k+2} = −c g_{k+1} − ω² g_k.
    ch, wh2 = c * h, w2 * h * h
    a_prev = np.zeros_like(w2)          # a_0
    a = np.full_like(w2, 1.0) * h       # a_1
    g = a.copy()                        # Σ a_k
    dg = np.ones_like(w2)               # Σ (k+1) a_{k+1} / h, k = 0: a_1/h = 1
    G = a * 0.5 * h                     # Σ a_k h / (k+1), k = 1
    for k in range(0, _TAYLOR_TERMS):
        # a_{k+2} from a_{k+1} (= a) and a_k (= a_prev)
        a_next = -(ch * a + wh2 * a_prev / (k + 1)) / (k + 2)
        g += a_next
        dg += (k + 2) * a_next / h
        G += a_next * h / (k + 3)
        a_prev, a = a, a_next
    return g, dg, G, 1.0 - w2 * G


def _series_mu(q, n=18):
    """cosh(√q) and sinh(√q)/√q as series in q (|q| ≤ 1; q < 0 gives cos and sin/x)."""
    C = np.ones_like(q)
    S = np.ones_like(q)
    tc = np.ones_like(q)
    ts = np.ones_like(q)
    for k in range(1, n):
        tc = tc * q / ((2 * k - 1) * (2 * k))
        ts = ts * q / ((2 * k) * (2 * k + 1))
        C += tc
        S += ts
    return C, S


def oscillator_zoh(w2, c, h):
    """``(g, g′, G, Φ₁₁)`` of the oscillators ``η̈ + c η̇ + w2 η = f`` over a step ``h``.

    Parameters
    ----------
    w2, c : array_like
        ``ω²`` [1/s²] (> 0) and the modal damping ``c = 2ζω`` [1/s] (>= 0) of each mode.
    h : float
        Step [s] (> 0).

    Returns
    -------
    g, dg, G, phi11 : ndarray
        ``g(h)``, ``g′(h)``, ``∫₀ʰ g`` and ``Φ₁₁ = 1 − ω² G`` (computed without
        cancellation where ``ω² G`` is close to 1).
    """
    w2 = np.asarray(w2, dtype=float)
    c = np.asarray(c, dtype=float)
    h = float(h)
    w = np.sqrt(w2)
    sigma = 0.5 * c
    over = sigma >= w
    # μ² = σ² − ω² = (σ − ω)(σ + ω); |μ| without cancellation
    mu = np.sqrt(np.abs((sigma - w) * (sigma + w)))
    lam_max = np.where(over, sigma + mu, w)
    rho = lam_max * h

    g = np.empty_like(w2)
    dg = np.empty_like(w2)
    G = np.empty_like(w2)
    p11 = np.empty_like(w2)

    small = rho <= 1.0
    if small.any():
        r = _taylor(w2[small], c[small], h)
        for out, v in zip((g, dg, G, p11), r):
            out[small] = v

    # near-critical (either side): series in q = ±μ²h²
    near = ~small & (mu * h <= 1.0) & ~(over & (mu >= 0.5 * sigma))
    if near.any():
        s, m = sigma[near], mu[near]
        q = np.where(over[near], 1.0, -1.0) * (m * h) ** 2
        C, S = _series_mu(q)
        E = np.exp(-s * h)
        gg = E * S * h
        P11 = E * (C + s * S * h)
        g[near] = gg
        dg[near] = E * (C - s * S * h)
        p11[near] = P11
        G[near] = (1.0 - P11) / w2[near]  # here Φ₁₁ ≤ 0.9: no cancellation

    under = ~small & ~near & ~over
    if under.any():
        s, ww2 = sigma[under], w2[under]
        # ω_d² = ω² − σ²: directly where σ² ≤ ω²/2 (one rounding), factored near critical damping
        wd = np.where(s * s <= 0.5 * ww2, np.sqrt(np.abs(ww2 - s * s)), np.sqrt((w[under] - s) * (w[under] + s)))
        th = wd * h
        E = np.exp(-s * h)
        sn, cs = np.sin(th), np.cos(th)
        sh = np.sin(0.5 * th)
        ch = np.cos(0.5 * th)
        r = s / wd
        gg = E * sn / wd
        g[under] = gg
        dg[under] = E * (cs - r * sn)
        p11[under] = E * (cs + r * sn)
        # 1 − Φ₁₁ = −expm1(−σh) + e^{−σh} (2 sin²(θ/2) − (σ/ω_d) sin θ), θ = ω_d h
        G[under] = (-np.expm1(-s * h) + E * 2.0 * sh * (sh - r * ch)) / ww2

    far = ~small & ~near & over
    if far.any():
        s, m, ww2 = sigma[far], mu[far], w2[far]
        l2 = -(s + m)              # fast eigenvalue
        l1 = -ww2 / (s + m)        # slow eigenvalue, without cancellation
        d = 2.0 * m                # λ₁ − λ₂
        e1, e2 = np.exp(l1 * h), np.exp(l2 * h)
        gg = e1 * (-np.expm1(-d * h)) / d
        P11 = -l2 * gg + e2
        g[far] = gg
        dg[far] = l1 * gg + e2
        p11[far] = P11
        # ∫g: from the two exponentials while the slow one has hardly decayed (Φ₁₁ ≥ 1/2, where
        # 1 − Φ₁₁ would cancel), else (1 − Φ₁₁)/ω² (where the exponentials' difference would, for
        # modes barely over critical damping over long steps)
        # (a free mass, ω = 0, has l1 = 0: its slow part integrates to h)
        with np.errstate(divide="ignore", invalid="ignore"):
            slow = np.where(l1 != 0.0, np.expm1(l1 * h) / np.where(l1 != 0.0, l1, 1.0), h)
            G[far] = np.where(P11 >= 0.5, (slow - np.expm1(l2 * h) / l2) / d, (1.0 - P11) / ww2)
    return g, dg, G, p11


def modal_zoh(w2, c, b, h):
    """Per-mode ZOH of the modal plant for step ``h``.

    Parameters
    ----------
    w2, c : ndarray, shape (n,)
        ``ω²`` and modal damping of each mode.
    b : ndarray, shape (n, m)
        Modal input matrix (row ``i``: ``φ_iᵀ`` times each input's load vector).
    h : float

    Returns
    -------
    Eq, Ev : ndarray, shape (2, n)
        Columns of each mode's 2×2 ``Φ`` acting on ``η`` and on ``η̇``
        (rows: contribution to ``η⁺`` and to ``η̇⁺``).
    Gamma : ndarray, shape (2n, m)
        ``[G b; g b]``: the input matrix for the state ``[η; η̇]``.
    """
    g, dg, G, p11 = oscillator_zoh(w2, c, h)
    Eq = np.stack([p11, -w2 * g])
    Ev = np.stack([g, dg])
    b = np.asarray(b, dtype=float)
    Gamma = np.vstack([G[:, None] * b, g[:, None] * b])
    return Eq, Ev, Gamma
