"""Control laws beyond pole placement: LQG and PPF, checked against theory and on the full plant.

References: the discrete and continuous Riccati equations (scipy's solvers, independent of
python-control's wrappers for the discrete ones; python-control's continuous ``lqr``/``lqe`` for
the T -> 0 limit); the steady-state error covariance of a predictor (a discrete Lyapunov
equation); PPF's static stability bound for a collocated pair (Fanson & Caughey 1990); the
open-loop 2 % settling times of the reference release (86.2 s and 192.3 s: `smartbeam report`,
400 s runs of the beam FMU; recomputed here with the monolithic simulation).
"""
from __future__ import annotations

import warnings
from dataclasses import replace

import control
import numpy as np
import pytest
import scipy.linalg as sl

from smartbeam.design.analysis import settling_time
from smartbeam.design.compensator import closed_loop_poles, design_compensator, simulate
from smartbeam.design.laws import (design_lqg, design_pid, design_ppf, energy_coordinates, lqg_gains,
                                   pid_compensator, pid_gains, ppf_continuous, ppf_gain_bound)
from smartbeam.design.reduction import DroppedModeWarning, reduce_model
from smartbeam.design.statespace import full_modal_model, state_space_matrices, zoh
from smartbeam.runtime.config import ControllerSettings, reference_config
from smartbeam.runtime.model import modal_model

SETTINGS = ControllerSettings()


def _textbook():
    """A lightly damped mass-spring-damper with a force input and a position sensor (m = 1, k = 4, c = 0.2)."""
    A = np.array([[0.0, 1.0], [-4.0, -0.2]])
    B = np.array([[0.0], [1.0]])
    C = np.array([[1.0, 0.0]])
    return A, B, C


def _reduced(element, method):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DroppedModeWarning)
        return reduce_model(reference_config(element), SETTINGS.reduction_order, method)


def _law(law, element, method):
    cfg = reference_config(element)
    red = _reduced(element, method)
    if law == "pole_placement":
        return design_compensator(red.A, red.B, red.C, SETTINGS)
    if law == "lqg":
        return design_lqg(red.A, red.B, red.C, cfg, SETTINGS)
    if law == "pid":
        return design_pid(red.retained_modes, cfg, SETTINGS)
    return design_ppf([2 * np.pi * m.reduced_frequency_hz for m in red.retained], cfg, SETTINGS)


# --- LQG ----------------------------------------------------------------------------------------------

def test_lqr_gain_solves_the_discrete_riccati_equation():
    """K = (R + ΓᵀPΓ)⁻¹ ΓᵀPΦ with P from scipy's DARE solver."""
    A, B, C = _textbook()
    Phi, Gam = zoh(A, B, 0.05)
    Q, R = np.diag([3.0, 0.5]), np.array([[0.2]])
    K, _ = lqg_gains(Phi, Gam, C, Q, R, np.eye(2), np.eye(1))
    P = sl.solve_discrete_are(Phi, Gam, Q, R)
    np.testing.assert_allclose(K, np.linalg.solve(R + Gam.T @ P @ Gam, Gam.T @ P @ Phi), rtol=1e-10)


def test_lqg_approaches_the_continuous_design_as_the_sample_period_shrinks():
    """Σ (xᵀQx + uᵀRu) T → ∫ (xᵀQx + uᵀRu) dt and noise W T, V / T: K → control.lqr, L / T → control.lqe."""
    A, B, C = _textbook()
    Q, R, W, V = np.diag([3.0, 0.5]), np.array([[0.2]]), np.diag([0.3, 1.0]), np.array([[0.01]])
    Kc, _, _ = control.lqr(A, B, Q, R)
    Lc, _, _ = control.lqe(A, np.eye(2), C, W, V)
    errors = []
    for T in (1e-2, 1e-3):
        Phi, Gam = zoh(A, B, T)
        K, L = lqg_gains(Phi, Gam, C, Q * T, R * T, W * T, V / T)
        errors.append((np.abs(K - Kc).max() / np.abs(Kc).max(), np.abs(L / T - Lc).max() / np.abs(Lc).max()))
    # first order in T: 10 times smaller T, 10 times smaller error (measured 2.8e-3 and 6.8e-3 at T = 1 ms)
    for k in range(2):
        assert errors[1][k] < 1e-2 and 0.07 < errors[1][k] / errors[0][k] < 0.13, errors


