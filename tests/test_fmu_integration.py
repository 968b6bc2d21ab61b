"""Integration tier: the FMUs built into a temporary folder and run through FMPy."""
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from smartbeam.design.analysis import dominant_frequency
from smartbeam.runtime.config import reference_config
from smartbeam.cosim.master import FMUInstance
from smartbeam.runtime.fem import natural_frequencies
from smartbeam.export.pythonfmus import validate
from smartbeam.runtime.model import initial_state, modal_model
from smartbeam.runtime.plant import DiscretePlant

pytestmark = pytest.mark.integration
OUT = ["sensor_voltage", "tip_displacement", "tip_velocity"]


def started(path, name="beam", **params):
    inst = FMUInstance(path, name)
    for k, v in params.items():
        inst.set(k, v)
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    inst.fmu.exitInitializationMode()
    return inst


@pytest.mark.parametrize("model", ["SmartBeam", "AvcController"])
def test_fmpy_validate_reports_no_problem(fmus, model):
    assert validate(fmus[model]) == []


def test_beam_fmu_reproduces_exact_discrete_response(fmus):
    inst = started(fmus["SmartBeam"])
    try:
        m = modal_model(reference_config(2))
        ref = DiscretePlant(m, initial_state(m.model))
        rng = np.random.default_rng(5)
        steps = [1e-3] * 20 + [2e-4] * 10 + list(rng.uniform(1e-4, 5e-3, 30)) + [5e-2] * 4
        t = 0.0
        for h in steps:
            u, f = rng.uniform(-100, 100), rng.uniform(-0.05, 0.05)
            inst.fmu.setReal([inst.vr("actuator_voltage"), inst.vr("tip_force")], [u, f])
            inst.fmu.doStep(t, h)
            t += h
            y = ref.step(h, u, f)
            got = np.array(inst.get_real(OUT))
            assert np.all(np.abs(got - y) <= 1e-9 * np.abs(y) + 1e-300)
    finally:
        inst.free()


@pytest.mark.parametrize("element", [2, 4])
def test_free_response_oscillates_at_first_natural_frequency(fmus, element):
    cfg = reference_config(element)
    inst = started(fmus["SmartBeam"], piezo_start=cfg.patch.start, piezo_length=cfg.patch.length)
    try:
        h, n = 1e-3, 10000
        w = np.empty(n + 1)
        w[0] = inst.get_real(["tip_displacement"])[0]
        for k in range(n):
            inst.fmu.doStep(k * h, h)
            w[k + 1] = inst.get_real(["tip_displacement"])[0]
    finally:
        inst.free()
    f_est = dominant_frequency(np.arange(n + 1) * h, w)
    f1 = natural_frequencies(cfg, 1)[0]  # the library's first natural frequency (undamped; ζ1 ~ 1e-3)
    assert abs(f_est / f1 - 1) < 1e-3, (f_est, f1)


def test_get_set_and_serialized_state_are_bit_identical(fmus):
    a = started(fmus["SmartBeam"], "a")
    b = started(fmus["SmartBeam"], "b")
    try:
        for k in range(50):
            a.fmu.setReal([a.vr("actuator_voltage")], [10.0 * np.sin(k)])
            a.fmu.doStep(k * 1e-3, 1e-3)
        state = a.fmu.getFMUstate()
        blob = a.fmu.serializeFMUstate(state)

        def run(inst, t0):
            ys = []
            for k in range(30):
                inst.fmu.setReal([inst.vr("actuator_voltage")], [5.0 * np.cos(k)])
                inst.fmu.doStep(t0 + k * 1e-3, 1e-3)
                ys.append(inst.get_real(OUT))
            return np.array(ys)

        first = run(a, 0.05)
        a.fmu.setFMUstate(state)
        second = run(a, 0.05)
        np.testing.assert_array_equal(first, second)
        b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(blob))
        np.testing.assert_array_equal(first, run(b, 0.05))
        a.fmu.freeFMUstate(state)
    finally:
        a.free()
        b.free()


def test_controller_state_round_trip(fmus):
    c = started(fmus["AvcController"], "c")
    try:
        ys = np.random.default_rng(7).normal(0, 1e-4, 80)

        def run(seq, t0):
            out = []
            for k, y in enumerate(seq):
                c.fmu.setReal([c.vr("sensor_voltage")], [y])
                c.fmu.doStep(t0 + k * 1e-3, 1e-3)
                out.append(c.get_real(["actuator_voltage"])[0])
            return out

        run(ys[:40], 0.0)
        blob = c.fmu.serializeFMUstate(c.fmu.getFMUstate())
        first = run(ys[40:], 0.04)
        c.fmu.setFMUstate(c.fmu.deSerializeFMUstate(blob))
        assert run(ys[40:], 0.04) == first
        assert any(u != 0 for u in first)
    finally:
        c.free()


def test_two_beam_instances_keep_their_own_parameters(fmus):
    a = started(fmus["SmartBeam"], "a")
    b = started(fmus["SmartBeam"], "b", beam_thickness=1e-3, initial_tip_displacement=0.02)
    try:
        for k in range(100):
            a.fmu.doStep(k * 1e-3, 1e-3)
            b.fmu.doStep(k * 1e-3, 1e-3)
        wa, wb = a.get_real(["tip_displacement"])[0], b.get_real(["tip_displacement"])[0]
        for inst, cfg in ((a, reference_config(2)),
                          (b, reference_config(2, beam_thickness=1e-3, initial_tip_displacement=0.02))):
            m = modal_model(cfg)
            ref = DiscretePlant(m, initial_state(m.model))
            for _ in range(100):
                y = ref.step(1e-3, 0.0, 0.0)
            np.testing.assert_allclose(inst.get_real(["tip_displacement"])[0], y[1], rtol=1e-12)
        assert wa != wb
    finally:
        a.free()
        b.free()


