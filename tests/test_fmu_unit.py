"""Unit tier: the FMU slave classes driven directly (no FMU build, no FMI binary)."""
import math

import numpy as np
import pytest
from pythonfmu.enums import Fmi2Status

from smartbeam.design.compensator import design_compensator
from smartbeam.design.reduction import balanced_truncation
from smartbeam.runtime.config import ControllerSettings, reference_config
from smartbeam.runtime.model import initial_state, modal_model
from smartbeam.runtime.plant import DiscretePlant
from smartbeam_avc_slave import AvcController
from smartbeam_beam_slave import SmartBeam

OUT = ("sensor_voltage", "tip_displacement", "tip_velocity")


def vr(slave, name):
    return next(v.value_reference for v in slave.vars.values() if v.name == name)


def set_values(s, **params):
    for name, value in params.items():
        t = type(s.vars[vr(s, name)]).__name__
        getattr(s, f"set_{t.lower()}")([vr(s, name)], [value])


def start(s, **params):
    set_values(s, **params)
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    return s


def beam(resources, **params):
    return start(SmartBeam(instance_name="beam", resources=str(resources["SmartBeam"])), **params)


def controller(resources, **params):
    return start(AvcController(instance_name="ctrl", resources=str(resources["AvcController"])), **params)


def outputs(s):
    return s.get_real([vr(s, n) for n in OUT])


def last_error(s):
    errors = [m for m in s.log_queue if m.status == Fmi2Status.error]
    return errors[-1].msg if errors else ""


def test_beam_slave_steps_exactly_with_variable_step_sizes(resources):
    s = beam(resources)
    m = modal_model(reference_config(2))
    ref = DiscretePlant(m, initial_state(m.model))
    rng = np.random.default_rng(1)
    t = 0.0
    for h in [1e-3, 2.5e-4, 4e-3, 1e-3, 7.3e-4, 1e-2]:
        u, f = rng.uniform(-100, 100), rng.uniform(-0.05, 0.05)
        s.set_real([vr(s, "actuator_voltage"), vr(s, "tip_force")], [u, f])
        assert s.do_step(t, h)
        t += h
        y = ref.step(h, u, f)
        assert outputs(s) == y  # same arithmetic: bit-identical


def test_beam_slave_bad_parameter_is_refused_named_and_kept(resources):
    s = SmartBeam(instance_name="beam", resources=str(resources["SmartBeam"]))
    s.set_real([vr(s, "beam_length")], [-0.3])  # no exception: pythonfmu would make it fmi2Fatal
    assert "beam_length = -0.3 is invalid: must be > 0" in last_error(s)
    assert s.get_real([vr(s, "beam_length")]) == [0.3]  # the previous value is kept
    s.set_integer([vr(s, "n_elements")], [0])
    assert "n_elements = 0 is invalid" in last_error(s)
    s.set_integer([vr(s, "actuator_model")], [3])
    assert "actuator_model = 3 is invalid: must be one of 1 = force_pair, 2 = moment_pair" in last_error(s)
    start(s)
    assert not s.do_step(0.0, 1e-3)  # refusals are pending: fmi2Discard
    assert "a refused value or call is pending" in last_error(s)
    set_values(s, beam_length=0.5)  # too late for a fixed parameter: refused
    assert "beam_length = 0.5 refused: beam_length is a fixed parameter" in last_error(s)
    set_values(s, beam_length=0.3)  # its own value again: accepted, and it clears the refusal of beam_length
    assert not s.do_step(0.0, 1e-3)
    assert "beam_length" not in last_error(s) and "n_elements = 0" in last_error(s)


def test_beam_slave_good_value_clears_only_its_own_refusal(resources):
    s = SmartBeam(instance_name="beam", resources=str(resources["SmartBeam"]))
    set_values(s, beam_length=-1.0, beam_width=-1.0)
    set_values(s, beam_length=0.3)
    start(s)
    assert not s.do_step(0.0, 1e-3)
    assert "beam_width = -1.0" in last_error(s) and "beam_length" not in last_error(s)


