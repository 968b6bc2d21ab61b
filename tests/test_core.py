"""Physics of the core library: FEM, state space, reduction, controller design."""
from __future__ import annotations

import warnings
from dataclasses import replace

import control
import numpy as np
import pytest

from smartbeam.design.compensator import closed_loop_poles, design_compensator, simulate
from smartbeam.runtime.config import ControllerSettings, SmartBeamConfig, reference_config
from smartbeam.runtime.fem import assemble, natural_frequencies, static_deflection
from smartbeam.design.reduction import DroppedModeWarning, balanced_truncation, modal_truncation
from smartbeam.runtime.config import Mesh
from smartbeam.design.statespace import state_space, state_space_matrices, zoh
from smartbeam.runtime.model import initial_state, modal_model
from smartbeam.runtime.plant import DiscretePlant
from smartbeam.design.analysis import settling_time

# Roots of cos(βL) cosh(βL) = -1 (clamped–free Euler–Bernoulli beam), e.g.
# Blevins, "Formulas for Natural Frequency and Mode Shape", Table 8-1.
BETA_L = np.array([1.875104068711961, 4.694091132974175, 7.854757438237613])


def bare(n_elements: int = 20) -> SmartBeamConfig:
    return SmartBeamConfig(patch=None, mesh=replace(SmartBeamConfig().mesh, n_elements=n_elements))


def analytic_frequencies_hz(cfg: SmartBeamConfig) -> np.ndarray:
    b = cfg.beam
    return BETA_L**2 / (2 * np.pi) * np.sqrt(b.bending_stiffness / (b.mass_per_length * b.length**4))


def test_bare_beam_frequencies_match_euler_bernoulli():
    cfg = bare(20)
    f = natural_frequencies(cfg, 3)
    np.testing.assert_allclose(f, analytic_frequencies_hz(cfg), rtol=1e-3)


def test_frequency_convergence_rate_is_that_of_hermite_cubics():
    # Hermite cubic elements: eigenvalue error O(h^4) (Strang & Fix, ch. 6), so
    # the log-log slope of frequency error against h is about 4.
    ns = np.array([4, 8, 16])
    errors = []
    for n in ns:
        cfg = bare(int(n))
        errors.append(natural_frequencies(cfg, 3) / analytic_frequencies_hz(cfg) - 1)
    errors = np.array(errors)
    assert np.all(errors > 0)  # consistent-mass FE frequencies converge from above
    for mode in range(3):
        slope = np.polyfit(np.log(1.0 / ns), np.log(errors[:, mode]), 1)[0]
        assert 3.5 < slope < 4.5, (mode, slope)


@pytest.mark.parametrize("n_elements", [1, 3, 20])
def test_static_tip_deflection_is_exact(n_elements):
    cfg = bare(n_elements)
    P = 0.7
    q = static_deflection(assemble(cfg), P)
    # P L^3 / (3 EI): Hermite cubics reproduce the cubic static solution exactly,
    # up to round-off, which grows with cond(K) ~ n_e^4 (2e-11 at 20 elements).
    expected = P * cfg.beam.length**3 / (3 * cfg.beam.bending_stiffness)
    np.testing.assert_allclose(q[-2], expected, rtol=1e-15 * max(n_elements, 4) ** 4)


@pytest.mark.parametrize("element", [1, 2, 4])
def test_total_mass_from_mass_matrix(element):
    cfg = reference_config(element)
    model = assemble(cfg)
    r = np.zeros(model.M_free.shape[0])
    r[0::2] = 1.0  # rigid-body translation: w = 1, θ = 0 at every node
    b, p = cfg.beam, cfg.patch
    expected = b.density * b.width * b.thickness * (b.length - p.length) + b.width * (
        b.density * b.thickness + 2 * p.density * p.thickness
    ) * p.length
    np.testing.assert_allclose(r @ model.M_free @ r, expected, rtol=1e-13)


@pytest.mark.parametrize("n_elements", [1, 4, 9])
def test_clamped_matrices_symmetric_positive_definite(n_elements):
    cfg = SmartBeamConfig(patch=None, mesh=replace(SmartBeamConfig().mesh, n_elements=n_elements))
    model = assemble(cfg)
    for mat in (model.M, model.K, model.C):
        np.testing.assert_array_equal(mat, mat.T)
        assert np.linalg.eigvalsh(mat).min() > 0
    assert state_space_matrices(cfg).n_states == 4 * n_elements


