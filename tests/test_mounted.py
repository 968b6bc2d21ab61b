"""The mounted beam: base excitation at the clamp and the loads on the support, against physics.

References: closed forms of the unit-load method for a cantilever with piecewise-constant section under its own
inertial load, the mass and first moment of the sections integrated by hand, the reactions of the unclamped
finite-element equations at the clamp's two DOFs (assembled here from the element matrices, independent of the
momentum vectors the loads are formed from), the momentum balances of the beam along a run (finite differences
of its momenta), and the physical state space's clamp rows against the modal ones the FMUs use. The static
reactions are identities of any modal form; the clamp-row test is what checks the vectors themselves.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from smartbeam.design.statespace import state_space_matrices
from smartbeam.runtime.config import SmartBeamConfig, reference_config
from smartbeam.runtime.model import initial_state, modal_model
from smartbeam.runtime.plant import DiscretePlant


def _sections(cfg: SmartBeamConfig):
    """``[(x_a, x_b, EI, rhoA)]``: the beam's spans of constant section, from the configuration's data alone (the
    sandwich's transformed section, as the study defines it)."""
    b, tb = cfg.beam.width, cfg.beam.thickness
    EI_b, rhoA_b = cfg.beam.youngs_modulus * b * tb**3 / 12, cfg.beam.density * b * tb
    L = cfg.beam.length
    spans, x = [], 0.0
    for p in sorted(cfg.patches, key=lambda p: p.start):
        tp = p.thickness
        I_p = b * tp**3 / 12 + b * tp * ((tp + tb) / 2) ** 2
        EI_s, rhoA_s = EI_b + 2 * p.youngs_modulus * I_p, b * (cfg.beam.density * tb + 2 * p.density * tp)
        spans += [(x, p.start, EI_b, rhoA_b), (p.start, p.start + p.length, EI_s, rhoA_s)]
        x = p.start + p.length
    spans.append((x, L, EI_b, rhoA_b))
    return [s for s in spans if s[1] > s[0]]


def _unit_load_tip(cfg: SmartBeamConfig, a: float) -> float:
    """Tip deflection under the distributed load ``-rhoA(x) a`` (the clamp accelerating at ``a``), by the unit-load
    method: ``w_tip = -a ∫ M(x) (L - x) / EI(x) dx`` with ``M(x) = ∫_x^L rhoA(ξ) (ξ - x) dξ``. ``M`` is
    quadratic on each span, so 3-point Gauss-Legendre integrates each span's integrand (a cubic) exactly."""
    spans = _sections(cfg)
    L = cfg.beam.length

    def moment(x):
        return sum(rho * ((xb - x) ** 2 - (max(xa, x) - x) ** 2) / 2 for xa, xb, _, rho in spans if xb > x)

    g, w = np.polynomial.legendre.leggauss(3)
    total = 0.0
    for xa, xb, EI, _ in spans:
        for gi, wi in zip(g, w):
            x = (xa + xb) / 2 + (xb - xa) / 2 * gi
            total += wi * (xb - xa) / 2 * moment(x) * (L - x) / EI
    return -a * total


def _mass_and_moment(cfg: SmartBeamConfig):
    spans = _sections(cfg)
    return (sum(rho * (xb - xa) for xa, xb, _, rho in spans),
            sum(rho * (xb**2 - xa**2) / 2 for xa, xb, _, rho in spans))


def _static_state(mm, a: float) -> np.ndarray:
    """The modal state at rest under a held base acceleration: ``ω² η = b_base a``."""
    return np.concatenate([mm.b[:, -1] * a / mm.w2, np.zeros(mm.w2.size)])


CASES = [
    pytest.param(SmartBeamConfig(patch=None), id="bare-4"),
    pytest.param(reference_config(2), id="patch2-4"),
    pytest.param(reference_config(4), id="patch4-4"),
    pytest.param(reference_config(2, n_elements=16), id="patch-16"),
]


@pytest.mark.parametrize("cfg", CASES)
def test_static_inertial_load_against_the_unit_load_closed_form(cfg):  # (two pairs: tests/test_pairs.py)
    # Hermite elements are nodally exact for piecewise-constant sections: the FEM's tip equals the closed form
    # to round-off, for the bare beam and for the sandwich section alike.
    mm = modal_model(cfg)
    a = 9.81
    tip = mm.C[-2] @ _static_state(mm, a)
    np.testing.assert_allclose(tip, _unit_load_tip(cfg, a), rtol=1e-9)
    if cfg.patch is None:  # the uniform cantilever's closed form q L^4 / (8 EI), q = rhoA a
        b, t, L = cfg.beam.width, cfg.beam.thickness, cfg.beam.length
        EI, rhoA = cfg.beam.youngs_modulus * b * t**3 / 12, cfg.beam.density * b * t
        np.testing.assert_allclose(tip, -rhoA * a * L**4 / (8 * EI), rtol=1e-9)


@pytest.mark.parametrize("cfg", CASES)
def test_static_reaction_is_the_total_mass_times_the_acceleration(cfg):
    mm = modal_model(cfg)
    a = -3.5
    plant = DiscretePlant(mm)
    plant.state = _static_state(mm, a)
    mass, first = _mass_and_moment(cfg)
    np.testing.assert_allclose(mm.inertia.mass, mass, rtol=1e-13)
    np.testing.assert_allclose(mm.inertia.first_moment, first, rtol=1e-13)
    # on the support: the beam pushes it with -m a and turns it with -S a (S the first moment about the clamp)
    np.testing.assert_allclose(plant.clamp_loads(0.0, 0.0, a), [-mass * a, -first * a], rtol=1e-9)
    before = plant.state.copy()
    plant.step(0.37, 0.0, 0.0, a)  # and it is a rest state: any step keeps it
    np.testing.assert_allclose(plant.state, before, rtol=1e-9, atol=1e-12 * np.abs(before).max())
    # a static tip force P is carried by the clamp: force P and moment L P on the support
    plant.state = np.concatenate([mm.b[:, 1] * 2.0 / mm.w2, np.zeros(mm.w2.size)])
    np.testing.assert_allclose(plant.clamp_loads(0.0, 2.0, 0.0), [2.0, 2.0 * cfg.beam.length], rtol=1e-9)


@pytest.mark.parametrize("actuator_model", ["force_pair", "moment_pair"])
def test_momentum_balances_along_a_dynamic_run(actuator_model):
    """dP/dt = R + F_tip and dH/dt = M_c + L F_tip + mu V_a, with R = -clamp_force and M_c = -clamp_moment the
    support's loads on the beam. P and H are formed from the physical state and the base velocity; their rates by
    central differences over a smooth run (all three inputs moving), against the loads the FMU runtime reports.
    The actuator's loads have no net force in either model; in force_pair they have a net moment (mu), which the
    clamp reacts; in moment_pair none."""
    cfg = reference_config(2, actuator_model=actuator_model)
    mm = modal_model(cfg)
    inertia, n, L = mm.inertia, mm.w2.size, cfg.beam.length
    assert (inertia.actuator_moment == 0.0) == (actuator_model == "moment_pair")
    plant = DiscretePlant(mm, initial_state(mm.model))
    h, steps = 2e-6, 25000

    def inputs(t):
        return 40.0 * np.sin(2 * np.pi * 7 * t), 0.2 * np.cos(2 * np.pi * 3 * t), 5.0 * np.sin(2 * np.pi * 11 * t)

    # the base velocity: the exact integral of the acceleration
    def vb(t):
        return -5.0 * np.cos(2 * np.pi * 11 * t) / (2 * np.pi * 11)

    P, H, loads, u = [], [], [], []
    for k in range(steps + 1):
        t = k * h
        V, F, a = inputs(t)
        qd = plant.x[n:]
        P.append(inertia.mass * vb(t) + inertia.m_f @ qd)
        H.append(inertia.first_moment * vb(t) + inertia.n_f @ qd)
        loads.append(plant.clamp_loads(V, F, a))
        u.append((V, F))
        V1, F1, a1 = inputs(t + h / 2)  # the inputs at mid-step, held: second order in h
        plant.step(h, V1, F1, a1)
    P, H, loads, u = map(np.array, (P, H, loads, u))
    dP = (P[2:] - P[:-2]) / (2 * h)
    dH = (H[2:] - H[:-2]) / (2 * h)
    R, Mc = -loads[1:-1, 0], -loads[1:-1, 1]
    V, F = u[1:-1, 0], u[1:-1, 1]
    np.testing.assert_allclose(dP, R + F, atol=1e-4 * np.ptp(R + F))
    np.testing.assert_allclose(dH, Mc + L * F + inertia.actuator_moment * V, atol=1e-4 * np.ptp(Mc + L * F))


def _two_pairs(actuator_model: str = "force_pair", n_elements: int = 16) -> SmartBeamConfig:
    """Two pairs of 7.5 cm patches, at the clamp and at 0.225..0.3 m, on the 16-element reference beam."""
    cfg = reference_config(2, n_elements=n_elements, actuator_model=actuator_model)
    p = cfg.patch
    return replace(cfg, patch=(replace(p, start=0.0, length=0.075), replace(p, start=0.225, length=0.075)))


@pytest.mark.parametrize("cfg", [reference_config(2), reference_config(4, actuator_model="moment_pair"),
                                 reference_config(2, n_elements=16), _two_pairs(), _two_pairs("moment_pair")],
                         ids=["p2", "p4-moment", "p2-16", "two-pairs", "two-pairs-moment"])
def test_physical_and_modal_clamp_rows_agree(cfg):
    # two derivations: the physical state space forms the loads from M, K, C (q'' solved by Cholesky), the modal
    # model from the modes' momentum shares; x = [q; q'] maps to [eta; eta'] by Phi^T M
    ss, mm = state_space_matrices(cfg), modal_model(cfg)
    k = mm.n_channels + 2  # the clamp rows follow the sensors and the tip's two
    PtM = mm.Phi.T @ mm.model.M
    Z = np.zeros_like(PtM)
    T = np.block([[PtM, Z], [Z, PtM]])
    np.testing.assert_allclose(mm.C_clamp @ T, ss.C[k:], atol=1e-10 * np.abs(ss.C[k:]).max())
    # each feedthrough is a small difference of terms of order 1 (the tip force's is l^T b_tip - 1 for the force,
    # k^T b_tip - L for the moment): compared to round-off of those terms
    scale = np.array([[1.0, 1.0, mm.inertia.mass], [1.0, cfg.beam.length, mm.inertia.first_moment]])
    np.testing.assert_allclose(mm.D_clamp, ss.D[k:], rtol=1e-8, atol=1e-13 * scale.max())
    # the base acceleration's feedthrough is the clamp node's condensed mass M_00 - M_0f^T M^-1 M_0f
    M_all = mm.model.M_free
    c0 = M_all[2:, 0]
    np.testing.assert_allclose(mm.clamp_mass, M_all[0, 0] - c0 @ np.linalg.solve(mm.model.M, c0), rtol=1e-9)


@pytest.mark.parametrize("cfg", [reference_config(2), reference_config(2, actuator_model="moment_pair"),
                                 reference_config(3, n_elements=8)], ids=["p2", "p2-moment", "p3-8"])
def test_loads_are_the_unclamped_equations_reactions_at_the_clamp(cfg):
    """At a random state and inputs, the clamp's two rows of the unclamped equations
    ``M_all ü + C_all u̇ + K_all u = f_all + [R; M_c; 0]`` give the support's force and moment on the beam; with
    the Rayleigh model's mass-proportional forces (relative to the clamp) taken by the support, the loads on the
    support are ``−(R − α m_fᵀ q̇)`` and ``−(M_c − α n_fᵀ q̇)``. Element 1's matrices come from the element
    routine, the accelerations from the clamped equations solved here: no momentum vector of the model is used."""
    from smartbeam.runtime.fem import element_matrices
    from smartbeam.runtime.model import sensor_actuator_vectors, tip_vector

    mm = modal_model(cfg)
    model = mm.model
    n = mm.w2.size
    rng = np.random.default_rng(24)
    q, qd = rng.normal(size=n) * 1e-3, rng.normal(size=n) * 1e-2
    V, F, a = 30.0, 0.2, 4.0
    b = cfg.beam
    Ke, Me = element_matrices(cfg.element_length, [b.bending_stiffness], [b.mass_per_length])  # element 1: bare
    assert cfg.patch_nodes[0] >= 1
    alpha, beta = cfg.damping.alpha, cfg.damping.beta
    _, h = sensor_actuator_vectors(model)
    # the clamped equations with the base's inertia: M (q'' + r a) + M_f0 a + C q' + K q = h V + e F
    M_all = model.M_free
    r_all = np.zeros(M_all.shape[0])
    r_all[0::2] = 1.0
    rhs = h * V + tip_vector(model) * F - M_all[2:] @ r_all * a - model.C @ qd - model.K @ q
    qdd = np.linalg.solve(model.M, rhs)
    u_dd = r_all * a + np.concatenate([[0.0, 0.0], qdd])  # absolute accelerations
    u, u_d = np.concatenate([[0.0, 0.0], q]), np.concatenate([[0.0, 0.0], qd])  # (a rigid offset: no force)
    K1, C1 = Ke[0][:2], alpha * Me[0][:2] + beta * Ke[0][:2]  # the clamp's rows: element 1 only
    rows = M_all[:2] @ u_dd + K1 @ u[:4] + C1 @ u_d[:4]  # actuator loads at the clamp node: none (patch off it)
    s_all = np.where(np.arange(M_all.shape[0]) % 2 == 0, np.repeat(model.x_nodes, 2), 1.0)  # rigid rotation
    # the mass-proportional damping's net force and moment, alpha r^T M_all u', alpha s^T M_all u'
    expected = [-(rows[0] - alpha * r_all @ M_all @ u_d), -(rows[1] - alpha * s_all @ M_all @ u_d)]
    plant = DiscretePlant(mm)
    plant.x = np.concatenate([q, qd])
    np.testing.assert_allclose(plant.clamp_loads(V, F, a), expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())