def test_kalman_predictor_error_covariance_is_dlqe_s_and_minimal():
    """The predictor's steady error covariance (Lyapunov of e⁺ = (Φ − LC) e + w − L v) equals dlqe's P,
    and any other gain gives a larger one."""
    A, B, C = _textbook()
    Phi, Gam = zoh(A, B, 0.05)
    W, V = np.diag([0.3, 1.0]), np.array([[0.01]])
    _, L = lqg_gains(Phi, Gam, C, np.eye(2), np.eye(1), W, V)
    _, P_ref, _ = control.dlqe(Phi, np.eye(2), C, W, V)

    def cov(L):
        Ae = Phi - L @ C
        return sl.solve_discrete_lyapunov(Ae, W + L @ V @ L.T)

    np.testing.assert_allclose(cov(L), P_ref, rtol=1e-9)
    for dL in (np.array([[0.01], [0.0]]), np.array([[0.0], [-0.02]])):
        assert np.trace(cov(L + dL)) > np.trace(cov(L))


def test_energy_coordinates_of_a_modal_reduction_are_the_full_model_s_modes():
    """For modal truncation z = (ω η, η̇) of the full model's modes 1..3: the transformed model is
    [[0, ω], [−ω, −c]] per mode with the full model's mass-normalised modal input."""
    cfg = reference_config(2)
    red = _reduced(2, "modal")
    S = energy_coordinates(red.A, red.B, cfg)
    Az, Bz = S @ red.A @ np.linalg.inv(S), S @ np.asarray(red.B).reshape(-1, 1)
    mm = modal_model(cfg)
    for k in range(3):
        w, c, b = np.sqrt(mm.w2[k]), mm.c[k], mm.b[k, 0]
        np.testing.assert_allclose(Az[2 * k:2 * k + 2, 2 * k:2 * k + 2], [[0, w], [-w, -c]], rtol=1e-6,
                                   atol=1e-6 * w)
        np.testing.assert_allclose(Bz[2 * k:2 * k + 2, 0], [0.0, b], rtol=1e-6, atol=1e-9 * abs(b))


# --- PPF --------------------------------------------------------------------------------------------------

def _ppf_position_loop_poles(cfg, gamma):
    """Continuous poles of the full plant with the textbook PPF on the collocated position pᵀq."""
    m = state_space_matrices(cfg)
    n = m.A.shape[0] // 2
    p = np.asarray(m.C[0, n:])  # V_s = pᵀ q̇: the position signal is pᵀ q
    Cpos = np.concatenate([p, np.zeros(n)])[None, :]
    red = _reduced(2, "modal")
    w = [2 * np.pi * r.full_frequency_hz for r in red.retained]
    Af, Bf, Kf = ppf_continuous(w, cfg, SETTINGS, washout=False, gain_fraction=gamma)
    Ba = m.B[:, :1]
    top = np.hstack([m.A, Ba @ Kf])
    bottom = np.hstack([Bf @ Cpos, Af])
    return np.linalg.eigvals(np.vstack([top, bottom]))


@pytest.mark.parametrize("gamma", [0.3, 0.9, 0.99])
def test_ppf_is_stable_below_its_static_bound_with_a_collocated_pair(gamma):
    """moment_pair: actuator moments where the sensor measures rotation (h ∝ p). All 16 plant states."""
    cfg = reference_config(2, actuator_model="moment_pair")
    assert np.max(_ppf_position_loop_poles(cfg, gamma).real) < 0


def test_ppf_bound_is_sharp():
    """Just above 1/P0 the static stiffness K − h g pᵀ is indefinite: a real pole crosses into the right half-plane."""
    cfg = reference_config(2, actuator_model="moment_pair")
    lam = _ppf_position_loop_poles(cfg, 1.01)
    assert np.max(lam.real) > 0
    assert abs(lam[np.argmax(lam.real)].imag) < 1e-9  # a divergence, not a flutter
    assert ppf_gain_bound(cfg) > 0


@pytest.mark.parametrize("gamma", [0.3, 0.6, 0.9])
def test_ppf_as_run_is_stable_with_a_collocated_pair(gamma):
    """The discrete PPF the FMU runs (leaky integral of the strain-rate sensor, ZOH at T_s), full plant."""
    cfg = reference_config(2, actuator_model="moment_pair")
    red = _reduced(2, "modal")
    comp = design_ppf([2 * np.pi * r.reduced_frequency_hz for r in red.retained], cfg,
                      replace(SETTINGS, ppf_gain_fraction=gamma), back_off=False)
    assert np.abs(closed_loop_poles(cfg, comp)).max() < 1


