"""The FMU runtime core: closed-form stepping against high precision, numpy-only imports."""
from __future__ import annotations

import ast
import sys
from pathlib import Path

import numpy as np
import pytest

from smartbeam.runtime.config import reference_config
from smartbeam.runtime.fem import assemble, generalized_eigh
from smartbeam.runtime.zoh import oscillator_zoh

mp = pytest.importorskip("mpmath")
EPS = np.finfo(float).eps
RUNTIME = Path(__file__).resolve().parents[1] / "smartbeam" / "runtime"


def reference_zoh(w2: float, c: float, h: float):
    """g, g′, G = ∫g, Φ₁₁ and their h-derivatives in 60-digit arithmetic, from the oscillator's eigenvalues.

    λ₁,₂ = −σ ± √(σ² − ω²) (complex for under-damped modes); g = (e^{λ₁h} − e^{λ₂h})/(λ₁ − λ₂) is the
    impulse response, G = ((e^{λ₁h} − 1)/λ₁ − (e^{λ₂h} − 1)/λ₂)/(λ₁ − λ₂) its integral,
    Φ₁₁ = (λ₁e^{λ₂h} − λ₂e^{λ₁h})/(λ₁ − λ₂) (= 1 − ω² G, written without the cancellation).
    The inputs are the float64 values themselves, so the comparison measures our arithmetic only.
    """
    with mp.workdps(60):
        w2, c, h = mp.mpf(w2), mp.mpf(c), mp.mpf(h)
        s = c / 2
        if s * s == w2:  # exactly critical: the limits of the formulas below
            E = mp.exp(-s * h)
            g, dg, p11 = h * E, E * (1 - s * h), E * (1 + s * h)
            G = (1 - p11) / w2
            vals = [float(v) for v in (g, dg, G, p11)]
            return vals, [float(v) for v in (dg, -c * dg - w2 * g, g, -w2 * g)]
        d = mp.sqrt(mp.mpc(s * s - w2))
        l1, l2 = -s + d, -s - d
        e1, e2 = mp.exp(l1 * h), mp.exp(l2 * h)
        g = (e1 - e2) / (l1 - l2)
        dg = (l1 * e1 - l2 * e2) / (l1 - l2)
        G = ((e1 - 1) / l1 - (e2 - 1) / l2) / (l1 - l2)
        p11 = (l1 * e2 - l2 * e1) / (l1 - l2)
        ddg = -c * dg - w2 * g
        vals = [float(mp.re(v)) for v in (g, dg, G, p11)]
        ders = [float(mp.re(v)) for v in (dg, ddg, g, -w2 * g)]  # d/dh of each
    return vals, ders


def _modes(n_elements: int):
    model = assemble(reference_config(2, n_elements=n_elements))
    w2 = generalized_eigh(model.K, model.M, eigvals_only=True)
    d = model.config.damping
    return w2, d.alpha + d.beta * w2


@pytest.mark.parametrize("n_elements", [4, 64, 256])
def test_modal_zoh_matches_high_precision_for_every_regime(n_elements):
    """Φ and Γ of every (sampled) mode to ~1e-12 relative, for steps from 1 µs to 1 s.

    At 4 elements all modes are under-damped; at 64 and 256 the Rayleigh term β ω² makes the high
    modes critically and strongly over-damped (ζ up to ~1e3), where a batched scipy expm of each
    mode's block was off by ~1e-5 in Γ.

    Tolerance per entry: 1e-12 of the entry (or of 1e-4 of its block's largest entry, for entries
    that pass through zero), plus 8 ε h |∂f/∂h| -- the change a rounding of the phase ω_d h by a
    few ulps makes, which no double-precision implementation avoids (it matters only for
    under-damped modes over thousands of radians).
    """
    w2, c = _modes(n_elements)
    n = len(w2)
    idx = np.unique(np.r_[np.arange(min(n, 8)), np.linspace(0, n - 1, 24).astype(int), np.arange(max(0, n - 4), n)])
    zeta = c[idx] / (2 * np.sqrt(w2[idx]))
    if n_elements >= 64:
        assert zeta.max() > 100 and zeta.min() < 0.01  # both regimes are covered
    worst = 0.0
    for h in (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 0.1, 1.0):
        got = oscillator_zoh(w2[idx], c[idx], h)
        for j, i in enumerate(idx):
            ref, der = reference_zoh(w2[i], c[i], h)
            w = np.sqrt(w2[i])
            # energy scaling: state [ω η, η̇]; Φ̃ = [[Φ11, ω g], [−ω g, g′]], Γ̃ = [ω G, g]
            scale = [w, 1.0, w, 1.0]
            block = max(abs(ref[3]), w * abs(ref[0]), abs(ref[1]))
            for k in range(4):
                r, dr, x = ref[k] * scale[k], der[k] * scale[k], got[k][j] * scale[k]
                floor = block if k != 2 else max(w * abs(ref[2]), abs(ref[0]))
                tol = 1e-12 * max(abs(r), 1e-4 * floor) + 8 * EPS * h * abs(dr)
                err = abs(x - r)
                assert err <= tol, (n_elements, int(i), float(zeta[j]), h, k, x, r)
                worst = max(worst, err / max(abs(r), 1e-300))
    assert np.isfinite(worst)


