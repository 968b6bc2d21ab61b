"""The mounted beam co-simulated with its support: against the monolithic coupled model, its convergence and
stability, both kinds of FMU, and SmartBeamOnSupport.ssp in FMPy's simulate_ssp and libcosim.

The reference is :func:`smartbeam.design.mounted.coupled_model`: the beam's modal equations and the support's
assembled into one linear system and stepped exactly (a matrix exponential), with no splitting at all.
"""
from __future__ import annotations

import importlib.util

import numpy as np
import pytest
from fmpy import read_model_description

from robust_cases import call, started

from smartbeam.cosim.engines import run_mounted_ssp
from smartbeam.cosim.mounted import run_mounted
from smartbeam.design.mounted import coupled_model, coupling_spectral_radius, simulate_coupled
from smartbeam.export.pythonfmus import build_records
from smartbeam.export.ssp import validate_ssp
from smartbeam.export.standalone import build_standalone
from smartbeam.runtime.config import SmartBeamConfig, reference_config
from smartbeam.runtime.model import modal_model

needs_libcosim = pytest.mark.skipif(importlib.util.find_spec("libcosimpy") is None, reason="libcosimpy not installed")
SUPPORT = (0.05, 500.0, 0.1)  # the support FMU's defaults: m [kg], k [N/m], c [N s/m]
OUTPUTS = ("tip_displacement", "clamp_force", "support_acceleration", "support_displacement")


@pytest.fixture(scope="module")
def standalone(tmp_path_factory):
    """The standalone beam and support (FMI 2.0) of the reference case."""
    return build_standalone(tmp_path_factory.mktemp("mounted_c"), build_records(), verbose=False, windows=False,
                            models=("SmartBeam", "AvcController", "Support", "TipForce"), standards=("2.0",))


def _errors(result, reference):
    return [float(np.abs(result[name] - reference[:, j]).max() / np.ptp(reference[:, j]))
            for j, name in enumerate(OUTPUTS)]


def test_support_fmu_declares_its_feedthrough_and_the_beam_its_clamp_mass(fmus):
    md = read_model_description(str(fmus["Support"]))
    deps = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    assert deps == {"acceleration": ["beam_force", "drive_force"], "displacement": [], "velocity": []}
    beam = {v.name: v for v in read_model_description(str(fmus["SmartBeam"])).modelVariables}
    assert beam["clamp_mass"].causality == "calculatedParameter"
    beam_deps = {u.variable.name: sorted(d.name for d in u.dependencies)
                 for u in read_model_description(str(fmus["SmartBeam"])).outputs}
    # the coupling output has no direct dependence on the base acceleration: no algebraic loop with the support
    assert beam_deps["clamp_force_dynamic"] == ["actuator_voltage", "tip_force"]
    assert beam_deps["clamp_force"] == ["actuator_voltage", "base_acceleration", "tip_force"]


@pytest.mark.parametrize("drive", ["force", "ground"])
def test_cosimulation_converges_to_the_monolithic_model_at_first_order(fmus, drive):
    """The beam at rest on the support, a constant 0.1 N drive on the support, or the ground under it
    accelerating at a constant 1 m/s2 (a prescribed motion), from t = 0 (the same input at every step size):
    the co-simulation's deviation from the exactly assembled model halves with the step (first order: the
    exchanged acceleration and force are held over each step)."""
    cfg = SmartBeamConfig()
    cm = coupled_model(cfg, *SUPPORT)
    x0 = np.zeros(cm.A.shape[0])
    T, errs = 0.3, []
    u = [0.0, 0.0, 0.1, 0.0] if drive == "force" else [0.0, 0.0, 0.0, 1.0]
    for h in (1e-3, 5e-4, 2.5e-4):
        r = run_mounted(fmus["SmartBeam"], fmus["Support"], T, h, drive_force=lambda t: u[2],
                        ground_acceleration=lambda t: u[3], beam_parameters={"initial_tip_displacement": 0.0})
        n = round(T / h)
        m = simulate_coupled(cm, x0, np.tile(u, (n, 1)), h)
        errs.append(_errors(r, m))
    errs = np.array(errs)
    ratios = errs[:-1] / errs[1:]
    assert np.all((ratios > 1.8) & (ratios < 2.2)), ratios
    assert errs[-1].max() < 0.05, errs  # measured 3.5e-2 of range at 0.25 ms


def test_both_kinds_of_fmu_give_the_same_mounted_run(fmus, standalone):
    """Beam, support and controller: the pythonfmu FMUs and the standalone C FMUs, driven by a sine force."""
    def drive(t):
        return 0.1 * np.sin(2 * np.pi * 8 * t)

    py = run_mounted(fmus["SmartBeam"], fmus["Support"], 1.0, 1e-3, controller_fmu=fmus["AvcController"],
                     drive_force=drive)
    c = run_mounted(standalone["SmartBeam"], standalone["Support"], 1.0, 1e-3,
                    controller_fmu=standalone["AvcController"], drive_force=drive)
    for name in py.dtype.names[1:]:
        assert np.abs(py[name] - c[name]).max() <= 1e-12 * np.ptp(py[name]), name
    assert np.abs(py["actuator_voltage"]).max() == 100.0  # the controller works, saturated at the release


