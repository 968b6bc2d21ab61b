"""The standalone C FMUs: the same contract and the same numbers as the pythonfmu FMUs, no Python needed.

References: the pythonfmu FMUs built from the same build records (the agreement bound 1e-9 of range
is the issue's; what is measured is ~1e-15, round-off of a different summation order); the FMI 2.0
standard for statuses and FMU states; the committed regression references for `regress`.
"""
from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException

from smartbeam.runtime.config import SmartBeamConfig, reference_config
from smartbeam.runtime.interface import by_name
from smartbeam.cosim.master import CoSimulation, FMUInstance
from smartbeam.export.pythonfmus import build_fmus, build_records
from smartbeam.export.standalone import (C_SOURCES, MODEL_IDENTIFIERS, build_standalone, compile_flags,
                                        compile_sources, find_compiler)
from test_hosts import build_chost, extract

ROOT = Path(__file__).resolve().parents[1]

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(find_compiler() is None, reason="no C compiler to build the standalone FMUs")]
CHOST_DIR = Path(__file__).resolve().parent / "chost"
SIGNALS = ("tip_displacement", "tip_velocity", "sensor_voltage", "actuator_voltage")


@pytest.fixture(scope="module")
def standalone(fmus, tmp_path_factory):
    """The standalone FMI 2.0 FMUs for the reference case, from the same build records as the `fmus` fixture
    (the FMI 3.0 variants: tests/test_fmi3.py)."""
    return build_standalone(tmp_path_factory.mktemp("standalone"), build_records(), verbose=False, windows=False,
                            standards=("2.0",))


#: The outputs that depend on inputs directly: the beam's loads on its support, the support's acceleration.
FEEDTHROUGH = ("clamp_force", "clamp_moment", "clamp_force_dynamic", "acceleration")


def _deviation(a, b) -> float:
    return max(float(np.max(np.abs(a[s] - b[s]))) / (float(np.ptp(a[s])) or 1.0) for s in SIGNALS)


def _init(inst: FMUInstance) -> None:
    inst.fmu.setupExperiment(startTime=0.0)
    inst.fmu.enterInitializationMode()
    inst.fmu.exitInitializationMode()


def _get(inst: FMUInstance, name: str) -> float:
    return inst.get_real([name])[0]


def _loop_step(beam: FMUInstance, ctrl: FMUInstance, k: int, h: float = 1e-3) -> None:
    """Step ``k`` of the closed loop, each FMU fed the other's output at the step's start (Jacobi)."""
    y, u = _get(beam, "sensor_voltage"), _get(ctrl, "actuator_voltage")
    ctrl.set("sensor_voltage", y)
    beam.set("actuator_voltage", u)
    beam.fmu.doStep(k * h, h)
    ctrl.fmu.doStep(k * h, h)


def _runs(beam, ctrl, stop=10.0):
    with CoSimulation(beam, ctrl) as cs:
        return cs.run(stop, 1e-3), cs.run(stop, 1e-3, controller_parameters={"enabled": False})


# --- the archive ----------------------------------------------------------------------------------

def test_fmus_validate_and_need_no_python(standalone, tmp_path):
    """FMPy finds no problem; the library links libc and libm only, needs no Python symbol, exports fmi2* only."""
    from smartbeam.export.records import validate

    for model, fmu in standalone.items():
        assert validate(fmu) == []
        md = read_model_description(str(fmu))
        assert md.coSimulation.modelIdentifier == MODEL_IDENTIFIERS[model]
        assert md.coSimulation.needsExecutionTool is False
        (config,) = md.buildConfigurations  # the SourceFiles element, as FMPy reads it
        assert [f for fs in config.sourceFileSets for f in fs.sourceFiles] == list(C_SOURCES[model])
        d = extract(fmu, tmp_path / model)
        lib = d / "binaries" / "linux64" / f"{MODEL_IDENTIFIERS[model]}.so"
        needed = subprocess.run(["readelf", "-d", str(lib)], capture_output=True, text=True, check=True).stdout
        libs = sorted(line.split("[")[1].rstrip("]") for line in needed.splitlines() if "(NEEDED)" in line)
        assert libs == ["libc.so.6", "libm.so.6"], libs
        undefined = subprocess.run(["nm", "-D", "--undefined-only", str(lib)], capture_output=True, text=True,
                                   check=True).stdout.split()
        assert not [s for s in undefined if s.startswith("Py") or "python" in s.lower()]
        exported = subprocess.run(["nm", "-D", "--defined-only", str(lib)], capture_output=True, text=True,
                                  check=True).stdout
        names = [line.split()[-1] for line in exported.splitlines() if " T " in line]
        assert names and all(n.startswith("fmi2") for n in names), names


