"""Base excitation: the sources' signals (burst, swept sine, band-limited noise) in both kinds of FMU, and the
transmissibility from the state space against the frequency response a swept-sine co-simulation measures.
"""
from __future__ import annotations

import numpy as np
import pytest

from smartbeam.cosim.master import CoSimulation, FMUInstance
from smartbeam.design.laws import design_law
from smartbeam.design.mounted import resonance_peaks, transmissibility
from smartbeam.export.matched import matched_fmus
from smartbeam.export.pythonfmus import build_records
from smartbeam.export.standalone import build_standalone
from smartbeam.runtime.config import ControllerSettings, reference_config
from smartbeam.runtime.source import NOISE_LINES, noise, signal, sweep

CASES = [dict(signal="burst", amplitude=0.5, frequency=4.7, start_time=0.1, duration=0.5),
         dict(signal="sweep", amplitude=2.0, frequency=1.0, frequency_end=50.0, start_time=0.05, duration=0.8),
         dict(signal="noise", amplitude=1.5, frequency=100.0, seed=12345, start_time=0.0, duration=0.7)]


@pytest.fixture(scope="module")
def sources(tmp_path_factory):
    return build_standalone(tmp_path_factory.mktemp("sources_c"), build_records(), verbose=False, windows=False,
                            models=("TipForce", "BaseExcitation"), standards=("2.0",))


def _samples(path, output, params, n=1000, h=1e-3):
    inst = FMUInstance(path, "source")
    try:
        inst.fmu.setupExperiment(startTime=0.0)
        inst.fmu.enterInitializationMode()
        for k, v in params.items():
            inst.set(k, v)
        inst.fmu.exitInitializationMode()
        out = [inst.get_real([output])[0]]
        for k in range(n):
            inst.fmu.doStep(k * h, h)
            out.append(inst.get_real([output])[0])
        return np.array(out)
    finally:
        inst.free()


@pytest.mark.parametrize("model, output", [("TipForce", "tip_force"), ("BaseExcitation", "base_acceleration")])
@pytest.mark.parametrize("case", CASES, ids=[c["signal"] for c in CASES])
def test_both_kinds_of_source_give_the_library_signal_bit_for_bit(fmus, sources, model, output, case):
    kw = {k: v for k, v in case.items() if k != "signal"}
    ref = np.array([signal(case["signal"], **kw)(k * 1e-3) for k in range(1001)])
    assert np.array_equal(_samples(fmus[model], output, case), ref)
    assert np.array_equal(_samples(sources[model], output, case), ref)


def test_noise_is_band_limited_with_the_rms_asked_for():
    """Over one period N / f the noise's spectrum has exactly N lines of equal power up to f and nothing above,
    and its RMS is the amplitude; another seed gives other phases (another signal), the same spectrum."""
    f_max, n_lines, A = 100.0, NOISE_LINES, 1.5
    period = n_lines / f_max
    m = 4096
    t = np.arange(m) * period / m
    for seed in (0, 7):
        x = np.array([noise(A, f_max, seed)(ti) for ti in t])
        np.testing.assert_allclose(np.sqrt(np.mean(x**2)), A, rtol=1e-12)
        spectrum = np.abs(np.fft.rfft(x)) / m
        lines = np.flatnonzero(spectrum > 1e-9 * spectrum.max())
        assert list(lines) == list(range(1, n_lines + 1))  # k / period = k f / N, for k = 1 .. N
        np.testing.assert_allclose(spectrum[lines], A * np.sqrt(2 / n_lines) / 2, rtol=1e-9)
    a, b = (np.array([noise(A, f_max, s)(ti) for ti in t[:50]]) for s in (0, 7))
    assert not np.allclose(a, b)


def test_sweep_runs_linearly_from_its_start_to_its_end_frequency():
    f0, f1, d = 2.0, 40.0, 5.0
    s = sweep(1.0, f0, f1, 0.0, d)
    t = np.arange(0, d, 1e-5)
    x = np.array([s(ti) for ti in t])
    up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0))  # upward zero crossings: one per period
    inst_f = 1.0 / np.diff(t[up])
    mid = 0.5 * (t[up][1:] + t[up][:-1])
    np.testing.assert_allclose(inst_f, f0 + (f1 - f0) * mid / d, rtol=2e-3)
    assert s(d) == 0.0 and s(-1e-9) == 0.0  # outside its window


def _measured(result, a, frequencies):
    """The sampled frequency response from a run that starts and ends at rest: the ratio of the DTFTs of the
    tip displacement and of the held base acceleration at each frequency."""
    t = result["time"]
    e = np.exp(-2j * np.pi * np.outer(frequencies, t))
    return (e @ result["tip_displacement"]) / (e @ a)


@pytest.mark.parametrize("element, closed", [pytest.param(2, False, marks=pytest.mark.slow), (2, True),
                                             pytest.param(4, False, marks=pytest.mark.slow)])
def test_transmissibility_equals_a_swept_sine_cosimulation_at_the_resonances(tmp_path, element, closed):
    """A swept sine of the base acceleration (0.5 -> 100 Hz in 60 s, then the ring-down) through the FMUs,
    from rest: at each of the first three resonances the measured response is the state space's to 1 %.
    (Element 4's closed loop with the balanced design is left out: its first mode is barely damped, 17 dB above
    the open loop's, and would need a ring-down of many minutes.)"""
    settings = ControllerSettings()
    cfg = reference_config(element)
    fmus = matched_fmus(cfg, settings, tmp_path)
    comp = design_law("pole_placement", cfg, settings) if closed else None
    T = settings.sample_period
    freqs = [f for f, _ in resonance_peaks(cfg, T, comp)]
    base = sweep(0.02, 0.5, 100.0, 0.0, 60.0)
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"] if closed else False) as cs:
        # the ring-down to 1e-3 of the response: open loop, mode 1 decays at 0.020 1/s (element 4) and 0.045 1/s
        r = cs.run(70.0 if closed else 400.0, T, {**cfg.to_parameters(), "initial_tip_displacement": 0.0},
                   None, base_acceleration=base)
    assert np.abs(r["actuator_voltage"]).max() < settings.voltage_limit  # unsaturated: the linear response
    a = np.array([base(t) for t in r["time"]])
    measured = _measured(r, a, freqs)
    predicted = transmissibility(cfg, freqs, T, comp)
    np.testing.assert_allclose(np.abs(measured), np.abs(predicted), rtol=0.01)


def test_cli_simulate_takes_a_base_excitation(fmus, tmp_path):
    import subprocess
    import sys

    spec = "sweep:amplitude=0.5,frequency=1,frequency_end=50,duration=1"
    r = subprocess.run([sys.executable, "-m", "smartbeam.cli", "simulate", "--open-loop", "--stop-time", "1",
                        "--fmu-dir", str(fmus["SmartBeam"].parent), "--out", str(tmp_path),
                        "--base-acceleration", spec], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "base_acceleration (signal)" in r.stdout
    (csv,) = tmp_path.glob("open_loop_element2__base_acceleration=sweep*.csv")
    from smartbeam.cosim.master import read_results_csv

    res = read_results_csv(csv)
    # the tip moves away from the release by the base's motion: not the free response
    with CoSimulation(fmus["SmartBeam"], False) as cs:
        free = cs.run(1.0, 1e-3)
    assert np.abs(res["tip_displacement"] - free["tip_displacement"]).max() > 1e-4
