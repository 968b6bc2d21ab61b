"""Unit tier: the FMU slave classes driven directly (no FMU build, no FMI binary)."""
import math

import numpy as np
import pytest
from pythonfmu.enums import Fmi2Status

from smartbeam.compensator import design_compensator
from smartbeam.config import ControllerSettings, reference_config
from smartbeam.reduction import balanced_truncation
from smartbeam.statespace import DiscretePlant, initial_state, state_space_matrices
from smartbeam_avc_slave import AvcController
from smartbeam_beam_slave import SmartBeam


def vr(slave, name):
    return next(v.value_reference for v in slave.vars.values() if v.name == name)


def beam(**params):
    s = SmartBeam(instance_name="beam", resources=".")
    for name, value in params.items():
        var = s.vars[vr(s, name)]
        var.setter(value)
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    return s


def outputs(s):
    return s.get_real([vr(s, n) for n in ("sensor_voltage", "tip_displacement", "tip_velocity")])


def test_beam_slave_steps_exactly_with_variable_step_sizes():
    s = beam()
    m = state_space_matrices(reference_config(2))
    ref = DiscretePlant(m, initial_state(m.model))
    rng = np.random.default_rng(1)
    t = 0.0
    for h in [1e-3, 2.5e-4, 4e-3, 1e-3, 7.3e-4, 1e-2]:
        u, f = rng.uniform(-100, 100), rng.uniform(-0.05, 0.05)
        s.set_real([vr(s, "actuator_voltage"), vr(s, "tip_force")], [u, f])
        assert s.do_step(t, h)
        t += h
        y = ref.step(h, u, f)
        np.testing.assert_allclose(outputs(s), y, rtol=1e-12, atol=0)


def test_beam_slave_bad_parameter_is_refused_and_named():
    s = SmartBeam(instance_name="beam", resources=".")
    with pytest.raises(ValueError, match=r"beam_length = -0.3 is invalid: must be a finite number > 0"):
        s.set_real([vr(s, "beam_length")], [-0.3])
    assert s.get_real([vr(s, "beam_length")]) == [0.3]  # the previous value is kept
    with pytest.raises(ValueError, match="n_elements = 0 is invalid"):
        s.set_integer([vr(s, "n_elements")], [0])
    with pytest.raises(ValueError, match="actuator_model = 'bimorph' is invalid"):
        s.set_string([vr(s, "actuator_model")], ["bimorph"])


def test_beam_slave_misaligned_patch_fails_initialization_with_exact_message():
    s = SmartBeam(instance_name="beam", resources=".")
    s.set_real([vr(s, "piezo_start")], [0.08])
    s.setup_experiment(0.0)
    with pytest.raises(ValueError, match=r"PiezoPatch.start = 0.08 m does not fall on an element node"):
        s.exit_initialization_mode()


def test_beam_slave_bad_input_and_bad_steps_are_discarded_and_state_kept():
    s = beam()
    assert s.do_step(0.0, 1e-3)
    before = outputs(s)
    s.set_real([vr(s, "actuator_voltage")], [math.nan])
    assert s.log_queue[-1].status == Fmi2Status.error and "actuator_voltage = nan" in s.log_queue[-1].msg
    assert not s.do_step(1e-3, 1e-3)
    assert outputs(s) == before
    s.set_real([vr(s, "actuator_voltage")], [1.0])  # a valid value clears the rejection
    for t, h, text in [(1e-3, 0.0, "communicationStepSize = 0.0"), (1e-3, -1e-3, "communicationStepSize = -0.001"),
                       (5e-3, 1e-3, "currentCommunicationPoint = 0.005")]:
        assert not s.do_step(t, h)
        assert text in s.log_queue[-1].msg
        assert outputs(s) == before
    assert s.do_step(1e-3, 1e-3)


def controller(resources, **params):
    c = AvcController(instance_name="ctrl", resources=str(resources))
    for name, value in params.items():
        c.vars[vr(c, name)].setter(value)
    c.setup_experiment(0.0)
    c.exit_initialization_mode()
    return c


def test_controller_slave_matches_library_compensator(controller_resources):
    c = controller(controller_resources)
    red = balanced_truncation(reference_config(2), 6)
    comp = design_compensator(red.A, red.B, red.C, ControllerSettings())
    rng = np.random.default_rng(2)
    ys = rng.normal(0, 1e-4, 200)
    for k, y in enumerate(ys):
        u_ref = comp.step(y)
        assert c.get_real([vr(c, "actuator_voltage")])[0] == u_ref
        c.set_real([vr(c, "sensor_voltage")], [y])
        assert c.do_step(k * 1e-3, 1e-3)


def test_controller_slave_divisor_steps_hold_output_between_samples(controller_resources):
    T = 1e-3
    a = controller(controller_resources)
    b = controller(controller_resources)
    ys = np.random.default_rng(3).normal(0, 1e-4, 50)
    for k, y in enumerate(ys):
        a.set_real([vr(a, "sensor_voltage")], [y])
        assert a.do_step(k * T, T)
        for j in range(4):  # four sub-steps of T/4; the input is held
            b.set_real([vr(b, "sensor_voltage")], [y])
            u_before = b.get_real([vr(b, "actuator_voltage")])[0]
            assert b.do_step(k * T + j * T / 4, T / 4)
            if j < 3:
                assert b.get_real([vr(b, "actuator_voltage")])[0] == u_before
        assert b.get_real([vr(b, "actuator_voltage")])[0] == a.get_real([vr(a, "actuator_voltage")])[0]


def test_controller_slave_multiple_steps_and_rejects_other_steps(controller_resources):
    a = controller(controller_resources)
    b = controller(controller_resources)
    for k in range(3):
        a.set_real([vr(a, "sensor_voltage")], [1e-4])
        assert a.do_step(k * 1e-3, 1e-3)
    b.set_real([vr(b, "sensor_voltage")], [1e-4])
    assert b.do_step(0.0, 3e-3)
    np.testing.assert_array_equal(a.get_real([vr(a, "actuator_voltage")]), b.get_real([vr(b, "actuator_voltage")]))
    before = b.get_real([vr(b, "actuator_voltage")])
    assert not b.do_step(3e-3, 1.5e-3)
    assert "must be a divisor or a multiple of sample_period" in b.log_queue[-1].msg
    assert b.get_real([vr(b, "actuator_voltage")]) == before


def test_controller_slave_bad_parameters(controller_resources):
    c = AvcController(instance_name="ctrl", resources=str(controller_resources))
    with pytest.raises(ValueError, match="sample_period = -0.001 is invalid"):
        c.set_real([vr(c, "sample_period")], [-1e-3])
    with pytest.raises(ValueError, match="control_mode = 'pid' is invalid"):
        c.set_string([vr(c, "control_mode")], ["pid"])
    c.set_real([vr(c, "target_damping_ratio")], [1.5])
    c.setup_experiment(0.0)
    with pytest.raises(ValueError, match="target_damping_ratio = 1.5 is invalid"):
        c.exit_initialization_mode()


def test_controller_disabled_outputs_zero(controller_resources):
    c = controller(controller_resources, enabled=False)
    for k in range(10):
        c.set_real([vr(c, "sensor_voltage")], [1e-3])
        assert c.do_step(k * 1e-3, 1e-3)
        assert c.get_real([vr(c, "actuator_voltage")]) == [0.0]