@pytest.mark.parametrize("compiler", ["gcc", "clang"])
def test_sources_compile_warning_free(standalone, tmp_path, compiler):
    """The shipped sources compile with -Wall -Wextra -pedantic (C99) and no warning, as an importer builds them."""
    cc = shutil.which(compiler)
    if cc is None:
        pytest.skip(f"{compiler} is not installed")
    for model, fmu in standalone.items():
        src = extract(fmu, tmp_path / model) / "sources"
        p = subprocess.run([cc, *compile_flags(), "-Werror", f"-I{src}", *(str(src / f) for f in C_SOURCES[model]),
                            "-o", str(tmp_path / f"{model}.so"), "-lm"], capture_output=True, text=True)
        assert p.returncode == 0 and p.stderr == "", p.stderr


def test_interface_is_the_python_fmus(fmus, standalone):
    """Names, value references, types, causality, variability, initial, units, descriptions, start values;
    the standalone FMUs add only Model Exchange's local states and derivatives, after the interface (the
    outputs' dependencies then name the states they are made from, and no input)."""
    def table(fmu):
        md = read_model_description(str(fmu))
        return [(v.name, v.valueReference, v.type, v.causality, v.variability, v.initial, v.unit, v.description,
                 None if v.start is None else float(v.start) if v.type == "Real" else str(v.start).lower(),
                 v.min, v.max) for v in md.modelVariables]

    for model in ("SmartBeam", "AvcController", "TipForce"):
        ours, theirs = table(standalone[model]), table(fmus[model])
        assert ours[:len(theirs)] == theirs
        extra = ours[len(theirs):]
        assert all(row[3] == "local" and row[4] == "continuous" for row in extra)
        assert len(extra) == (0 if model != "SmartBeam" else 4 * 8)  # 4 elements: 8 modes, 2 states each, x and dx
        py, c = read_model_description(str(fmus[model])), read_model_description(str(standalone[model]))
        assert c.coSimulation.modelIdentifier != py.coSimulation.modelIdentifier
        assert c.modelExchange.modelIdentifier == c.coSimulation.modelIdentifier  # one binary, both interfaces
        def units(md):
            keys = ("kg", "m", "s", "A", "K", "mol", "cd", "rad", "factor", "offset")
            return sorted((u.name, tuple(getattr(u.baseUnit, k, None) for k in keys)) for u in md.unitDefinitions)

        assert units(c) == units(py)
        inputs = {v.name for v in c.modelVariables if v.causality == "input"}
        for o_c, o_py in zip(c.outputs, py.outputs, strict=True):
            assert o_c.variable.name == o_py.variable.name
            assert [d.name for d in o_c.dependencies if d.causality != "local"] == \
                   [d.name for d in o_py.dependencies]
            # direct feedthrough only where the interface declares it (the beam's loads on its support), the same
            # in both kinds
            declared = set(by_name(model)[o_c.variable.name].depends_on)
            assert inputs & {d.name for d in o_c.dependencies} == declared
            assert declared <= inputs
            assert bool(declared) == (o_c.variable.name in FEEDTHROUGH)


# --- the numbers ------------------------------------------------------------------------------------

def test_reference_case_equals_the_python_fmus(fmus, standalone):
    """Closed and open loop over 10 s, both kinds loaded in one process: within 1e-9 of range."""
    py = _runs(fmus["SmartBeam"], fmus["AvcController"])
    c = _runs(standalone["SmartBeam"], standalone["AvcController"])
    for a, b in zip(py, c):
        assert _deviation(a, b) <= 1e-9


# (the 64-element cases are in the default command, the 16-element ones in the slow tier)
@pytest.mark.parametrize("n_elements", [pytest.param(16, marks=pytest.mark.slow), 64])
@pytest.mark.parametrize("element", [2, 4])
def test_finer_meshes_and_both_patches_equal_the_python_fmus(tmp_path, element, n_elements):
    """Patch on element 2 or 4 of the reference beam (as 4 of 16 or 16 of 64 elements): within 1e-9 of range."""
    base = reference_config(element)
    config = SmartBeamConfig.from_parameters({**base.to_parameters(), "n_elements": n_elements})
    built = build_fmus(tmp_path, config, verbose=False, ssp=False)
    c = build_standalone(tmp_path, build_records(config), verbose=False, windows=False,
                         models=("SmartBeam", "AvcController"), standards=("2.0",))
    py = _runs(built["SmartBeam"], built["AvcController"])
    c = _runs(c["SmartBeam"], c["AvcController"])
    for a, b in zip(py, c):
        assert _deviation(a, b) <= 1e-9


def test_element4_reference_case_equals_the_python_fmus(tmp_path):
    built = build_fmus(tmp_path, reference_config(4), verbose=False, ssp=False)
    c = build_standalone(tmp_path, build_records(reference_config(4)), verbose=False, windows=False,
                         models=("SmartBeam", "AvcController"), standards=("2.0",))
    py = _runs(built["SmartBeam"], built["AvcController"])
    c = _runs(c["SmartBeam"], c["AvcController"])
    for a, b in zip(py, c):
        assert _deviation(a, b) <= 1e-9