def test_beam_slave_misaligned_patch_fails_initialization_with_exact_message(resources):
    s = SmartBeam(instance_name="beam", resources=str(resources["SmartBeam"]))
    start(s, piezo_start=0.08)
    assert "piezo_start = 0.08 m does not fall on an element node" in last_error(s)
    assert not s.do_step(0.0, 1e-3)


def test_beam_slave_bad_input_and_bad_steps_are_discarded_and_state_kept(resources):
    s = beam(resources)
    assert s.do_step(0.0, 1e-3)
    before = outputs(s)
    s.set_real([vr(s, "actuator_voltage")], [math.nan])
    assert "actuator_voltage = nan is invalid" in last_error(s)
    assert not s.do_step(1e-3, 1e-3)
    assert outputs(s) == before
    s.set_real([vr(s, "actuator_voltage")], [1.0])  # a valid value clears the refusal
    for t, h, text in [(1e-3, 0.0, "communicationStepSize = 0.0"), (1e-3, -1e-3, "communicationStepSize = -0.001"),
                       (5e-3, 1e-3, "currentCommunicationPoint = 0.005")]:
        assert not s.do_step(t, h)
        assert text in last_error(s)
        assert outputs(s) == before
    assert s.do_step(1e-3, 1e-3)


def test_beam_outputs_are_valid_in_initialization_mode(resources):
    s = SmartBeam(instance_name="beam", resources=str(resources["SmartBeam"]))
    s.setup_experiment(0.0)
    s.enter_initialization_mode()
    assert s.get_real([vr(s, "tip_displacement")]) == [pytest.approx(0.01, rel=1e-12)]
    set_values(s, initial_tip_displacement=0.02)
    assert s.get_real([vr(s, "tip_displacement")]) == [pytest.approx(0.02, rel=1e-12)]


def test_controller_slave_matches_library_compensator(resources):
    c = controller(resources)
    red = balanced_truncation(reference_config(2), 6)
    comp = design_compensator(red.A, red.B, red.C, ControllerSettings())
    rng = np.random.default_rng(2)
    ys = rng.normal(0, 1e-4, 200)
    for k, y in enumerate(ys):
        u_ref = comp.step(y)
        assert c.get_real([vr(c, "actuator_voltage")])[0] == u_ref
        c.set_real([vr(c, "sensor_voltage")], [y])
        assert c.do_step(k * 1e-3, 1e-3)


def test_controller_slave_divisor_steps_hold_output_between_samples(resources):
    T = 1e-3
    a = controller(resources)
    b = controller(resources)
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


def test_controller_slave_multiple_steps_and_rejects_other_steps(resources):
    a = controller(resources)
    b = controller(resources)
    for k in range(3):
        a.set_real([vr(a, "sensor_voltage")], [1e-4])
        assert a.do_step(k * 1e-3, 1e-3)
    b.set_real([vr(b, "sensor_voltage")], [1e-4])
    assert b.do_step(0.0, 3e-3)
    np.testing.assert_array_equal(a.get_real([vr(a, "actuator_voltage")]), b.get_real([vr(b, "actuator_voltage")]))
    before = b.get_real([vr(b, "actuator_voltage")])
    assert not b.do_step(3e-3, 1.5e-3)  # passes the sample at 4e-3 s, ends off the grid
    assert ("communicationStepSize = 0.0015 s is invalid: from t = 0.003 s it passes the sample instant 0.004 s "
            "and ends off the grid of sample_period = 0.001 s") in last_error(b)
    assert b.get_real([vr(b, "actuator_voltage")]) == before
    assert b.do_step(3e-3, 0.5e-3) and b.do_step(3.5e-3, 1.5e-3)  # the state was kept: from off the grid
    assert not b.do_step(5e-3, 1.0000001e-3)  # 1e-7 T past the sample at 6e-3 s: beyond TIME_RTOL