def test_reset_returns_to_start_values(fmus):
    a = started(fmus["SmartBeam"], "a", initial_tip_displacement=0.02)
    try:
        a.fmu.doStep(0.0, 1e-3)
        a.reset()
        a.fmu.setupExperiment(startTime=0.0)
        a.fmu.enterInitializationMode()
        a.fmu.exitInitializationMode()
        assert a.get_real(["tip_displacement"])[0] == pytest.approx(0.01, rel=1e-14)
    finally:
        a.free()


def test_bad_parameter_is_logged_kept_and_discards_the_first_step(fmus):
    # pythonfmu can return only fmi2OK or fmi2Fatal from setters and initialisation (and its fatal
    # path corrupts the host): a refusal returns OK, logs the reason, keeps the value, and the
    # first doStep returns fmi2Discard saying why.
    inst = FMUInstance(fmus["SmartBeam"], "bad")
    try:
        inst.fmu.setReal([inst.vr("beam_length")], [-1.0])
        assert "beam_length = -1.0 is invalid" in inst.last_messages()
        assert inst.get_real(["beam_length"]) == [0.3]
        inst.fmu.setupExperiment(startTime=0.0)
        inst.fmu.enterInitializationMode()
        inst.fmu.exitInitializationMode()
        with pytest.raises(FMICallException) as exc:
            inst.fmu.doStep(0.0, 1e-3)
        assert exc.value.status == 2  # fmi2Discard
        assert "a refused value or call is pending (parameter beam_length = -1.0" in inst.last_messages(1)
    finally:
        inst.free()
    inst = FMUInstance(fmus["SmartBeam"], "bad2")
    try:
        inst.fmu.setInteger([inst.vr("n_elements")], [8])
        inst.fmu.setReal([inst.vr("piezo_start")], [0.08])
        inst.fmu.setupExperiment(startTime=0.0)
        inst.fmu.enterInitializationMode()
        inst.fmu.exitInitializationMode()
        assert "piezo_start = 0.08 m does not fall on an element node" in inst.last_messages()
        with pytest.raises(FMICallException):
            inst.fmu.doStep(0.0, 1e-3)
        assert inst.get_real(["tip_displacement"]) == [0.0]
    finally:
        inst.free()


def test_bad_inputs_and_steps_give_discard_logged_and_keep_outputs(fmus):
    inst = started(fmus["SmartBeam"])
    try:
        inst.fmu.doStep(0.0, 1e-3)
        before = inst.get_real(OUT)
        inst.fmu.setReal([inst.vr("tip_force")], [float("inf")])
        assert "tip_force = inf is invalid" in inst.last_messages(1)
        for t, h, text in [(1e-3, 1e-3, "tip_force = inf"), (1e-3, 0.0, "communicationStepSize = 0.0"),
                           (2e-3, 1e-3, "currentCommunicationPoint = 0.002")]:
            with pytest.raises(FMICallException) as exc:
                inst.fmu.doStep(t, h)
            assert exc.value.status == 2  # fmi2Discard
            assert text in inst.last_messages(1)
            assert inst.get_real(OUT) == before
            if "inf" in text:
                inst.fmu.setReal([inst.vr("tip_force")], [0.0])
    finally:
        inst.free()
    c = started(fmus["AvcController"], "c")
    try:
        c.fmu.setReal([c.vr("sensor_voltage")], [float("nan")])
        with pytest.raises(FMICallException):
            c.fmu.doStep(0.0, 1e-3)
        assert "sensor_voltage = nan" in c.last_messages(1)
        c.fmu.setReal([c.vr("sensor_voltage")], [0.0])
        with pytest.raises(FMICallException):
            c.fmu.doStep(0.0, 1.7e-3)  # passes the sample at 1e-3 s, ends off the grid
        assert "passes the sample instant 0.001 s and ends off the grid" in c.last_messages(1)
        c.fmu.doStep(0.0, 1e-3)  # still usable
        assert c.get_real(["actuator_voltage"]) == [0.0]
    finally:
        c.free()


def test_beam_fmu_runs_where_smartbeam_is_not_installed(fmus, tmp_path):
    script = tmp_path / "run_beam.py"
    script.write_text(textwrap.dedent(f"""
        import importlib.util, sys
        assert importlib.util.find_spec("smartbeam") is None, "smartbeam must not be importable here"
        import numpy, scipy.linalg, scipy.signal, control  # before the FMU: see smartbeam.cosim.master
        from fmpy import simulate_fmu
        r = simulate_fmu({str(fmus["SmartBeam"])!r}, stop_time=0.01, step_size=1e-3, output=["tip_displacement"])
        print("TIP", repr(float(r["tip_displacement"][0])))
    """))
    import site
    paths = [p for p in site.getsitepackages() + [site.getusersitepackages()] if Path(p).is_dir()]
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = os.pathsep.join(paths)
    # -S: no site processing, so the editable install's path hook for smartbeam is not active.
    proc = subprocess.run([sys.executable, "-S", str(script)], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    # the initial shape is scaled to initial_tip_displacement = 0.01 m (its start value); compared as a number:
    # its last bits depend on the numpy build (0.009999999999999997 with numpy 2.5)
    tip = [float(line.split()[1]) for line in proc.stdout.splitlines() if line.startswith("TIP ")]
    assert len(tip) == 1 and abs(tip[0] - 0.01) <= 1e-12 * 0.01, proc.stdout