@pytest.mark.parametrize("method", [1, 2])
@pytest.mark.parametrize("samples", [1, 7, 1001, 1500, 5000])
def test_long_and_short_steps_equal_the_python_fmus(fmus, standalone, samples, method):
    """Any step size: the beam over one step of `samples` ms with a held force, the controller over the same
    step with a held measurement small enough to stay unsaturated (1e-6 V: from 1001 samples on, the
    certified closed-form jump), then over a tenth of a sample."""
    out = {}
    for kind, pair in (("py", fmus), ("c", standalone)):
        beam = FMUInstance(pair["SmartBeam"], "beam")
        ctrl = FMUInstance(pair["AvcController"], "ctrl")
        try:
            ctrl.set("reduction_method", method)
            for inst in (beam, ctrl):
                _init(inst)
            beam.set("tip_force", 0.2)
            beam.set("actuator_voltage", 30.0)
            ctrl.set("sensor_voltage", 1e-6)
            h = samples * 1e-3
            beam.fmu.doStep(0.0, h)
            ctrl.fmu.doStep(0.0, h)
            u_long = _get(ctrl, "actuator_voltage")
            ctrl.fmu.doStep(h, 1e-4)
            out[kind] = [_get(beam, "tip_displacement"), _get(beam, "sensor_voltage"), u_long,
                         _get(ctrl, "actuator_voltage")]
        finally:
            beam.free()
            ctrl.free()
    assert 0 < abs(out["py"][2]) < 100.0  # unsaturated: the jump's exponent shows in the command
    np.testing.assert_allclose(out["c"], out["py"], rtol=1e-12, atol=1e-300)


SCRIPT_LAWS = [("pole_placement", 1), ("pole_placement", 2), ("lqg", 1), ("lqg", 2), ("ppf", 2), ("direct", 1),
               ("pid", 1)]


@pytest.mark.parametrize("law, method", SCRIPT_LAWS)
def test_scripted_runs_equal_the_python_fmus(fmus, standalone, law, method):
    """The same call sequence on both kinds: an off-grid start time, steps of a tenth, one and three sample
    periods, voltage_limit lowered and the controller switched off and on while stepping. Every output after
    every step agrees to 1e-12 (measured: bit-identical or a few ulps)."""
    steps = [1e-4] * 15 + [1e-3] * 40 + [3e-3] * 20 + [1e-3] * 30
    out = {}
    for kind, pair in (("py", fmus), ("c", standalone)):
        beam = FMUInstance(pair["SmartBeam"], "beam")
        ctrl = FMUInstance(pair["AvcController"], "ctrl")
        rec = []
        try:
            ctrl.set("control_law", law)
            ctrl.set("reduction_method", method)
            ctrl.set("direct_gain", 2e6)
            for inst in (beam, ctrl):
                inst.fmu.setupExperiment(startTime=0.0005)
                inst.fmu.enterInitializationMode()
                inst.fmu.exitInitializationMode()
            t = 0.0005
            for k, h in enumerate(steps):
                if k == 30:
                    ctrl.set("voltage_limit", 20.0)
                if k == 50:
                    ctrl.set("enabled", False)
                if k == 60:
                    ctrl.set("enabled", True)
                y, u = _get(beam, "sensor_voltage"), _get(ctrl, "actuator_voltage")
                ctrl.set("sensor_voltage", y)
                beam.set("actuator_voltage", u)
                beam.fmu.doStep(t, h)
                ctrl.fmu.doStep(t, h)
                t += h
                rec.append([_get(beam, n) for n in ("tip_displacement", "tip_velocity", "sensor_voltage")]
                           + [_get(ctrl, "actuator_voltage")])
        finally:
            beam.free()
            ctrl.free()
        out[kind] = np.array(rec)
    scale = np.abs(out["py"]).max(axis=0)
    assert np.abs(out["py"][:, 3]).max() > 1.0  # the law acted
    np.testing.assert_allclose(out["c"] / scale, out["py"] / scale, rtol=0, atol=1e-12)


@pytest.fixture(scope="module")
def unstable_build(tmp_path_factory):
    """Both kinds for element 4 with target_damping_ratio = 0.105: both pole-placement designs are unstable
    with the full plant (max |z| 1.0000016 balanced, 1.0019 modal; tests/test_regress.py)."""
    from dataclasses import replace

    from smartbeam.runtime.config import ControllerSettings

    config, settings = reference_config(4), replace(ControllerSettings(), target_damping_ratio=0.105)
    out = tmp_path_factory.mktemp("unstable")
    built = build_fmus(out, config, settings, verbose=False, ssp=False)
    c = build_standalone(out, build_records(config, settings), verbose=False, windows=False,
                         models=("AvcController",), standards=("2.0",))
    return {"py": built["AvcController"], "c": c["AvcController"]}


