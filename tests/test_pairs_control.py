"""Two sensor/actuator pairs: the MIMO reduction, the laws and the monolithic closed loop.

References: Glover's bounds for balanced truncation, ``σ_{r+1} ≤ ‖G − G_r‖∞ ≤ 2 Σ_{i>r} σ_i`` (Glover 1984),
with ``G`` evaluated from the modal form and ``G_r`` from the reduced matrices; python-control's Hankel singular
values (SLICOT) of the same realisation; the physical state space sampled by scipy's ``expm`` (an independent
path to the modal closed-form ZOH the runtime steps); open loop from the same simulation for the settling ratio.
"""
from __future__ import annotations

import warnings
import numpy as np
import pytest

from smartbeam.design.analysis import settling_time
from smartbeam.design.compensator import DirectFeedback, closed_loop_poles, simulate
from smartbeam.design.laws import design_law
from smartbeam.design.reduction import DroppedModeWarning, balanced_truncation, hankel_singular_values
from smartbeam.design.statespace import full_modal_model, state_space_matrices, zoh
from smartbeam.runtime.config import ControllerSettings
from smartbeam.runtime.laws import ObserverCompensator
from smartbeam.runtime.model import initial_state, modal_model
from smartbeam.runtime.plant import DiscretePlant

from test_mounted import _two_pairs

TWO = _two_pairs()  # 16 elements, 7.5 cm patches at the clamp and at 0.225..0.3 m


def _modal_response(cfg, w):
    """``G(jω)`` actuators → sensors, shape (len(w), m, m), summed mode by mode."""
    mm = full_modal_model(cfg)
    n, m = mm.w2.size, mm.n_channels
    Cs, B = mm.C[:m, n:], mm.b[:, :m]  # (m, n), (n, m)
    jw = 1j * np.asarray(w)[:, None]
    h = jw / (mm.w2[None, :] + mm.c[None, :] * jw + jw**2)  # (len, n)
    return np.einsum("in,fn,nj->fij", Cs, h, B)


def _reduced_response(red, w):
    eye = np.eye(red.order)
    return np.array([red.C @ np.linalg.solve(1j * wi * eye - red.A, red.B) for wi in w])


def _grid(cfg):
    mm = full_modal_model(cfg)
    w = np.sqrt(mm.w2)
    half = np.maximum(mm.c / 2, 1e-9)  # each resonance's half-bandwidth
    k = np.concatenate([[0.0], np.geomspace(1e-2, 1e2, 41)])
    pts = [np.geomspace(1.0, 3 * w.max(), 4000)] + [wi + s * hi * k for wi, hi in zip(w, half) for s in (1, -1)]
    return np.unique(np.clip(np.concatenate(pts), 1e-3, None))


@pytest.mark.parametrize("order", [4, 6, 10])
def test_mimo_balanced_truncation_meets_glovers_bounds(order):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DroppedModeWarning)
        red = balanced_truncation(TWO, order)
    assert red.B.shape == (order, 2) and red.C.shape == (2, order)
    sv = hankel_singular_values(TWO)
    w = _grid(TWO)
    E = _modal_response(TWO, w) - _reduced_response(red, w)
    err = np.linalg.svd(E, compute_uv=False)[:, 0].max()
    assert sv[order] * (1 - 1e-3) <= err <= 2 * sv[order:].sum() * (1 + 1e-9)


def test_mimo_hankel_singular_values_match_python_control():
    import control

    cfg = _two_pairs(n_elements=8)
    mm = modal_model(cfg)
    n = mm.w2.size
    A = np.block([[np.zeros((n, n)), np.diag(np.sqrt(mm.w2))], [-np.diag(np.sqrt(mm.w2)), -np.diag(mm.c)]])
    B = np.vstack([np.zeros((n, 2)), mm.b[:, :2]])
    C = np.hstack([np.zeros((2, n)), mm.C[:2, n:]])
    ref = np.sort(np.asarray(control.hankel_singular_values(control.ss(A, B, C, 0))).real)[::-1]
    ours = hankel_singular_values(cfg)
    k = 8  # the rest sit near round-off in either
    np.testing.assert_allclose(ours[:k], ref[:k], rtol=1e-6)