def test_controller_slave_steps_ending_before_a_sample_or_on_one(resources):
    """Any step that ends before the next sample instant holds the command, whatever its length (OMSimulator's
    clipped last step is ~1e-13 s); one that ends on a sample instant runs the samples it passes. The
    commands at the sample instants are those of even steps (the input only counts at a sample)."""
    T = 1e-3
    a, b = controller(resources), controller(resources)
    ys = np.random.default_rng(4).normal(0, 1e-4, 60)
    patterns = [[1.0], [0.3, 1.0], [1e-10, 0.3, 0.3 + 1e-7, 1.0], [0.999999, 1.0], [0.5, 1.0]]
    t = 0.0
    for k, y in enumerate(ys):
        a.set_real([vr(a, "sensor_voltage")], [y])
        assert a.do_step(k * T, T)
        prev = 0.0
        for frac in patterns[k % len(patterns)]:
            end = (k + frac) * T
            # the sample is taken by the step that leaves its instant (a step of 1e-10 T is within TIME_RTOL
            # of it, of no length); an input set between samples is never read
            b.set_real([vr(b, "sensor_voltage")], [y if prev <= 1e-9 else 7.0])
            assert b.do_step(t, end - t), last_error(b)
            t, prev = end, frac
        assert b.get_real([vr(b, "actuator_voltage")]) == a.get_real([vr(a, "actuator_voltage")])
    assert b.do_step(t, 1e-13)  # a sliver at a sample instant
    assert b.do_step(t + 1e-13, 0.5e-3 - 1e-13) and b.do_step(t + 0.5e-3, 1.5e-3)  # off grid, across, on


def test_controller_long_steps_jump_in_closed_form(resources):
    """A step of many samples costs its transient, not its samples, and agrees with sample-by-sample steps."""
    a, b = controller(resources), controller(resources)
    for k in range(20):  # a transient first
        for c in (a, b):
            c.set_real([vr(c, "sensor_voltage")], [2e-4 * math.sin(k)])
            assert c.do_step(k * 1e-3, 1e-3)
    t = 20e-3
    for c in (a, b):
        c.set_real([vr(c, "sensor_voltage")], [1e-5])
    assert a.do_step(t, 5000e-3)  # 5000 samples in one step
    for k in range(5000):
        assert b.do_step(t + k * 1e-3, 1e-3)
    ua, ub = a.get_real([vr(a, "actuator_voltage")])[0], b.get_real([vr(b, "actuator_voltage")])[0]
    assert ua == pytest.approx(ub, rel=1e-12)
    np.testing.assert_allclose(a._law.x_hat, b._law.x_hat, rtol=0, atol=1e-12 * np.abs(b._law.x_hat).max())
    assert a.do_step(t + 5.0, 1e6)  # 1e9 samples
    assert math.isfinite(a.get_real([vr(a, "actuator_voltage")])[0])


def test_controller_slave_bad_and_structural_parameters(resources):
    c = AvcController(instance_name="ctrl", resources=str(resources["AvcController"]))
    set_values(c, voltage_limit=-1.0)
    assert "voltage_limit = -1.0 is invalid" in last_error(c)
    set_values(c, control_law=7)
    assert "control_law = 7 is invalid: must be one of 1 = pole_placement, 2 = lqg, 3 = ppf, 4 = direct, 5 = pid" \
        in last_error(c)
    set_values(c, target_damping_ratio=0.2)
    assert "target_damping_ratio = 0.2 refused: this FMU's design was made at build time for" in last_error(c)
    assert c.get_real([vr(c, "target_damping_ratio")]) == [0.1]
    set_values(c, target_damping_ratio=0.1, voltage_limit=50.0, control_law=1)  # the build value is accepted
    start(c)
    assert c.do_step(0.0, 1e-3)


def test_controller_disabled_outputs_zero(resources):
    c = controller(resources, enabled=False)
    for k in range(10):
        c.set_real([vr(c, "sensor_voltage")], [1e-3])
        assert c.do_step(k * 1e-3, 1e-3)
        assert c.get_real([vr(c, "actuator_voltage")]) == [0.0]


# --- found by review: each a former bug --------------------------------------------------------