@pytest.mark.parametrize("method", ["balanced", "modal"])
def test_unstable_design_is_refused_by_both_kinds(unstable_build, method):
    """Neither FMU runs a design whose loop with the full plant is unstable: the Python one says so and
    discards every step, the C one refuses initialisation (fmi2Error); another law of the same build runs."""
    for kind, fmu in unstable_build.items():
        ctrl = FMUInstance(fmu, "ctrl")
        try:
            ctrl.set("reduction_method", method)
            ctrl.fmu.setupExperiment(startTime=0.0)
            ctrl.fmu.enterInitializationMode()
            if kind == "c":
                with pytest.raises(FMICallException) as err:
                    ctrl.fmu.exitInitializationMode()
                assert err.value.status == 3
            else:
                ctrl.fmu.exitInitializationMode()
                with pytest.raises(FMICallException) as err:
                    ctrl.fmu.doStep(0.0, 1e-3)
                assert err.value.status == 2
            msg = ctrl.last_messages(3)
            assert f"control_law = pole_placement with reduction_method = {method} is refused" in msg
            assert "unstable" in msg
            ctrl.reset()
            ctrl.set("control_law", "lqg")
            ctrl.set("reduction_method", method)
            _init(ctrl)
            ctrl.fmu.doStep(0.0, 1e-3)
            warned = [m for status, m in ctrl.messages if status == 1]  # fmi2Warning
            # element 4's balanced model keeps modes 2-4: the FMU runs the law and warns
            assert any("drops mode(s) 1" in m for m in warned) == (method == "balanced"), warned
        finally:
            ctrl.free()


def test_unstable_direct_gain_is_refused_by_both_kinds(fmus, standalone):
    """Direct feedback is stable with the full plant for gains in (-5.65e6, 2.32e7) V/V (element 2; the build
    record): 5e7 is refused at initialisation and when tuned while running; 1e7 runs."""
    for kind, pair in (("py", fmus), ("c", standalone)):
        ctrl = FMUInstance(pair["AvcController"], "ctrl")
        try:
            ctrl.set("control_law", "direct")
            ctrl.set("direct_gain", 5e7)
            ctrl.fmu.setupExperiment(startTime=0.0)
            ctrl.fmu.enterInitializationMode()
            with pytest.raises(FMICallException):
                ctrl.fmu.exitInitializationMode()
                ctrl.fmu.doStep(0.0, 1e-3)  # the Python FMU refuses here (fmi2Discard)
            assert "direct_gain = 50000000.0 is refused" in ctrl.last_messages(3).replace("5e+07", "50000000.0")
            ctrl.reset()
            ctrl.set("control_law", "direct")
            ctrl.set("direct_gain", 1e7)
            _init(ctrl)
            ctrl.fmu.doStep(0.0, 1e-3)
            if kind == "c":
                with pytest.raises(FMICallException):
                    ctrl.fmu.setReal([ctrl.vr("direct_gain")], [5e7])
            else:
                ctrl.fmu.setReal([ctrl.vr("direct_gain")], [5e7])  # pythonfmu: refused, reported by the next step
                with pytest.raises(FMICallException):
                    ctrl.fmu.doStep(1e-3, 1e-3)
            assert "the stable gains are" in ctrl.last_messages(3)
            assert ctrl.fmu.getReal([ctrl.vr("direct_gain")]) == [1e7]  # kept
        finally:
            ctrl.free()


@pytest.mark.parametrize("force", [1e308, 1e200, -1e308, 1e6])
def test_huge_inputs_one_rule_in_both_kinds(fmus, standalone, force):
    """A step whose modal load b_act V + b_tip F would not be finite is refused by both kinds (fmi2Discard,
    the state kept, the same message naming the input and its value); any other step is taken by both,
    with the same outputs (1e-12 of their magnitude)."""
    answers = []
    for fmu in (fmus["SmartBeam"], standalone["SmartBeam"]):
        beam = FMUInstance(fmu, "beam")
        try:
            _init(beam)
            before = beam.get_real(["sensor_voltage", "tip_displacement", "tip_velocity"])
            beam.set("tip_force", force)
            try:
                beam.fmu.doStep(0.0, 1e-3)
                status = 0
            except FMICallException as err:
                status = err.status
            after = beam.get_real(["sensor_voltage", "tip_displacement", "tip_velocity"])
            answers.append((status, before, after, beam.messages[-1][1] if status else ""))
        finally:
            beam.free()
    (s_py, b_py, a_py, m_py), (s_c, b_c, a_c, m_c) = answers
    refused = abs(force) > 1e300
    assert (s_py, s_c) == ((2, 2) if refused else (0, 0))
    # the same reason (the time prefix differs: Python prints 0.0 s, C 0 s)
    assert m_py.split(" s: ", 1)[-1] == m_c.split(" s: ", 1)[-1]
    if refused:
        assert a_py == b_py and a_c == b_c
        assert f"input tip_force = {force!r} refused for this step: the modal load of mode 1" in m_c
    else:
        assert all(np.isfinite(a_py)) and np.allclose(a_py, a_c, rtol=1e-12, atol=0.0)