def test_ppf_as_run_has_another_bound_than_the_textbook_form():
    """The washout and the sampling move the bound: at T_s = 0.1 ms, gamma = 0.95 < 1 is unstable with the
    collocated pair (measured max |z| 1.00005) -- why the rule backs the gain off on the full plant."""
    cfg = reference_config(2, actuator_model="moment_pair")
    red = _reduced(2, "modal")
    w = [2 * np.pi * r.reduced_frequency_hz for r in red.retained]
    fast = replace(SETTINGS, sample_period=1e-4, ppf_gain_fraction=0.95)
    assert np.abs(closed_loop_poles(cfg, design_ppf(w, cfg, fast, back_off=False))).max() > 1
    backed = design_ppf(w, cfg, fast)
    assert backed.gain_fraction < 0.95 and np.abs(closed_loop_poles(cfg, backed)).max() < 1


# --- every law on the reference cases ------------------------------------------------------------------------

OPEN_LOOP_SETTLING = {}


def _open_loop_settling(element):
    if element not in OPEN_LOOP_SETTLING:
        r = simulate(reference_config(element), None, stop_time=400.0)
        OPEN_LOOP_SETTLING[element] = settling_time(r["time"], r["tip_displacement"], r["tip_displacement"][0])
    return OPEN_LOOP_SETTLING[element]


@pytest.mark.parametrize("law, element, method", [
    ("pole_placement", 2, "balanced"), ("pole_placement", 2, "modal"), ("pole_placement", 4, "modal"),
    ("lqg", 2, "balanced"), ("lqg", 2, "modal"), ("lqg", 4, "modal"),
    ("ppf", 2, "balanced"), ("ppf", 2, "modal"), ("ppf", 4, "modal"),
    ("pid", 2, "balanced"), ("pid", 2, "modal")])
def test_stable_laws_settle_ten_times_faster_within_the_voltage_limit(law, element, method):
    cfg = reference_config(element)
    comp = _law(law, element, method)
    assert np.abs(closed_loop_poles(cfg, comp)).max() < 1
    r = simulate(cfg, comp, stop_time=10.0)
    ts = settling_time(r["time"], r["tip_displacement"], r["tip_displacement"][0])
    assert np.isfinite(ts) and ts * 10 <= _open_loop_settling(element), (ts, _open_loop_settling(element))
    assert np.abs(r["actuator_voltage"]).max() <= SETTINGS.voltage_limit


@pytest.mark.parametrize("law", ["pole_placement", "lqg", "ppf", "pid"])
def test_balanced_designs_for_element4_drop_mode_1_and_do_not_settle(law):
    """The study's method on element 4: balanced truncation keeps modes 2-4, and no law on that model damps
    mode 1 (stable, but not settled in 10 s) -- what the report says."""
    red = _reduced(4, "balanced")
    assert red.retained_modes == (2, 3, 4)
    cfg = reference_config(4)
    comp = _law(law, 4, "balanced")
    assert np.abs(closed_loop_poles(cfg, comp)).max() < 1
    r = simulate(cfg, comp, stop_time=10.0)
    assert settling_time(r["time"], r["tip_displacement"], r["tip_displacement"][0]) == np.inf


@pytest.mark.parametrize("element, method", [(2, "balanced"), (2, "modal"), (4, "balanced")])
def test_ppf_rule_backs_off_on_the_non_collocated_reference_pair(element, method):
    """force_pair: actuator forces on displacements, sensor on rotations -- PPF's bound does not hold: at the
    rule's first gain (gamma = 0.6) the loop with the full plant is unstable, and the rule halves the gain
    until it is stable (element 2: gamma = 0.075)."""
    cfg = reference_config(element)
    red = _reduced(element, method)
    w = [2 * np.pi * r.reduced_frequency_hz for r in red.retained]
    assert np.abs(closed_loop_poles(cfg, design_ppf(w, cfg, SETTINGS, back_off=False))).max() > 1
    comp = design_ppf(w, cfg, SETTINGS)
    assert comp.gain_fraction < SETTINGS.ppf_gain_fraction
    assert np.abs(closed_loop_poles(cfg, comp)).max() < 1


# --- PID ----------------------------------------------------------------------------------------------