def test_patch_spanning_several_elements_and_sensor_actuator_placement():
    cfg = SmartBeamConfig(mesh=replace(SmartBeamConfig().mesh, n_elements=8))  # patch = elements 3 and 4
    model = assemble(cfg)
    assert model.is_piezo.tolist() == [False, False, True, True, False, False, False, False]
    m = state_space_matrices(cfg)
    n = model.n_dof
    # force_pair: actuator on w of nodes 2 and 4; sensor on θ of nodes 2 and 4.
    h = model.M @ m.B[n:, 0]
    assert set(np.flatnonzero(np.abs(h) > 1e-15)) == {model.w_dof(2), model.w_dof(4)}
    assert set(np.flatnonzero(m.C[0, n:])) == {model.theta_dof(2), model.theta_dof(4)}
    np.testing.assert_allclose(h[model.w_dof(2)], -h[model.w_dof(4)], rtol=1e-12)


def test_state_space_names_and_static_gain():
    cfg = reference_config(2)
    sys = state_space(cfg)
    assert sys.input_labels == ["actuator_voltage", "tip_force", "base_acceleration"]
    assert sys.output_labels == ["sensor_voltage", "tip_displacement", "tip_velocity", "clamp_force", "clamp_moment"]
    # DC gain tip_force -> tip_displacement is the static compliance e_tipᵀ K⁻¹ e_tip.
    dc = control.dcgain(sys[1, 1])
    np.testing.assert_allclose(dc, static_deflection(assemble(cfg), 1.0)[-2], rtol=1e-8)
    x0 = initial_state(cfg)
    np.testing.assert_allclose(state_space_matrices(cfg).C[1] @ x0, cfg.experiment.initial_tip_displacement, rtol=1e-14)


def test_zoh_against_python_control():
    m = state_space_matrices(reference_config(2))
    Phi, Gam = zoh(m.A, m.B, 1e-3)
    d = control.c2d(control.ss(m.A, m.B, m.C, m.D), 1e-3, method="zoh")
    np.testing.assert_allclose(Phi, d.A, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(Gam, d.B, rtol=1e-10, atol=1e-18)


def analytic_free_tip_response(m, t):
    """Free response from the initial state, mode by mode in closed form (all modes underdamped here).

    η_i(t) = e^{−ζωt} (η_i0 cos ω_d t + ζω η_i0 / ω_d sin ω_d t), q = Φ η (mass-normalised Φ).
    """
    model = m.model
    mm = modal_model(model)  # the plant's own modes: this checks the stepping, not the eigensolver
    w2, Phi = mm.w2, mm.Phi
    w = np.sqrt(w2)
    zeta = mm.c / (2 * w)
    assert zeta.max() < 1
    eta0 = Phi.T @ model.M @ initial_state(model)[: model.n_dof]
    wd = w * np.sqrt(1 - zeta**2)
    decay = np.exp(-np.outer(t, zeta * w))
    eta = decay * (eta0 * np.cos(np.outer(t, wd)) + zeta * w * eta0 / wd * np.sin(np.outer(t, wd)))
    return eta @ Phi[model.tip_dof]


def test_plant_steps_the_free_response_exactly():
    """The modal ZOH of DiscretePlant reproduces the closed-form modal solution to round-off."""
    m = state_space_matrices(reference_config(2))
    t = np.arange(10001) * 1e-3
    ref = analytic_free_tip_response(m, t)
    plant = DiscretePlant(modal_model(m.model), initial_state(m.model))
    w = np.array([plant.output()[1]] + [plant.step(1e-3, 0.0, 0.0)[1] for _ in t[1:]])
    assert np.abs(w - ref).max() <= 1e-12 * np.abs(ref).max()
    # The dense expm of the physical state (Φ = e^{A h} of the stiff 16-state A) is less accurate
    # (5.7e-10 of range here), bounded loosely: the reason the plant is stepped per mode.
    Phi, _ = zoh(m.A, m.B, 1e-3)
    x = initial_state(m.model)
    w_dense = [x[m.model.tip_dof]]
    for _ in t[1:]:
        x = Phi @ x
        w_dense.append(x[m.model.tip_dof])
    assert np.abs(np.array(w_dense) - ref).max() <= 1e-8 * np.abs(ref).max()


def test_plant_elementwise_and_fused_paths_agree_with_inputs():
    """Above DENSE_MAX states the modal step is elementwise; below, one fused mat-vec: same numbers."""
    cfg = replace(reference_config(2), mesh=Mesh(32))  # 128 states > DENSE_MAX
    m = modal_model(cfg)
    fast = DiscretePlant(m, initial_state(m.model))
    assert fast.n_states > DiscretePlant.DENSE_MAX and not fast._dense
    fused = DiscretePlant(m, initial_state(m.model))
    fused._dense = True
    rng = np.random.default_rng(3)
    for h in (1e-3, 2.5e-4, 1e-3):  # several step sizes, cached
        for _ in range(300):
            u, f = rng.normal(0, 50), rng.normal(0, 0.01)
            a, b = fast.step(h, u, f), fused.step(h, u, f)
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())
    np.testing.assert_allclose(fast.x, fused.x, rtol=0, atol=1e-12 * np.abs(fused.x).max())
    # the physical state round-trips through the modal coordinates
    x = fast.x
    fast.x = x
    np.testing.assert_allclose(fast.x, x, rtol=0, atol=1e-12 * np.abs(x).max())