def test_steps_beyond_the_largest_time_are_refused(standalone):
    beam = FMUInstance(standalone["SmartBeam"], "beam")
    try:
        _init(beam)
        beam.fmu.doStep(0.0, 6e8)
        with pytest.raises(FMICallException) as err:
            beam.fmu.doStep(6e8, 6e8)
        assert err.value.status == 3 and "beyond the largest time" in beam.messages[-1][1]
        state = beam.fmu.getFMUstate()
        beam.fmu.setFMUstate(state)  # still restorable
        beam.fmu.doStep(6e8, 1.0)
    finally:
        beam.free()


def test_regress_passes_on_the_committed_references(fmus, standalone):
    """`smartbeam regress standalone/SmartBeam.fmu standalone/AvcController.fmu` (the element-2 cases they serve)."""
    from smartbeam.cli import main

    assert main(["regress", "--fmu-dir", str(Path(fmus["SmartBeam"]).parent),
                 str(standalone["SmartBeam"]), str(standalone["AvcController"])]) == 0


# --- other masters' steps ------------------------------------------------------------------------

def _master(pair, points):
    """A Jacobi master like ours over the steps ``points`` ((t, h) pairs, in order) of both FMUs of ``pair``.
    Returns every fmi2DoStep status (up to the first that is not fmi2OK or fmi2Warning), the controller's
    command after each step and the last message of an FMU that failed."""
    beam, ctrl = FMUInstance(pair["SmartBeam"], "beam"), FMUInstance(pair["AvcController"], "ctrl")
    statuses, commands = [], []
    try:
        for inst in (beam, ctrl):
            _init(inst)
        for t, h in points:
            y, u = _get(beam, "sensor_voltage"), _get(ctrl, "actuator_voltage")
            ctrl.set("sensor_voltage", y)
            beam.set("actuator_voltage", u)
            for inst in (beam, ctrl):  # the raw status: FMPy raises above fmi2Warning only
                try:
                    statuses.append(inst.fmu.fmi2DoStep(inst.fmu.component, t, h, 1))
                except FMICallException as exc:
                    statuses.append(exc.status)
                    return statuses, np.array(commands), inst.last_messages(1)
            commands.append(_get(ctrl, "actuator_voltage"))
        return statuses, np.array(commands), ""
    finally:
        beam.free()
        ctrl.free()


def _omsimulator_like(stop, h):
    """OMSimulator's fixed-step master: t += h as a running sum, the step clipped at the stop time."""
    t, steps = 0.0, []
    while t < stop:
        hk = min(h, stop - t)
        steps.append((t, hk))
        t += hk
    return steps


@pytest.mark.parametrize("kind", ["py", "c"])
def test_omsimulator_like_master_runs_and_samples_as_even_steps(fmus, standalone, kind):
    """10 s at h = 1e-3 summed as t += h and clipped at 10 s: its last step is 1.03e-13 s (computed here; the
    issue's OMSimulator run logged one of 1.1e-13 s), which the controller used to refuse ("divides
    sample_period into 9706033680 parts"). Every status fmi2OK and the commands at the sample instants
    are those of our even-step master (the beam's steps are the same 1e-3 s: bit-identical)."""
    pair = fmus if kind == "py" else standalone
    steps = _omsimulator_like(10.0, 1e-3)
    assert len(steps) == 10001 and 0 < steps[-1][1] < 1e-12  # the sliver is there
    statuses, commands, msg = _master(pair, steps)
    assert statuses == [0] * (2 * len(steps)), msg
    with CoSimulation(pair["SmartBeam"], pair["AvcController"]) as cs:
        even = cs.run(10.0, 1e-3)["actuator_voltage"]
    assert np.abs(even).max() > 1.0  # the law acted
    np.testing.assert_array_equal(commands[:-1], even[1:])
    assert commands[-1] == even[-1]  # the sliver holds the command at t = 10 s


#: Steps within one sample period, as fractions of it: each pattern ends on the next sample instant.
SPLITS = [[1.0], [0.3, 1.0], [0.3, 0.3 + 1e-7, 1.0], [1e-10, 0.6, 1.0], [0.999, 1.0], [0.5, 0.75, 1.0]]