def test_controller_samples_stay_in_their_steps_under_a_running_sum_master(resources):
    """A master that accumulates t += T/2 for 20 s: every sample falls in its own step (as with k T/2)."""
    T = 1e-3
    a, b = controller(resources), controller(resources)
    ys = np.random.default_rng(4).normal(0, 1e-4, 20001)
    t = 1e4  # far from 0, where the running sum's error is largest relative to a sample
    for c in (a, b):
        c._time = t
        c._on_grid = True
    for k in range(40000):
        y = ys[k // 2]
        a.set_real([vr(a, "sensor_voltage")], [y])
        assert a.do_step(t, T / 2)
        t += T / 2  # the running sum
        if k % 2 == 1:
            b.set_real([vr(b, "sensor_voltage")], [y])
            assert b.do_step(1e4 + (k - 1) / 2 * T, T)
            assert a.get_real([vr(a, "actuator_voltage")]) == b.get_real([vr(b, "actuator_voltage")]), k


def test_getters_never_raise_without_a_build_record():
    s = SmartBeam(instance_name="beam", resources=None)
    assert math.isnan(s.get_real([vr(s, "beam_length")])[0])
    assert s.get_integer([vr(s, "n_elements")]) == [0]
    assert "the FMU has no resources folder" in last_error(s) or "no value" in last_error(s)
    start(s)
    assert not s.do_step(0.0, 1e-3)


def test_a_good_value_clears_its_refusal_after_a_state_restore(resources):
    s = beam(resources)
    state = s._get_fmu_state()
    s._set_fmu_state(s._fmu_state_from_bytes(s._fmu_state_to_bytes(state)))
    a, f = vr(s, "actuator_voltage"), vr(s, "tip_force")
    s.set_real([a], [math.nan])
    s.set_real([a, f], [1.0, math.nan])
    s.set_real([f], [0.0])
    assert s.do_step(0.0, 1e-3)


def test_a_refused_controller_restore_changes_nothing(resources):
    c = controller(resources)
    state = c._get_fmu_state()
    set_values(c, voltage_limit=50.0)
    bad = dict(state, law=dict(state["law"], x_hat=state["law"]["x_hat"][:-1]))
    c._set_fmu_state(bad)
    assert "nothing was changed" in last_error(c)
    assert c._law.voltage_limit == 50.0 and c.get_real([vr(c, "voltage_limit")]) == [50.0]


def test_tunable_parameter_mid_run_keeps_the_command_right(resources):
    a, b = controller(resources), controller(resources)
    for k in range(30):
        for c in (a, b):
            c.set_real([vr(c, "sensor_voltage")], [3e-4 * math.sin(k)])
            assert c.do_step(k * 1e-3, 1e-3)
    before = a.get_real([vr(a, "actuator_voltage")])
    set_values(a, voltage_limit=100.0)  # its own value, mid-run
    assert a.get_real([vr(a, "actuator_voltage")]) == before == b.get_real([vr(b, "actuator_voltage")])
    set_values(a, voltage_limit=1e-3)  # lower: the held command is clipped at once
    assert abs(a.get_real([vr(a, "actuator_voltage")])[0]) <= 1e-3


def test_beam_restore_checks_bounds_without_a_plant(resources):
    s = SmartBeam(instance_name="beam", resources=str(resources["SmartBeam"]))
    state = s._get_fmu_state()
    state["params"] = dict(state["params"], beam_length=-1.0)
    s._set_fmu_state(state)
    assert "fmi2SetFMUstate refused" in last_error(s) and "beam_length = -1.0" in last_error(s)
    assert s.get_real([vr(s, "beam_length")]) == [0.3]


def test_initialization_calls_out_of_sequence_are_refused(resources):
    s = beam(resources)
    assert s.do_step(0.0, 1e-3)
    y = outputs(s)
    s.enter_initialization_mode()  # mid-run: refused, nothing reset
    s.exit_initialization_mode()
    assert "fmi2EnterInitializationMode refused in step mode" in " ".join(m.msg for m in s.log_queue)
    assert outputs(s) == y
    assert not s.do_step(1e-3, 1e-3)