def test_balanced_truncation_keeps_three_lowest_modes_for_force_pair():
    with warnings.catch_warnings():
        warnings.simplefilter("error", DroppedModeWarning)
        red = balanced_truncation(reference_config(2), 6)
    assert red.retained_modes == (1, 2, 3)
    for mode in red.retained:
        assert mode.relative_frequency_error < 0.01


def test_moment_pair_balanced_drops_low_mode_and_modal_keeps_them():
    cfg = reference_config(2, actuator_model="moment_pair")
    with pytest.warns(DroppedModeWarning, match="dropped lower mode"):
        red = balanced_truncation(cfg, 6)
    assert 1 in red.dropped_low_modes
    modal = modal_truncation(cfg, 6)
    assert modal.retained_modes == (1, 2, 3)
    np.testing.assert_allclose([m.reduced_frequency_hz for m in modal.retained], natural_frequencies(cfg, 3),
                               rtol=1e-12)


def test_balanced_truncation_error_bound():
    cfg = reference_config(2)
    red = balanced_truncation(cfg, 6)
    m = state_space_matrices(cfg)
    full = control.ss(m.A, m.B[:, :1], m.C[:1], m.D[:1, :1])
    err = control.linfnorm(full - red.as_statespace())[0]
    bound = 2 * red.hankel_singular_values[6:].sum()  # Glover 1984: ‖G − G_r‖∞ ≤ 2 Σ_{i>r} σ_i
    assert err <= bound


def test_closed_loop_poles_inside_unit_circle():
    cfg = reference_config(2)
    red = balanced_truncation(cfg, 6)
    comp = design_compensator(red.A, red.B, red.C, ControllerSettings())
    poles = closed_loop_poles(cfg, comp)
    assert len(poles) == 16 + 6
    assert np.abs(poles).max() < 1.0
    # The placed regulator and observer poles are the eigenvalues they were asked to be.
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(comp.Phi - comp.Gamma @ comp.K)),
                               np.sort_complex(comp.regulator_poles), rtol=1e-9)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(comp.Phi - comp.L @ comp.C)),
                               np.sort_complex(comp.observer_poles), rtol=1e-9)


def test_closed_loop_settles_ten_times_faster_within_voltage_limit():
    cfg = reference_config(2)
    settings = ControllerSettings()
    red = balanced_truncation(cfg, 6)
    comp = design_compensator(red.A, red.B, red.C, settings)
    closed = simulate(cfg, comp, stop_time=10.0)
    # Open loop barely decays in 10 s (first-mode damping ratio ~1.5e-3): simulate long enough.
    opened = simulate(cfg, None, stop_time=150.0, step_size=1e-3)
    w0 = cfg.experiment.initial_tip_displacement
    t_closed = settling_time(closed["time"], closed["tip_displacement"], w0)
    t_open = settling_time(opened["time"], opened["tip_displacement"], w0)
    assert np.isfinite(t_open) and t_closed * 10 <= t_open
    assert np.abs(closed["actuator_voltage"]).max() <= settings.voltage_limit
    assert np.abs(closed["actuator_voltage"]).max() == settings.voltage_limit  # the reference run saturates