def test_pid_rule_assigns_the_target_damping_to_first_order():
    """At a small fraction of its gains (where the first-order perturbation holds) the PID moves each design
    mode's real part by that fraction of ``−(ζ_d − ζ_i) ω_i``: the exact closed-loop poles of the full plant,
    matched to the modes by frequency, against the rule's target."""
    cfg = reference_config(2)
    modes = _reduced(2, "modal").retained_modes
    gains, eps, Tf = pid_gains(modes, cfg, SETTINGS)
    mm = full_modal_model(cfg)
    w = np.sqrt(mm.w2)
    fraction = 1e-2
    z = closed_loop_poles(cfg, pid_compensator(gains, eps, Tf, SETTINGS, fraction))
    s = np.log(z[np.abs(z) > 0.5].astype(complex)) / SETTINGS.sample_period
    for i in np.asarray(modes) - 1:
        pole = s[np.argmin(np.abs(s - (-mm.c[i] / 2 + 1j * w[i] * np.sqrt(1 - (mm.c[i] / (2 * w[i]))**2))))]
        zeta = mm.c[i] / (2 * w[i])
        moved = pole.real - (-mm.c[i] / 2)
        target = -fraction * max(SETTINGS.target_damping_ratio - zeta, 0.0) * w[i]
        assert moved == pytest.approx(target, rel=0.05), (i + 1, moved, target)


def test_pid_on_the_reference_pair_is_stable_backs_off_and_states_its_fraction():
    comp = _law("pid", 2, "balanced")
    assert comp.gain_fraction in (1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125, 0.015625)
    assert comp.gain_fraction < 1.0  # the first-order gains are too strong for the full plant here
    assert np.abs(closed_loop_poles(reference_config(2), comp)).max() < 1


def test_pid_anti_windup_after_a_second_of_saturation():
    """A resonant tip force of 0.01 N for 1 s drives the PID into saturation (longer than a second in all). With
    the back-calculation the command before saturation stays nearer the limit, saturation ends sooner, and the
    beam comes out of it with less vibration left than the same PID without it (T_t = inf); the command is within
    the limit throughout and, once out of saturation, the vibration decays cycle by cycle (no wind-up overshoot)."""
    from smartbeam.runtime.plant import DiscretePlant

    cfg = reference_config(2)
    modes = _reduced(2, "balanced").retained_modes
    gains, eps, Tf = pid_gains(modes, cfg, SETTINGS)
    fraction = design_pid(modes, cfg, SETTINGS).gain_fraction
    f1 = np.sqrt(full_modal_model(cfg).w2[0]) / (2 * np.pi)
    T, lim = SETTINGS.sample_period, SETTINGS.voltage_limit
    runs = {}
    for name, tt in (("aw", None), ("none", np.inf)):
        comp = pid_compensator(gains, eps, Tf, SETTINGS, fraction, tracking_time=tt)
        plant = DiscretePlant(full_modal_model(cfg))
        y = plant.output().tolist()
        u, v, w = [], [], []
        for k in range(8000):
            t = k * T
            u.append(comp.step(y[0]))
            v.append(float(-(comp.K @ comp.x_hat)[0]))  # the next command before saturation
            w.append(y[1])
            y = plant.step(T, u[-1], 0.01 * np.sin(2 * np.pi * f1 * t) if t < 1.0 else 0.0)
        u, v, w = map(np.array, (u, v, w))
        sat = np.flatnonzero(np.abs(u) >= lim * (1 - 1e-12))
        runs[name] = {"u": u, "v": v, "w": w, "saturated": sat.size, "last": sat.max()}
    aw, none = runs["aw"], runs["none"]
    assert aw["saturated"] * T > 1.0  # it saturates for more than a second
    assert np.abs(aw["u"]).max() <= lim and np.abs(none["u"]).max() <= lim
    assert np.abs(aw["v"]).max() < 0.8 * np.abs(none["v"]).max()
    assert aw["last"] < none["last"] and aw["saturated"] < none["saturated"]
    after = slice(3000, None)
    assert np.abs(aw["w"][after]).max() < 0.85 * np.abs(none["w"][after]).max()
    # out of saturation: every cycle's peak below the one before (peaks of |w| per period of mode 1)
    period = int(round(1 / (f1 * T)))
    peaks = [np.abs(aw["w"][k:k + period]).max() for k in range(aw["last"] + 1, 8000 - period, period)]
    assert len(peaks) > 3 and all(b < a for a, b in zip(peaks, peaks[1:]))