@pytest.mark.parametrize("zeta", [1 + 1e-10, 1 + 2e-14, 1 - 1e-10, 1.0])
def test_modal_zoh_at_critical_damping_over_long_steps(zeta):
    """Modes barely over (or under) critical damping, over steps long enough to decay fully."""
    w = 30.0
    w2, c = np.array([w * w]), np.array([2 * zeta * w])
    for h in (1e-3, 0.1, 1.0, 10.0, 100.0):
        got = oscillator_zoh(w2, c, h)
        ref, der = reference_zoh(w2[0], c[0], h)
        scale = [w, 1.0, w, 1.0]
        block = max(abs(ref[3]), w * abs(ref[0]), abs(ref[1]))
        for k in range(4):
            r, x = ref[k] * scale[k], got[k][0] * scale[k]
            floor = block if k != 2 else max(w * abs(ref[2]), abs(ref[0]))
            tol = 1e-12 * max(abs(r), 1e-4 * floor) + 8 * EPS * h * abs(der[k] * scale[k])
            assert abs(x - r) <= tol, (zeta, h, k, x, r)


def test_closed_form_reference_agrees_with_mpmath_expm():
    """The test's reference itself, against mpmath's matrix exponential of the augmented 3×3 matrix."""
    for w2, c, h in [(900.0, 0.09, 1e-3), (4.6e6, 460.0, 1e-2), (1e10, 2e6, 1e-4), (1e8, 2e4 + 1e-3, 1e-3)]:
        ref, _ = reference_zoh(w2, c, h)
        with mp.workdps(60):
            A = mp.matrix([[0, 1, 0], [-mp.mpf(w2), -mp.mpf(c), 1], [0, 0, 0]]) * mp.mpf(h)
            E = mp.expm(A)
            expm = [float(E[0, 1]), float(E[1, 1]), float(E[0, 2]), float(E[0, 0])]
        np.testing.assert_allclose(ref, expm, rtol=1e-14, atol=0)


def test_eigenvalues_against_high_precision():
    """numpy's generalised eigensolver (Cholesky of M): the lowest frequencies to the stated accuracy."""
    model = assemble(reference_config(2))
    with mp.workdps(40):
        K, M = mp.matrix(model.K.tolist()), mp.matrix(model.M.tolist())
        Li = mp.cholesky(M) ** -1
        ref = np.array(sorted(float(e) for e in mp.eigsy(Li * K * Li.T, eigvals_only=True)))
    lam = generalized_eigh(model.K, model.M, eigvals_only=True)
    # A backward-stable symmetric solver (Cholesky, then eigh) errs by O(n eps ||L^-1 K L^-T||) in every
    # eigenvalue -- absolutely, so the lowest one's relative error may reach n eps lam_max/lam_1. Measured
    # with this machine's OpenBLAS kernels: 3.2 eps lam_max in the highest eigenvalue, 0.17 eps lam_max
    # (2.7e-12 relative) in the lowest (3e-13 relative on an earlier machine). The bound: n eps lam_max.
    n, eps = len(ref), np.finfo(float).eps
    np.testing.assert_allclose(lam, ref, rtol=0, atol=n * eps * ref.max())
    lam2, Phi = generalized_eigh(model.K, model.M)
    np.testing.assert_allclose(Phi.T @ model.M @ Phi, np.eye(len(lam2)), atol=1e-12)


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            out.add(node.module.split(".")[0])
    return out


def test_runtime_imports_numpy_and_the_standard_library_only():
    """What an FMU bundles: no scipy, no python-control, no other smartbeam subpackage (relative imports only)."""
    stdlib = set(sys.stdlib_module_names)
    for path in sorted(RUNTIME.glob("*.py")):
        foreign = {m for m in _imports(path) if m not in stdlib and m not in ("numpy", "pythonfmu", "__future__")}
        assert not foreign, (path.name, foreign)