def test_the_two_pair_plant_steps_as_the_physical_state_space_sampled_by_expm():
    """Both paths of the runtime plant (dense up to 64 states, mode by mode above) against ``expm``."""
    rng = np.random.default_rng(23)
    # (expm of the physical model loses digits as the mesh grows: 40 elements span 1e5 rad/s)
    for cfg, rtol in ((TWO, 1e-8), (_two_pairs(n_elements=40), 1e-6)):
        ss = state_space_matrices(cfg)
        m = ss.n_channels
        h = 1e-3
        Phi, Gam = zoh(ss.A, ss.B, h)
        plant = DiscretePlant(modal_model(cfg), initial_state(cfg))
        assert plant._dense == (ss.n_states <= DiscretePlant.DENSE_MAX)
        x = initial_state(cfg)
        for _ in range(50):
            u = np.concatenate([rng.normal(size=m) * 50, rng.normal(size=2) * [0.1, 2.0]])
            y = plant.step(h, u[:m], u[m], u[m + 1])
            x = Phi @ x + Gam @ u
            ref = ss.C[:m + 2] @ x
            np.testing.assert_allclose(y, ref, rtol=rtol, atol=rtol * np.abs(ref).max())


@pytest.fixture(scope="module")
def open_loop_settling():
    r = simulate(TWO, None, stop_time=150.0, step_size=ControllerSettings().sample_period)
    return settling_time(r["time"], r["tip_displacement"], r["tip_displacement"][0])


def test_pid_rule_with_two_pairs_assigns_the_target_together():
    """The pairs' first-order shifts add: at a hundredth of the joint gains the exact poles of the full plant move
    by a hundredth of the target, not by twice it."""
    from smartbeam.design.laws import pid_compensator, pid_gains

    s = ControllerSettings()
    mm = full_modal_model(TWO)
    w = np.sqrt(mm.w2)
    modes = (1, 2, 3)
    gains, eps, Tf = pid_gains(modes, TWO, s)
    assert gains.shape == (2, 3) and np.abs(gains).min() > 0  # both pairs take part
    z = closed_loop_poles(TWO, pid_compensator(gains, eps, Tf, s, 1e-2))
    sp = np.log(z[np.abs(z) > 0.5].astype(complex)) / s.sample_period
    for i in np.asarray(modes) - 1:
        pole = sp[np.argmin(np.abs(sp - (-mm.c[i] / 2 + 1j * w[i])))]
        target = -1e-2 * max(s.target_damping_ratio - mm.c[i] / (2 * w[i]), 0.0) * w[i]
        assert pole.real + mm.c[i] / 2 == pytest.approx(target, rel=0.05), i + 1


@pytest.mark.parametrize("law", ["pole_placement", "lqg", "ppf", "pid"])
def test_each_law_with_two_pairs_is_stable_and_settles_ten_times_faster(law, open_loop_settling):
    s = ControllerSettings()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DroppedModeWarning)
        comp = design_law(law, TWO, s)
    assert comp.n_channels == 2
    assert np.abs(closed_loop_poles(TWO, comp)).max() < 1.0
    r = simulate(TWO, comp, stop_time=20.0, step_size=s.sample_period)
    ts = settling_time(r["time"], r["tip_displacement"], r["tip_displacement"][0])
    assert 10 * ts <= open_loop_settling, (ts, open_loop_settling)
    for k in (1, 2):
        u = r[f"actuator_voltage[{k}]"]
        assert 0.01 * s.voltage_limit < np.abs(u).max() <= s.voltage_limit  # both pairs act, within the limit


def test_decentralised_direct_feedback_poles_from_the_physical_state_space():
    """The loop ``u_k[j+1] = −g_k V_s,k[j]`` per pair, formed here from scipy's ZOH of the physical model."""
    T = 1e-3
    g = np.array([8e7, 2e7])
    ss = state_space_matrices(TWO)
    Phi, Gam = zoh(ss.A, ss.B[:, :2], T)
    Cs = ss.C[:2]
    loop = np.block([[Phi, Gam], [-g[:, None] * Cs, np.zeros((2, 2))]])
    ref = np.sort(np.abs(np.linalg.eigvals(loop)))
    ours = np.abs(closed_loop_poles(TWO, DirectFeedback(g, T, 100.0)))
    np.testing.assert_allclose(np.sort(ours), ref, rtol=1e-9, atol=1e-12)
    assert ours.max() < 1.0
    # a gain beyond the tip pair's own stable range makes the joint loop unstable
    assert np.abs(closed_loop_poles(TWO, DirectFeedback([8e7, 3e8], T, 100.0))).max() > 1.0
    r = simulate(TWO, DirectFeedback(g, T, 100.0), stop_time=2.0, step_size=T)
    assert max(np.abs(r["actuator_voltage[1]"]).max(), np.abs(r["actuator_voltage[2]"]).max()) <= 100.0