# --- loop margins ---------------------------------------------------------------------------------------------

def test_loop_margins_agree_with_python_control_on_a_textbook_loop():
    """L(s) = 4 / (s (s + 1)(s + 2)) sampled with ZOH at 10 ms: python-control's stability_margins (well
    conditioned here) and ours agree to the grid's resolution."""
    from smartbeam.design.analysis import loop_margins

    L = control.c2d(control.tf([4], [1, 3, 2, 0]), 0.01)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # its fallback to the frd method
        gm_ref, pm_ref, sm_ref, *_ = control.stability_margins(L)
    gm, gm_down, pm, sm = loop_margins(control.ss(L))
    assert gm == pytest.approx(gm_ref, rel=1e-3) and pm == pytest.approx(pm_ref, rel=1e-3)
    assert sm == pytest.approx(sm_ref, rel=1e-3) and gm_down == 0.0


def _beam_loop(law, element, method):
    cfg = reference_config(element)
    comp = _law(law, element, method)
    m = state_space_matrices(cfg)
    T = comp.sample_period
    Phi, Gam = zoh(m.A, m.B[:, :1], T)
    Ac = comp.Phi - comp.Gamma @ comp.K - comp.L @ comp.C
    return -control.ss(Ac, comp.L, -comp.K, 0, T) * control.ss(Phi, Gam, m.C[:1, :], 0, T)


@pytest.mark.parametrize("law, element, method", [("pole_placement", 2, "balanced"), ("lqg", 4, "modal"),
                                                  ("ppf", 4, "modal")])
def test_gain_margin_is_where_the_beam_loop_loses_stability(law, element, method):
    """The lightly damped full-plant loops: scaled by 0.99 of the reported gain margin the closed loop is stable,
    by 1.01 it is not -- an independent check of the margin on the refined grid."""
    from smartbeam.design.analysis import loop_margins

    L = _beam_loop(law, element, method)
    gm, _, pm, sm = loop_margins(L)
    assert 1 < gm < np.inf and 0 < pm <= 180 and 0 < sm <= 1

    def radius(k):
        return np.abs(control.feedback(k * L, 1).poles()).max()

    assert radius(0.99 * gm) < 1 < radius(1.01 * gm)


# --- through the FMUs ---------------------------------------------------------------------------------------

@pytest.mark.integration
@pytest.mark.parametrize("law", ["lqg", "pole_placement", "pid"])
def test_fmu_closed_loop_equals_the_monolithic_simulation(fmus, law):
    """control_law chosen on the controller FMU at run time: the co-simulation equals the monolithic discrete
    closed loop with the same design to round-off (bound 1e-9 of range)."""
    from smartbeam.cosim.master import CoSimulation

    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        r = cs.run(10.0, 1e-3, controller_parameters={"control_law": law})
    ref = simulate(reference_config(2), _law(law, 2, "balanced"), stop_time=10.0)
    for sig in ("tip_displacement", "sensor_voltage", "actuator_voltage"):
        assert np.max(np.abs(r[sig] - ref[sig])) <= 1e-9 * np.ptp(ref[sig]), sig


@pytest.mark.integration
def test_simulate_runs_lqg_through_the_fmus(fmus, tmp_path, capsys):
    """`smartbeam simulate --param control_law=lqg`: the FMUs of --fmu-dir, the law set on the controller FMU."""
    from pathlib import Path

    from smartbeam.cli import main

    out = tmp_path / "out"
    assert main(["simulate", "--param", "control_law=lqg", "--fmu-dir", str(Path(fmus["SmartBeam"]).parent),
                 "--out", str(out)]) == 0
    # named by the parameters set: the default run's closed_loop_element2.csv is not overwritten
    assert [p.name for p in out.glob("*.csv")] == ["closed_loop_element2__control_law=lqg.csv"]
    from smartbeam.cosim.master import read_results_csv

    r = read_results_csv(out / "closed_loop_element2__control_law=lqg.csv")
    ref = simulate(reference_config(2), _law("lqg", 2, "balanced"), stop_time=10.0)
    np.testing.assert_allclose(r["tip_displacement"], ref["tip_displacement"], rtol=0,
                               atol=1e-9 * np.ptp(ref["tip_displacement"]))
    text = capsys.readouterr().out
    assert "2 % settling time" in text
    assert "lqg on the balanced model" in text and "control_law=lqg" in text  # the table says what ran