def test_steps_between_samples_give_the_even_steps_samples(fmus, standalone):
    """2 s of closed loop with steps of 0.3 T then 0.7 T, an off-grid 1e-10 s step, a 1e-13 s step at a sample
    instant, ...: every status fmi2OK; at the sample instants the commands are those of even steps within
    1e-9 of range (the issue's agreement bound; measured 6e-11, nearly all from the 1e-13 s step: within
    TIME_RTOL it is at the sample instant, so that sample reads the sensor 1e-13 s late; without it 6e-14,
    the beam's split zero-order holds rounding off), and the two kinds agree to 1e-12 of range (as
    test_scripted_runs_equal_the_python_fmus)."""
    T, n = 1e-3, 2000
    steps, ends, t = [], [], 0.0
    for k in range(n):
        for frac in SPLITS[k % len(SPLITS)]:
            end = (k + frac) * T
            steps.append((t, end - t))
            t = end
        ends.append(len(steps) - 1)
    out = {}
    for kind, pair in (("py", fmus), ("c", standalone)):
        statuses, commands, msg = _master(pair, steps)
        assert statuses == [0] * (2 * len(steps)), msg
        with CoSimulation(pair["SmartBeam"], pair["AvcController"]) as cs:
            even = cs.run(n * T, T)["actuator_voltage"]
        samples = commands[ends]
        assert np.abs(even).max() > 1.0
        assert np.abs(samples - even[1:]).max() <= 1e-9 * np.ptp(even)
        out[kind] = commands
    assert np.abs(out["c"] - out["py"]).max() <= 1e-12 * np.ptp(out["py"])


@pytest.mark.parametrize("kind", ["py", "c"])
def test_a_step_passing_a_sample_and_ending_off_the_grid_is_refused(fmus, standalone, kind):
    """From 0.5 T a step of 1.5 T passes the sample at T and ends on 2 T: accepted. From 2 T one of 1.5 T passes
    3 T and ends at 3.5 T, off the grid: fmi2Discard (both kinds; pythonfmu has no fmi2Error), the message
    names the step and the rule, the command and the state are kept."""
    pair = fmus if kind == "py" else standalone
    T = 1e-3
    ctrl = FMUInstance(pair["AvcController"], "ctrl")
    try:
        _init(ctrl)
        ctrl.set("sensor_voltage", 1e-4)
        ctrl.fmu.doStep(0.0, 0.5 * T)
        ctrl.fmu.doStep(0.5 * T, 1.5 * T)  # across the sample at T, onto 2 T
        before = _get(ctrl, "actuator_voltage")
        with pytest.raises(FMICallException) as err:
            ctrl.fmu.doStep(2 * T, 1.5 * T)
        assert err.value.status == 2  # fmi2Discard
        assert ("communicationStepSize = 0.0015 s is invalid: from t = 0.002 s it passes the sample instant "
                "0.003 s and ends off the grid of sample_period = 0.001 s") in ctrl.last_messages(1)
        assert _get(ctrl, "actuator_voltage") == before
        ctrl.fmu.doStep(2 * T, T)  # the state was kept
    finally:
        ctrl.free()


# --- FMI behaviour through FMPy ----------------------------------------------------------------------

def test_refusals_are_fmi2error_with_a_message_and_change_nothing(standalone):
    beam = FMUInstance(standalone["SmartBeam"], "beam")
    try:
        vr = beam.variables
        with pytest.raises(FMICallException) as err:
            beam.fmu.setReal([vr["beam_length"].valueReference], [0.31])
        assert err.value.status == 3  # fmi2Error
        assert "parameter beam_length = 0.31 refused" in beam.messages[-1][1]
        assert "generated for beam_length = 0.3" in beam.messages[-1][1]
        assert "smartbeam build --standalone" in beam.messages[-1][1]
        with pytest.raises(FMICallException):
            beam.fmu.setReal([vr["rayleigh_beta"].valueReference], [2.0])
        assert "must lie in [0, 1] s" in beam.messages[-1][1]
        assert beam.fmu.getReal([vr["beam_length"].valueReference, vr["rayleigh_beta"].valueReference]) == \
            [0.3, 1e-4]
        beam.fmu.setReal([vr["rayleigh_beta"].valueReference], [2e-4])  # a good value is taken afterwards
        assert beam.fmu.getReal([vr["rayleigh_beta"].valueReference]) == [2e-4]
    finally:
        beam.free()


@pytest.fixture(scope="module")
def other_build(tmp_path_factory):
    """A standalone beam built for initial_tip_displacement = 0.02 m (a different stamp, the same state size)."""
    from smartbeam.runtime.config import SmartBeamConfig

    cfg = SmartBeamConfig.from_parameters({**reference_config(2).to_parameters(), "initial_tip_displacement": 0.02})
    return build_standalone(tmp_path_factory.mktemp("other"), build_records(cfg), verbose=False, windows=False,
                            models=("SmartBeam",), standards=("2.0",))["SmartBeam"]


