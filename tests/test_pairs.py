"""Several sensor/actuator pairs: configuration, finite elements and the state space, against physics.

References: the Hermite beam element's nodal exactness for piecewise-constant sections (the static tip compliance
of a stepped cantilever is ``∫₀ᴸ (L − x)² / EI(x) dx``, integrated here span by span, exactly); the masses of the
sections by hand; the identity that two adjacent patches with the same data are the one patch of their joint
span (the element properties are the same, and the pairs' sensor and actuator vectors telescope); Maxwell–Betti
reciprocity of a symmetric structure (``M``, ``C``, ``K`` symmetric) for the collocated ``moment_pair`` pairs.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from smartbeam.design.statespace import state_space_matrices
from smartbeam.runtime.config import PiezoPatch, SmartBeamConfig, reference_config
from smartbeam.runtime.fem import assemble, natural_frequencies, static_deflection
from smartbeam.runtime.model import input_names, modal_model, output_names, sensor_actuator_matrices

from test_mounted import _mass_and_moment, _sections, _two_pairs, _unit_load_tip


def test_a_tuple_of_one_patch_is_the_single_patch_beam():
    cfg = reference_config(2)
    one = replace(cfg, patch=(cfg.patch,))
    assert one == cfg and hash(one) == hash(cfg) and one.patch is cfg.patch
    assert one.n_pairs == 1 and one.patches == (cfg.patch,) and one.pair_nodes == (cfg.patch_nodes,)
    assert replace(cfg, patch=()).patch is None and replace(cfg, patch=()).n_pairs == 0
    mm = modal_model(one)
    assert mm.b.shape == (8, 3) and mm.C.shape == (3, 16) and mm.n_channels == 1
    assert input_names(1) == ("actuator_voltage", "tip_force", "base_acceleration")
    assert output_names(2) == ("sensor_voltage[1]", "sensor_voltage[2]", "tip_displacement", "tip_velocity")


def test_overlapping_and_misplaced_patches_are_refused_by_name():
    cfg = reference_config(2, n_elements=8)
    p = cfg.patch
    with pytest.raises(ValueError, match=r"patch\[1\] \(0\.075\.\.0\.15 m\) and patch\[2\] \(0\.1125\.\.0\.15 m\) "
                                         r"overlap"):
        replace(cfg, patch=(p, replace(p, start=0.1125, length=0.0375)))
    with pytest.raises(ValueError, match=r"patch\[2\]: PiezoPatch.start = 0.2 m does not fall on an element node"):
        replace(cfg, patch=(p, replace(p, start=0.2, length=0.0375)))
    with pytest.raises(ValueError, match=r"patch\[2\] = 3 is invalid: must be a PiezoPatch"):
        replace(cfg, patch=(p, 3))
    with pytest.raises(ValueError, match="has 2 sensor/actuator pairs: patch_nodes is of a single pair"):
        _ = _two_pairs().patch_nodes
    with pytest.raises(ValueError, match=r"parameter d31 = 1e-10 is invalid for a beam of 2 sensor/actuator pairs"):
        SmartBeamConfig.from_parameters({"d31": 1e-10}, _two_pairs())
    # patches that touch at a node do not overlap, in either order
    touching = replace(cfg, patch=(replace(p, start=0.15, length=0.0375), p))
    assert touching.pair_nodes == ((4, 5), (2, 4))


@pytest.mark.parametrize("actuator_model", ["force_pair", "moment_pair"])
def test_two_adjacent_patches_are_the_one_patch_of_their_span(actuator_model):
    base = reference_config(2, n_elements=16, actuator_model=actuator_model)
    p = base.patch
    one = replace(base, patch=replace(p, start=0.075, length=0.15))
    two = replace(base, patch=(replace(p, start=0.075, length=0.075), replace(p, start=0.15, length=0.075)))
    m1, m2 = assemble(one), assemble(two)
    np.testing.assert_array_equal(m2.K, m1.K)
    np.testing.assert_array_equal(m2.M, m1.M)
    np.testing.assert_array_equal(natural_frequencies(m2), natural_frequencies(m1))
    # the sensors measure theta'_j - theta'_i of their spans and the actuators load their ends with equal and
    # opposite loads: summed over the two pairs, the shared node cancels
    P1, H1 = sensor_actuator_matrices(m1)
    P2, H2 = sensor_actuator_matrices(m2)
    assert P2.shape == H2.shape == (32, 2)
    np.testing.assert_allclose(P2.sum(axis=1), P1[:, 0], rtol=0, atol=1e-15 * np.abs(P1).max())
    np.testing.assert_allclose(H2.sum(axis=1), H1[:, 0], rtol=0, atol=1e-15 * np.abs(H1).max())
    # so driving both pairs with one voltage is the one patch, and so are the clamp's reactions
    mm1, mm2 = modal_model(one), modal_model(two)
    np.testing.assert_allclose(mm2.inertia.actuator_moments.sum(), mm1.inertia.actuator_moment, rtol=1e-14)
    np.testing.assert_allclose(mm2.D_clamp[:, :2].sum(axis=1), mm1.D_clamp[:, 0], rtol=1e-9,
                               atol=1e-12 * np.abs(mm1.D_clamp[:, 0]).max())


@pytest.mark.parametrize("cfg", [_two_pairs(), _two_pairs("moment_pair", 8),
                                 replace(_two_pairs(), patch=(PiezoPatch(start=0.0, length=0.075, thickness=0.5e-3),
                                                              PiezoPatch(start=0.15, length=0.15, density=5000.0)))],
                         ids=["clamp+tip", "clamp+tip-8", "own-data"])
def test_two_pairs_stiffness_and_mass_against_the_stepped_cantilever(cfg):
    spans = _sections(cfg)
    assert len(spans) == 3  # patch, beam, patch: the sections come from the configuration
    L = cfg.beam.length
    g, w = np.polynomial.legendre.leggauss(3)  # (L - x)^2 / EI is quadratic on each span: exact
    compliance = sum(wi * (xb - xa) / 2 * (L - ((xa + xb) / 2 + (xb - xa) / 2 * gi)) ** 2 / EI
                     for xa, xb, EI, _ in spans for gi, wi in zip(g, w))
    model = assemble(cfg)
    np.testing.assert_allclose(static_deflection(model, 1.0)[model.tip_dof], compliance, rtol=1e-10)
    mm = modal_model(cfg)
    mass, first = _mass_and_moment(cfg)
    np.testing.assert_allclose([mm.inertia.mass, mm.inertia.first_moment], [mass, first], rtol=1e-13)
    # and the inertial load of a clamp acceleration, which weighs mass against stiffness span by span
    static = np.concatenate([mm.b[:, -1] * 9.81 / mm.w2, np.zeros(mm.w2.size)])
    np.testing.assert_allclose(mm.C[-2] @ static, _unit_load_tip(cfg, 9.81), rtol=1e-9)


def _transfer(ss, s: complex) -> np.ndarray:
    """The actuators → sensors transfer matrix ``C (sI − A)⁻¹ B`` at ``s``."""
    m = ss.n_channels
    X = np.linalg.solve(s * np.eye(ss.n_states) - ss.A, ss.B[:, :m])
    return ss.C[:m] @ X


def test_collocated_pairs_are_reciprocal():
    """``moment_pair``: pair k loads its span's end rotations with ``∓a_k`` per volt and senses ``s_k (θ̇_j −
    θ̇_i)``, so ``h_k = (a_k/s_k) p_k`` and, ``M, C, K`` being symmetric, ``G_jk (s_k/a_k) = G_kj (s_j/a_j)``.
    The patches carry different piezo data so that the constants matter."""
    cfg = replace(_two_pairs("moment_pair"), patch=(
        PiezoPatch(start=0.0, length=0.075, thickness=0.5e-3, signal_gain=40.0),
        PiezoPatch(start=0.225, length=0.075, d31=-3e-10, youngs_modulus=60e9)))
    ss = state_space_matrices(cfg)
    model = assemble(cfg)
    P, H = sensor_actuator_matrices(model)
    ratio = np.array([H[:, k] @ P[:, k] / (P[:, k] @ P[:, k]) for k in range(2)])  # a_k / s_k
    np.testing.assert_allclose(H, P * ratio, rtol=1e-14, atol=1e-14 * np.abs(H).max())
    assert abs(ratio[0] / ratio[1] - 1) > 0.1
    for s in (2j * np.pi * 3.0, 2j * np.pi * 40.0, 5.0 + 2j * np.pi * 150.0):
        G = _transfer(ss, s)
        assert abs(G[1, 0]) > 1e-3 * abs(G[0, 0])  # the pairs see each other
        # (to the solve's round-off: the first-order A of 64 states spans 1e9 in scale)
        np.testing.assert_allclose(G[1, 0] / ratio[0], G[0, 1] / ratio[1], rtol=1e-7)
    # the force_pair model is not collocated (forces on displacements, rotation-rate sensors): no such identity
    G = _transfer(state_space_matrices(replace(cfg, actuator_model="force_pair")), 2j * np.pi * 3.0)
    assert abs(G[1, 0] / ratio[0] / (G[0, 1] / ratio[1]) - 1) > 1e-3


def test_state_space_names_and_layout_of_two_pairs():
    ss = state_space_matrices(_two_pairs())
    assert ss.input_names == ("actuator_voltage[1]", "actuator_voltage[2]", "tip_force", "base_acceleration")
    assert ss.output_names == ("sensor_voltage[1]", "sensor_voltage[2]", "tip_displacement", "tip_velocity",
                               "clamp_force", "clamp_moment")
    assert ss.B.shape == (64, 4) and ss.C.shape == (6, 64) and ss.D.shape == (6, 4)
    # the tip force's static compliance is the tip row's DC gain, whatever the number of pairs
    dc = -ss.C[2] @ np.linalg.solve(ss.A, ss.B[:, 2])
    np.testing.assert_allclose(dc, static_deflection(assemble(_two_pairs()), 1.0)[-2], rtol=1e-8)


def test_patch_tables_in_a_config_file(tmp_path):
    from smartbeam.studies.configfile import load_config_file

    f = tmp_path / "two.toml"
    f.write_text("[beam]\nn_elements = 16\npiezo_thickness = 0.0004\n"
                 "[[beam.patch]]\nstart = 0.0\nlength = 0.075\n"
                 "[[beam.patch]]\nstart = 0.225\nlength = 0.075\nsignal_gain = 50.0\n")
    cfg, _ = load_config_file(f)
    assert cfg.mesh.n_elements == 16 and cfg.pair_nodes == ((0, 4), (12, 16))
    assert [p.thickness for p in cfg.patches] == [0.0004, 0.0004]  # the flat piezo data is every patch's default
    assert [p.signal_gain for p in cfg.patches] == [PiezoPatch().signal_gain, 50.0]
    bad = {
        "start = 0.0\nlength = 0.075\nwidth = 1.0\n": r"unknown field 'width' in \[\[beam.patch\]\] 1",
        "start = 0.0\n": r"\[\[beam.patch\]\] 1 has no length",
        "start = 0.0\nlength = 0.075\n[[beam.patch]]\nstart = 0.0375\nlength = 0.075\n":
            r"\[\[beam.patch\]\] 1 \(0\.\.0\.075 m\) and \[\[beam.patch\]\] 2 \(0\.0375\.\.0\.1125 m\) overlap",
        "start = 0.0\nlength = -0.075\n": r"\[\[beam.patch\]\] 1: length = -0.075 is invalid: must be > 0",
        "start = 0.01\nlength = 0.075\n": r"\[\[beam.patch\]\] 1: start = 0.01 m does not fall on an element node",
        "start = 0.25\nlength = 0.075\n": r"\[\[beam.patch\]\] 1: start \+ length = 0.325 m leaves the beam",
    }
    for body, message in bad.items():
        f.write_text("[beam]\nn_elements = 16\n[[beam.patch]]\n" + body)
        with pytest.raises(ValueError, match=message):
            load_config_file(f)
    f.write_text("[beam]\npiezo_thickness = -1.0\n[[beam.patch]]\nstart = 0.0\nlength = 0.075\n")
    with pytest.raises(ValueError, match=r"two.toml': piezo_thickness = -1.0 is invalid: must be > 0"):
        load_config_file(f)
    f.write_text("[beam]\npiezo_start = 0.0\n[[beam.patch]]\nstart = 0.0\nlength = 0.075\n")
    with pytest.raises(ValueError, match="piezo_start = 0.0 is not allowed with"):
        load_config_file(f)
    j = tmp_path / "two.json"
    j.write_text('{"beam": {"n_elements": 8, "patch": [{"start": 0.0, "length": 0.0375}, '
                 '{"start": 0.2625, "length": 0.0375}]}}')
    assert load_config_file(j)[0].pair_nodes == ((0, 1), (7, 8))


def test_bare_beam_keeps_its_zero_channel():
    mm = modal_model(SmartBeamConfig(patch=None))
    assert mm.n_channels == 1 and not mm.b[:, 0].any() and not mm.C[0].any()


def test_the_mounted_beams_models_refuse_several_pairs():
    from smartbeam.design.mounted import coupled_model, transmissibility

    with pytest.raises(ValueError, match="the mounted beam's models .* are of one pair so far"):
        coupled_model(_two_pairs(), 0.5, 1e4, 1.0)
    with pytest.raises(ValueError, match="are of one pair so far"):
        transmissibility(_two_pairs(), [1.0, 2.0], 1e-3)