def _bad_configs():
    ok = SmartBeamConfig()
    return [
        ("BeamProperties.length", lambda: replace(ok.beam, length=-0.3)),
        ("BeamProperties.width", lambda: replace(ok.beam, width=0.0)),
        ("BeamProperties.thickness", lambda: replace(ok.beam, thickness=float("nan"))),
        ("BeamProperties.youngs_modulus", lambda: replace(ok.beam, youngs_modulus=float("inf"))),
        ("BeamProperties.density", lambda: replace(ok.beam, density=-1.0)),
        ("PiezoPatch.thickness", lambda: replace(ok.patch, thickness=0.0)),
        ("PiezoPatch.youngs_modulus", lambda: replace(ok.patch, youngs_modulus=-68e9)),
        ("PiezoPatch.density", lambda: replace(ok.patch, density=float("nan"))),
        ("PiezoPatch.length", lambda: replace(ok.patch, length=0.0)),
        ("Mesh.n_elements", lambda: replace(ok.mesh, n_elements=0)),
        ("leaves the beam", lambda: replace(ok, patch=replace(ok.patch, start=0.25))),
        ("PiezoPatch.start = 0.08 m does not fall on an element node",
         lambda: replace(ok, patch=replace(ok.patch, start=0.08))),
        # bounds from physics and cost (config.BOUNDS): values that would overflow or never finish
        ("BeamProperties.youngs_modulus = 1e+308 is invalid: must lie in [1000, 1e+13]",
         lambda: replace(ok.beam, youngs_modulus=1e308)),
        ("Damping.beta = 1e+300 is invalid: must lie in [0, 1]", lambda: replace(ok.damping, beta=1e300)),
        ("Mesh.n_elements = 2147483647 is invalid: must be an integer in [1, 1000]",
         lambda: replace(ok.mesh, n_elements=2**31 - 1)),
        # within the node tolerance (1e-9 of the beam length) of its start: it would snap to no element
        ("piezo_length = 5e-07 m is invalid: the patch must cover at least one element",
         lambda: SmartBeamConfig.from_parameters({"beam_length": 1000.0, "piezo_start": 250.0,
                                                  "piezo_length": 5e-7})),
        ("ControllerSettings.sample_period = 1e-300 is invalid: must lie in [1e-06, 10]",
         lambda: ControllerSettings(sample_period=1e-300)),
        # the flat (FMU) names where the user gave flat names
        ("piezo_start = 0.08 m does not fall on an element node",
         lambda: SmartBeamConfig.from_parameters({"piezo_start": 0.08})),
        ("beam_thickness = -0.001 is invalid", lambda: SmartBeamConfig.from_parameters({"beam_thickness": -1e-3})),
        ("PiezoPatch.start+length = 0.145", lambda: replace(ok, patch=replace(ok.patch, length=0.07))),
        ("SmartBeamConfig.actuator_model", lambda: replace(ok, actuator_model="bimorph")),
        ("ControllerSettings.target_damping_ratio", lambda: ControllerSettings(target_damping_ratio=1.5)),
        ("ControllerSettings.voltage_limit", lambda: ControllerSettings(voltage_limit=0.0)),
        ("ControllerSettings.reduction_order", lambda: ControllerSettings(reduction_order=5)),
    ]


@pytest.mark.parametrize("field,make", _bad_configs(), ids=[f for f, _ in _bad_configs()])
def test_bad_configuration_names_the_field(field, make):
    with pytest.raises(ValueError) as err:
        make()
    assert field in str(err.value)
    assert "must" in str(err.value)  # says what is allowed


def test_from_parameters_rejects_unknown_name():
    with pytest.raises(ValueError, match="unknown beam parameter 'beam_lenght'"):
        SmartBeamConfig.from_parameters({"beam_lenght": 0.3})


@pytest.mark.parametrize("n_elements,element,actuator", [(4, 2, "force_pair"), (4, 4, "moment_pair"),
                                                        (16, 2, "force_pair"), (16, 4, "force_pair")])