def test_a_long_held_step_of_the_mimo_compensator_equals_sample_by_sample():
    """The closed-form jump of a held step (one saturation sign per channel) against stepping sample by sample:
    ending unsaturated, with one channel saturated and the other not, and with both saturated; the jump must
    have been taken (fewer samples stepped one by one than the step has)."""
    s = ControllerSettings()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DroppedModeWarning)
        comp = design_law("pole_placement", TWO, s)
    design = comp.to_design()
    lim = s.voltage_limit
    for y, pattern in (([0.0, 0.0], (0, 0)), ([-2e-5, -1e-5], (0, -1)), ([2e-3, 1e-3], (1, 1))):
        a, b = ObserverCompensator.from_design(design), ObserverCompensator.from_design(design)
        a.set_state(np.full(comp.Phi.shape[0], 1e-6))
        b.set_state(np.full(comp.Phi.shape[0], 1e-6))
        m = 5 * ObserverCompensator.SEQUENTIAL_MAX
        stepped = []
        step = a.step
        a.step = lambda yy, stepped=stepped, step=step: stepped.append(1) or step(yy)  # (run() calls self.step)
        ua = a.run(np.array(y), m)
        ub = None
        for _ in range(m):
            ub = b.step(np.array(y))
        assert len(stepped) < m // 2, (y, len(stepped))
        np.testing.assert_allclose(ua, ub, rtol=1e-9, atol=1e-9 * lim)
        np.testing.assert_allclose(a.x_hat, b.x_hat, rtol=1e-7, atol=1e-9 * np.abs(b.x_hat).max())
        np.testing.assert_allclose(a.u, b.u, rtol=1e-9, atol=1e-9 * lim)
        got = tuple(int(np.sign(u)) if abs(u) >= lim else 0 for u in b.u)
        assert got == pattern, (y, b.u)


def test_one_pair_keeps_the_scalar_hot_path():
    """The single pair's commands stay floats and its fused matrix today's shape (that its numbers are unchanged
    is what ``smartbeam regress`` and tests/test_regress.py check against the stored references)."""
    from smartbeam.runtime.config import reference_config

    cfg = reference_config(2)
    s = ControllerSettings()
    comp = design_law("pole_placement", cfg, s)
    r = comp.Phi.shape[0]
    assert comp.n_channels == 1 and comp.W.shape == (r + 2, r + 2) and isinstance(comp.u, float)
    assert isinstance(comp.step(1e-3), float)
    d = DirectFeedback(1e7, s.sample_period, s.voltage_limit)
    assert d.n_channels == 1 and isinstance(d.step(1e-6), float)
    from smartbeam.design.laws import ppf_gain_bound, ppf_gain_bounds

    assert ppf_gain_bounds(cfg)[0] == ppf_gain_bound(cfg)
    with pytest.raises(ValueError, match="the beam has 2 sensor/actuator pairs: use ppf_gain_bounds"):
        ppf_gain_bound(TWO)


# --- several pairs in sweeps and flat parameters ---------------------------------------------------------

def test_per_pair_flat_parameters_round_trip_and_name_the_pair():
    from smartbeam.runtime.config import SmartBeamConfig, reference_config

    flat = TWO.to_parameters()
    assert flat["piezo_start[2]"] == 0.225 and "piezo_start" not in flat
    assert SmartBeamConfig.from_parameters(flat, reference_config(2)) == TWO
    with pytest.raises(ValueError, match=r"piezo_start\[2\] = 0.03 m does not fall on an element node"):
        SmartBeamConfig.from_parameters({**flat, "piezo_start[2]": 0.03}, reference_config(2))
    with pytest.raises(ValueError, match=r"parameter signal_gain\[2\] = inf is invalid"):
        from smartbeam.runtime.config import validate_parameter
        validate_parameter("signal_gain[2]", float("inf"))
    base = reference_config(2, n_elements=16)
    refused = {
        (("piezo_start[1]", 0.0), ("piezo_start[3]", 0.15)): r"pair 3 are given without pair 2: number the pairs",
        (("piezo_start", 0.0), ("piezo_start[2]", 0.15)): r"parameters piezo_start and piezo_start\[2\] are both given",
        (("piezo_length[2]", 0.075),): r"piezo_start\[2\] is missing: pair 2 is new",
        (("piezo_start[2]", 0.225), ("piezo_length[2]", 0.15)):
            r"piezo_start\[2\] \+ piezo_length\[2\] = 0.375 m leaves the beam",
        (("piezo_start[2]", 0.0375),): r"pair 2 \(0.0375\.\.0.1125 m\) and pair 1 \(0.075\.\.0.15 m\) overlap",
        (("piezo_start[01]", 0.0),): r"unknown beam parameter 'piezo_start\[01\]'.*numbered by pair",
        (("beam_length[2]", 0.3),): r"unknown beam parameter 'beam_length\[2\]'",
        (("piezo_start[1001]", 0.0),): r"unknown beam parameter 'piezo_start\[1001\]'",
    }
    for given, message in refused.items():
        with pytest.raises(ValueError, match=message):
            SmartBeamConfig.from_parameters(dict(given), base)
    from smartbeam.runtime.interface import split_parameters

    with pytest.raises(ValueError, match=r"unknown parameter 'piezo_start\[²\]'"):
        split_parameters({"piezo_start[²]": 0.0})
    assert split_parameters({"piezo_start[2]": 0.0})[0] == {"piezo_start[2]": 0.0}