@pytest.mark.parametrize("n_elements, step", [(16, 1e-3), (4, 5e-4)])
def test_coupling_is_stable_from_a_tenth_to_a_hundred_times_the_beams_mass(n_elements, step):
    cfg = reference_config(2, n_elements=n_elements)
    mass = modal_model(cfg).inertia.mass
    for ratio in (0.1, 0.3, 1.0, 10.0, 100.0):
        m = ratio * mass
        k = m * (2 * np.pi * 10.0) ** 2  # a support of 10 Hz, 2 % damped
        assert coupling_spectral_radius(cfg, m, k, 2 * 0.02 * np.sqrt(k * m), step) < 1.0, ratio


def test_the_stability_condition_predicts_the_cosimulation(standalone, tmp_path):
    """Where the step map's spectral radius exceeds 1 (the 4-element beam on a support of a tenth of its mass,
    at 1 ms: measured 1.002) the co-simulation grows without bound; where it is below 1, at half the step,
    the same pair stays bounded."""
    cfg = SmartBeamConfig()
    m = 0.1 * modal_model(cfg).inertia.mass
    k = m * (2 * np.pi * 10.0) ** 2
    c = 2 * 0.02 * np.sqrt(k * m)
    params = {"support_mass": m, "support_stiffness": k, "support_damping": c}
    peaks = {}
    for h in (1e-3, 5e-4):
        rho = coupling_spectral_radius(cfg, m, k, c, h)
        r = run_mounted(standalone["SmartBeam"], standalone["Support"], 20.0, h, support_parameters=params)
        w = np.abs(r["tip_displacement"])
        peaks[h] = (rho, w[: len(w) // 10].max(), w[-len(w) // 10:].max())
    rho, early, late = peaks[1e-3]
    assert rho > 1.0 and late > 10 * early
    rho, early, late = peaks[5e-4]
    assert rho < 1.0 and late < early


def test_mounted_ssp_validates_and_carries_the_clamp_mass(fmus):
    from smartbeam.export.ssp import read_parameter_sets

    assert validate_ssp(fmus["mounted_ssp"]) == []
    sets = read_parameter_sets(fmus["mounted_ssp"])
    assert float(sets["support"]["attached_mass"][1]) == modal_model(SmartBeamConfig()).clamp_mass
    assert float(sets["beam"]["initial_tip_displacement"][1]) == 0.0  # at rest: every connector starts at 0


def test_mounted_ssp_in_fmpy_simulate_ssp_follows_our_master(fmus):
    """FMPy's simulate_ssp reads each output after its FMU's step (with the inputs of the step's start), our master
    at the communication point: the two differ at first order in the step, and agree as it shrinks."""
    dev = []
    for h in (2e-4, 1e-4):
        ours = run_mounted_ssp(fmus["mounted_ssp"], 0.5, h, engine="master")
        theirs = run_mounted_ssp(fmus["mounted_ssp"], 0.5, h, engine="fmpy")
        dev.append(max(float(np.abs(ours[f] - theirs[f]).max() / np.ptp(ours[f])) for f in OUTPUTS))
    assert dev[1] < 0.6 * dev[0] and dev[1] < 0.05, dev


@needs_libcosim
def test_mounted_ssp_in_libcosim_equals_fmpy_simulate_ssp(fmus):
    """Both engines step every FMU and then pass the outputs on (the same Jacobi exchange): the same numbers."""
    a = run_mounted_ssp(fmus["mounted_ssp"], 0.2, 1e-4, engine="fmpy")
    b = run_mounted_ssp(fmus["mounted_ssp"], 0.2, 1e-4, engine="libcosim")
    for f in OUTPUTS:
        np.testing.assert_allclose(b[f], a[f], rtol=0, atol=1e-12 * np.ptp(a[f]))


# --- refusals: the new inputs and the support's parameters, in both kinds ----------------------------------

@pytest.mark.parametrize("kind", ["python", "standalone"])
def test_base_acceleration_refusals_keep_the_state(fmus, standalone, kind):
    """A non-finite base_acceleration is refused, logged with its name and value, the previous value kept (the C
    FMU refuses the set, the pythonfmu one -- whose setters cannot return a status -- the steps until the input is
    set again); the run then goes on as a clean one. A huge finite one is taken: the beam is linear and no load or
    state overflows (1e300 m/s2 gives 1e300 times the response to 1 m/s2)."""
    path = fmus["SmartBeam"] if kind == "python" else standalone["SmartBeam"]
    names = ["tip_displacement", "tip_velocity", "sensor_voltage", "clamp_force", "clamp_moment"]

    def run(a_values, release=0.0):
        inst = started(path, "probe", initial_tip_displacement=release)
        try:
            rows, statuses = [], []
            for k, a in enumerate(a_values):
                statuses.append(call(inst.fmu.setReal, [inst.vr("base_acceleration")], [a])[0])
                if a != a:  # refused: the input reads back as the previous value
                    assert inst.get_real(["base_acceleration"]) == [a_values[k - 1]]
                before = inst.get_real(names)
                statuses.append(call(inst.fmu.doStep, k * 1e-3, 1e-3)[0])
                if statuses[-1] != "ok":
                    assert inst.get_real(names) == before  # the state and outputs kept
                    # (the pythonfmu FMU refuses steps while the refusal is pending: the input set again)
                    inst.fmu.setReal([inst.vr("base_acceleration")], [1.0])
                    statuses.append(call(inst.fmu.doStep, k * 1e-3, 1e-3)[0])
                rows.append(inst.get_real(names))
            return rows, statuses, " | ".join(m for _, m in inst.messages)
        finally:
            inst.free()

    clean, ok, _ = run([1.0, 1.0, 1.0], 0.01)
    assert set(ok) == {"ok"}
    rows, statuses, log = run([1.0, float("nan"), 1.0], 0.01)
    refused = statuses[2] if kind == "standalone" else statuses[3]  # the set's status, or the next step's
    assert refused in ("error", "discard") and "base_acceleration = nan" in log, (statuses, log)
    assert rows == clean  # the previous value (1.0) was kept
    unit, _, _ = run([1.0, 1.0])
    huge, statuses, _ = run([1e300, 1e300])
    assert set(statuses) == {"ok"}
    np.testing.assert_allclose(np.array(huge) / 1e300, unit, rtol=1e-12, atol=1e-300)


@pytest.mark.parametrize("kind", ["python", "standalone"])
@pytest.mark.parametrize("name, value", [("support_mass", 0.0), ("support_stiffness", -1.0),
                                         ("support_damping", float("inf")), ("attached_mass", -1e-3)])
def test_support_parameters_are_bounded(fmus, standalone, kind, name, value):
    from smartbeam.cosim.master import CosimError, FMUInstance

    inst = FMUInstance(fmus["Support"] if kind == "python" else standalone["Support"], "probe")
    try:
        inst.fmu.setupExperiment(startTime=0.0)
        inst.fmu.enterInitializationMode()
        before = inst.get_real([name])
        try:  # the C FMU refuses the set; the pythonfmu one (whose setters return no status) logs the refusal
            inst.set(name, value)
            assert kind == "python"
            assert [m for st, m in inst.messages if st >= 3]
        except CosimError as exc:
            assert kind == "standalone" and name in str(exc)
        assert inst.get_real([name]) == before
        assert f"parameter {name} = " in " ".join(m for _, m in inst.messages)
    finally:
        inst.free()


def _algebraic_loops(ssp_connections, fmus_by_component):
    """The cycles an importer finds as OMSimulator does: a connection feeds an input from an output, and a declared
    output dependency feeds an output from an input of the same FMU; a cycle of those is an algebraic loop."""
    edges: dict[tuple, set] = {}
    for comp, path in fmus_by_component.items():
        md = read_model_description(str(path))
        for u in md.outputs:
            for d in u.dependencies:
                if d.causality == "input":
                    edges.setdefault((comp, d.name), set()).add((comp, u.variable.name))
    for a, av, b, bv in ssp_connections:
        edges.setdefault((a, av), set()).add((b, bv))
    loops, state = [], {}

    def visit(node, path):
        state[node] = 1
        for nxt in edges.get(node, ()):
            if state.get(nxt) == 1:
                loops.append(path[path.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt, path + [nxt])
        state[node] = 2

    for node in list(edges):
        if node not in state:
            visit(node, [node])
    return loops


def test_mounted_ssp_has_no_algebraic_loop_but_the_real_one_is_declared(fmus):
    """The SSP's wiring with the FMUs' declared dependencies has no cycle; wiring the beam's clamp_force (which
    depends on base_acceleration directly) to a support instead is a real algebraic loop, and the declared
    dependencies show it."""
    from smartbeam.export.ssp import SYSTEMS

    system = SYSTEMS["SmartBeamOnSupport"]
    comps = {c: fmus[f.removesuffix(".fmu")] for c, f in system["components"].items()}
    assert _algebraic_loops(system["connections"], comps) == []
    wired = [(a, "clamp_force" if av == "clamp_force_dynamic" else av, b, bv) for a, av, b, bv in system["connections"]]
    loops = _algebraic_loops(wired, comps)
    assert loops and all({("beam", "base_acceleration"), ("support", "acceleration")} <= set(loop) for loop in loops)