def test_balanced_truncation_equals_python_controls_on_the_same_realisation(n_elements, element, actuator):
    """The square-root balancing on the modal Gramians (O(n²)) against python-control's balanced_reduction
    and hankel_singular_values (SLICOT ab09ad and sb03md, O(n³)) on the same modal realisation: Hankel
    singular values kept to 1e-10 relative (the round-off tail, below 1e-8 of the largest, to that), the
    reduced transfer function to 1e-8 of its peak. (On the physical realisation SLICOT's Gramians lose 1e-6
    at 4 elements and 2e-4 at 16: its A is badly scaled; the modal realisation's transfer function equals the
    physical one to 1e-9, checked here too.)"""
    import scipy.linalg as sl

    from smartbeam.design import reduction as R

    cfg = SmartBeamConfig.from_parameters({"n_elements": n_elements, "actuator_model": actuator},
                                          reference_config(element))
    blocks, b, p = R._energy_realisation(cfg)
    n = blocks.shape[0]
    A = sl.block_diag(*blocks)
    B = np.zeros((2 * n, 1))
    B[1::2] = b
    C = np.zeros((1, 2 * n))
    C[:, 1::2] = p.T
    modal = control.ss(A, B, C, 0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DroppedModeWarning)
        red = balanced_truncation(cfg, 6)
    ref_hsv = np.asarray(control.hankel_singular_values(modal)).real  # its tail is round-off, complex at 1e-16
    np.testing.assert_allclose(red.hankel_singular_values[:6], ref_hsv[:6], rtol=1e-10)
    np.testing.assert_allclose(red.hankel_singular_values, ref_hsv, rtol=0, atol=1e-8 * ref_hsv[0])
    ref = control.balanced_reduction(modal, 6)
    w = np.geomspace(1.0, 2e4, 600)  # rad/s, past the third mode
    H = np.array([(red.C @ np.linalg.solve(1j * x * np.eye(6) - red.A, red.B))[0, 0] for x in w])
    Hr = np.array([(np.asarray(ref.C) @ np.linalg.solve(1j * x * np.eye(6) - np.asarray(ref.A),
                                                         np.asarray(ref.B)))[0, 0] for x in w])
    assert np.abs(H - Hr).max() <= 1e-8 * np.abs(Hr).max()
    m = state_space_matrices(cfg)  # the physical model's transfer function, by a direct solve
    for x in (10.0, 100.0, 1000.0):
        s = 1j * x
        Hp = (m.C[:1] @ np.linalg.solve(s * np.eye(m.A.shape[0]) - m.A, m.B[:, :1]))[0, 0]
        Hm = (C @ np.linalg.solve(s * np.eye(2 * n) - A, B))[0, 0]
        assert abs(Hm - Hp) <= 1e-9 * abs(Hp)


def test_direct_gain_interval_equals_bisection_of_the_eigenvalues():
    """The Nyquist crossings (O(n) per frequency) against a bisection of the closed-loop eigenvalue test to
    1e-10 (what the build used to do, to 1e-6): both ends to 1e-8, both patches, 4 and 16 elements; the
    element-2 reference interval is (-5.65e6, 2.32e7) V/V (the build record of the standalone FMUs)."""
    from smartbeam.design.compensator import _direct_stable, direct_gain_interval

    def bisect(cfg, sign):
        lo, hi = 0.0, None
        for e in range(-3, 13):
            g = sign * 10.0**e
            if not _direct_stable(cfg, g, 1e-3, 100.0):
                hi = g
                break
            lo = g
        while abs(hi - lo) > 1e-10 * abs(hi):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if _direct_stable(cfg, mid, 1e-3, 100.0) else (lo, mid)
        return lo

    for n, element in ((4, 2), (4, 4), (16, 2), (16, 4)):
        cfg = SmartBeamConfig.from_parameters({"n_elements": n}, reference_config(element))
        lo, hi = direct_gain_interval(cfg, 1e-3)
        assert abs(lo - bisect(cfg, -1.0)) <= 1e-8 * abs(lo)
        assert abs(hi - bisect(cfg, 1.0)) <= 1e-8 * abs(hi)
        if (n, element) == (4, 2):
            assert round(lo, -4) == -5.65e6 and round(hi, -5) == 2.32e7