def test_a_pid_state_restores_on_both_kinds(fmus, standalone):
    """control_law = 5 (pid, the choice after direct): a serialized controller state restores its run exactly on
    both kinds, and the two kinds agree."""
    out = {}
    for kind, pair in (("py", fmus), ("c", standalone)):
        beam, ctrl = FMUInstance(pair["SmartBeam"], "b"), FMUInstance(pair["AvcController"], "c")
        try:
            ctrl.set("control_law", "pid")
            for inst in (beam, ctrl):
                _init(inst)

            for k in range(300):
                _loop_step(beam, ctrl, k)
            blobs = [i.fmu.serializeFMUstate(i.fmu.getFMUstate()) for i in (beam, ctrl)]
            for k in range(300, 600):
                _loop_step(beam, ctrl, k)
            first = (_get(beam, "tip_displacement"), _get(ctrl, "actuator_voltage"))
            for inst, blob in zip((beam, ctrl), blobs):
                inst.fmu.setFMUstate(inst.fmu.deSerializeFMUstate(blob))
            for k in range(300, 600):
                _loop_step(beam, ctrl, k)
            assert (_get(beam, "tip_displacement"), _get(ctrl, "actuator_voltage")) == first
            out[kind] = first
        finally:
            beam.free()
            ctrl.free()
    np.testing.assert_allclose(out["c"], out["py"], rtol=1e-12, atol=1e-300)
    assert out["py"][1] != 0.0


def test_serialized_state_restores_a_run_exactly(standalone, other_build):
    with CoSimulation(standalone["SmartBeam"], standalone["AvcController"]) as cs:
        ref = cs.run(1.0, 1e-3)
    beam, ctrl = FMUInstance(standalone["SmartBeam"], "b"), FMUInstance(standalone["AvcController"], "c")
    try:
        for inst in (beam, ctrl):
            _init(inst)

        for k in range(500):
            _loop_step(beam, ctrl, k)
        blobs = [i.fmu.serializeFMUstate(i.fmu.getFMUstate()) for i in (beam, ctrl)]
        for k in range(500, 1000):
            _loop_step(beam, ctrl, k)
        first = _get(beam, "tip_displacement")
        for inst, blob in zip((beam, ctrl), blobs):
            inst.fmu.setFMUstate(inst.fmu.deSerializeFMUstate(blob))
        for k in range(500, 1000):
            _loop_step(beam, ctrl, k)
        assert _get(beam, "tip_displacement") == first == float(ref["tip_displacement"][-1])
        with pytest.raises(FMICallException):
            beam.fmu.deSerializeFMUstate(blobs[1])  # the controller's state: another build
        assert "a state of this FMU has" in beam.messages[-1][1]  # another size: the controller's
        other = FMUInstance(other_build, "other")  # the same beam, other start value: same size, other stamp
        try:
            _init(other)
            blob = other.fmu.serializeFMUstate(other.fmu.getFMUstate())
            assert len(blob) == len(blobs[0])
            with pytest.raises(FMICallException):
                beam.fmu.deSerializeFMUstate(blob)
            assert "the state of build" in beam.messages[-1][1]
        finally:
            other.free()
        with pytest.raises(FMICallException):
            beam.fmu.setFMUstate(ctrl.fmu.getFMUstate())  # an in-memory state of another FMU
        assert "not a state of this FMU and build" in beam.messages[-1][1]
    finally:
        beam.free()
        ctrl.free()


# --- other hosts ----------------------------------------------------------------------------------------

def test_bare_c_host_runs_the_closed_loop_bit_identically(standalone, tmp_path):
    """No LD_PRELOAD, no PYTHONPATH, an empty environment: the FMUs need nothing but libc and libm.
    Ten fresh extractions here; `benchmarks/bench_standalone.py` runs fifty."""
    exe = build_chost(tmp_path)
    with CoSimulation(standalone["SmartBeam"], standalone["AvcController"]) as cs:
        r = cs.run(2.0, 1e-3)
    want = {"tip_displacement": float(r["tip_displacement"][-1]),
            "max_abs_actuator_voltage": float(np.abs(r["actuator_voltage"][:-1]).max())}
    for k in range(10):
        b = extract(standalone["SmartBeam"], tmp_path / f"b{k}")
        c = extract(standalone["AvcController"], tmp_path / f"c{k}")
        p = subprocess.run([str(exe), str(b), str(c), "2", "0.001"], env={}, capture_output=True, text=True,
                           timeout=60)
        assert p.returncode == 0, p.stderr
        got = {line.split()[0]: float(line.split()[1]) for line in p.stdout.splitlines()}
        assert got == want


@pytest.mark.parametrize("sanitize", [False, pytest.param(True, marks=pytest.mark.slow)],
                         ids=["plain", "asan-ubsan"])