def test_a_sweep_grid_over_two_pairs_runs_monolithic_and_names_overlaps(tmp_path):
    from smartbeam.runtime.config import SmartBeamConfig, reference_config
    from smartbeam.studies.sweep import expand, load_grid, run_case_monolithic
    from smartbeam.studies.sweep.cases import build_configuration

    g = tmp_path / "grid.toml"
    g.write_text('stop_time = 1.0\n[beam]\nn_elements = [16]\n"piezo_start[1]" = [0.0]\n"piezo_length[1]" = [0.075]\n'
                 '"piezo_start[2]" = [0.0375, 0.225]\n"piezo_length[2]" = [0.075]\n[controller]\n'
                 'control_law = ["lqg"]\n')
    grid = load_grid(g)
    cases = expand(grid)
    assert len(cases) == 2
    # the overlapping combination is an invalid case (a row saying why, as in the sweep), the other runs
    from smartbeam.studies.sweep.cases import Configurations

    conf = Configurations("code")
    assert conf(cases[0].params) is None and conf(cases[1].params) is not None
    overlap = r"pair 1 \(0\.\.0\.075 m\) and pair 2 \(0\.0375\.\.0\.1125 m\) overlap"
    with pytest.raises(ValueError, match=overlap):
        SmartBeamConfig.from_parameters({k: v for k, v in cases[0].params.items() if k != "control_law"},
                                        reference_config(2))
    rows = [None, run_case_monolithic(cases[1].params, grid.stop_time, grid.step_size)]
    assert rows[1]["status"] == "ok"
    # the row is the library's monolithic loop of that design
    s = ControllerSettings()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DroppedModeWarning)
        ref = simulate(TWO, design_law("lqg", TWO, s), stop_time=1.0, step_size=s.sample_period)
    from smartbeam.design.analysis import integrated_squared

    assert rows[1]["integral_w2"] == pytest.approx(integrated_squared(ref["time"], ref["tip_displacement"]),
                                                   rel=1e-12)
    assert rows[1]["peak_voltage"] == max(np.abs(ref["actuator_voltage[1]"]).max(),
                                          np.abs(ref["actuator_voltage[2]"]).max())
    # the FMU engine (the standalone FMUs of two pairs) gives the same row, to the FMUs' round-off
    from smartbeam.studies.sweep.cases import run_case_fmu

    built = build_configuration(cases[1].params)
    row = run_case_fmu(cases[1].params, built, grid.stop_time, grid.step_size)
    assert row["status"] == "ok"
    for key in ("integral_w2", "peak_voltage", "actuator_energy"):
        assert row[key] == pytest.approx(rows[1][key], rel=1e-9), key
    g.write_text('[beam]\n"piezo_start[2]" = [-1.0]\n')
    with pytest.raises(ValueError, match=r"beam.piezo_start\[2\] = -1.0 is invalid: must be >= 0"):
        load_grid(g)


def test_mimo_pole_placement_places_the_poles_with_small_gains():
    """With two inputs the poles leave freedom: Varga's Schur method (control.place_varga) places them exactly, with
    gains far smaller than Tits-Yang's (control.place), and both design models are stable with the full plant (the
    modal one was not with Tits-Yang's gains: spillover into mode 4)."""
    import control

    from smartbeam.design.compensator import design_compensator, design_poles
    from smartbeam.design.reduction import reduce_model

    s = ControllerSettings()
    T = s.sample_period
    for method in ("balanced", "modal"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DroppedModeWarning)
            red = reduce_model(TWO, 6, method)
        comp = design_compensator(red.A, red.B, red.C, s)
        z_reg, z_obs = (np.exp(p * T) for p in design_poles(red.A, s))
        for placed, target in ((comp.Phi - comp.Gamma @ comp.K, z_reg), ((comp.Phi - comp.L @ comp.C), z_obs)):
            lam = np.linalg.eigvals(placed)
            assert max(np.abs(lam - t).min() for t in target) < 1e-9
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # (its "convergence was not reached")
            K_yt = np.asarray(control.place(comp.Phi, comp.Gamma, z_reg))
        assert np.linalg.norm(comp.K) < np.linalg.norm(K_yt)
        assert np.abs(closed_loop_poles(TWO, comp)).max() < 1.0