def test_fmi_checks_in_a_c_host(standalone, other_build, tmp_path, sanitize):
    """tests/chost/fmucheck.c: refusals, refused steps, FMU states, serialisation, reset, instances --
    no allocation in doStep; foreign in-memory states (the other FMU's, another build's) refused by every
    state function and left intact; fuzzed serialised states refused or stepping to finite outputs; also
    with host and FMUs built with -fsanitize=address,undefined (leak detection on)."""
    flags = ("-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-fno-sanitize-recover=all", "-g") \
        if sanitize else ()
    exe = build_chost(tmp_path, CHOST_DIR / "fmucheck.c", flags)
    dirs = []
    for model, fmu in [("SmartBeam", standalone["SmartBeam"]), ("AvcController", standalone["AvcController"]),
                       ("SmartBeam-other", other_build)]:
        d = extract(fmu, tmp_path / model)
        if sanitize:  # the FMU rebuilt from its own sources, instrumented
            kind = model.split("-")[0]
            lib = d / "binaries" / "linux64" / f"{MODEL_IDENTIFIERS[kind]}.so"
            compile_sources(d / "sources", kind, lib, extra=list(flags))
        dirs.append(str(d))
    env = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "UBSAN_OPTIONS": "print_stacktrace=1"}
    p = subprocess.run([str(exe), *dirs], env=env, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert "FAIL" not in p.stdout
    assert "checks passed" in p.stdout.splitlines()[-1]
    for what in ("beam given the controller's state", "controller given the beam's state",
                 "beam given another build's beam state", "another build given this beam's state"):
        assert f"ok {what}: fmi2GetFMUstate reusing it refused" in p.stdout
    fuzzed = [line for line in p.stdout.splitlines() if line.startswith("fuzz ") and "accepted," in line]
    assert len(fuzzed) == 2, p.stdout[-2000:]
    assert "runtime error" not in p.stderr and "AddressSanitizer" not in p.stderr and "LeakSanitizer" not in p.stderr


def test_container_of_the_standalone_fmus_is_the_two_fmu_run(standalone, tmp_path):
    """`smartbeam build --standalone --container` also writes standalone/SmartBeamAVC.fmu: FMPy's container of
    the C FMUs (no Python anywhere, so no pythonfmu exit path); it validates and its run is our master's with
    the same two FMUs, exactly (as tests/test_interop.py finds for the pythonfmu container)."""
    from smartbeam.export.container import build_container_fmu
    from smartbeam.cosim.engines import FIELDS, run_container
    from smartbeam.export.records import validate

    fmu = build_container_fmu(tmp_path / "SmartBeamAVC.fmu", standalone["SmartBeam"], standalone["AvcController"],
                              1e-3)
    assert validate(fmu) == []
    r = run_container(fmu, 2.0, 1e-3)
    with CoSimulation(standalone["SmartBeam"], standalone["AvcController"]) as cs:
        ref = cs.run(2.0, 1e-3)
    assert np.abs(ref["actuator_voltage"]).max() > 1.0
    for f in FIELDS:
        np.testing.assert_array_equal(r[f], ref[f])


def test_the_benchmarks_c_builds_and_runs_on_the_fmus_sources(standalone, tmp_path):
    """benchmarks/bench_cstep.c compiles as a unity build of the standalone beam's own sources (it broke
    silently once when a translation unit was added) and runs a few steps of both loops."""
    from smartbeam.export.standalone import find_compiler

    d = extract(standalone["SmartBeam"], tmp_path / "beam")
    exe = tmp_path / "bench_cstep"
    subprocess.run([*find_compiler(), "-O2", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Wall", "-Werror",
                    f"-I{d / 'sources'}", str(ROOT / "benchmarks" / "csrc" / "bench_cstep.c"), "-o", str(exe),
                    "-lm"], check=True, capture_output=True, text=True)
    out = subprocess.run([str(exe), "100", "1"], capture_output=True, text=True, check=True, timeout=60).stdout
    values = {line.split()[0]: float(line.split()[1]) for line in out.splitlines()}
    assert values["modes"] == 8 and values["fmi_ns_per_step"] > 0 and values["bare_ns_per_step"] > 0


def test_windows_false_builds_this_platform_only_and_true_needs_mingw(tmp_path, monkeypatch):
    """``windows=False`` leaves the Windows library out; ``windows=True`` without MinGW-w64 says what to install
    (with it, tests/test_windows.py checks the libraries)."""
    import smartbeam.export.standalone as standalone

    fmu = build_standalone(tmp_path / "a", build_records(), verbose=False, windows=False, models=("TipForce",),
                           standards=("2.0", "3.0"))
    for key in ("TipForce", "fmi3/TipForce"):
        with zipfile.ZipFile(fmu[key]) as z:
            platforms = {n.split("/")[1] for n in z.namelist() if n.startswith("binaries/") and n.count("/") > 1}
        assert platforms == {"linux64" if key == "TipForce" else "x86_64-linux"}, (key, platforms)
    which = shutil.which
    monkeypatch.setattr(standalone.shutil, "which", lambda name, *a, **k: None if "mingw" in name else which(name))
    with pytest.raises(RuntimeError, match="windows=True: the MinGW-w64 cross compiler .*apt-get install"):
        build_standalone(tmp_path / "b", build_records(), verbose=False, windows=True, models=("TipForce",),
                         standards=("2.0",))
