"""Bounds of every number a user or host can give, from physics and from cost (standard library only).

Kept apart from :mod:`.config` so that the controller FMU checks its values
without importing the beam's configuration classes.
"""
from __future__ import annotations

__all__ = ["BOUNDS", "N_ELEMENTS_MAX", "DESIGN_ELEMENTS_MAX", "DIRECT_GAIN_MAX"]

#: Largest mesh. Cost: the FMU assembles dense (2n)×(2n) matrices and solves a dense
#: symmetric eigenproblem at initialisation: 1000 elements are 2000 DOFs, 32 MB per
#: matrix and a few seconds of set-up; 2³¹ elements would exhaust any machine.
N_ELEMENTS_MAX = 1000

#: Largest mesh a controller build designs for. Every design is checked against the full plant's
#: closed-loop eigenvalues (dense, O(n³) in the 4n states, about ten eigenproblems per build): measured
#: with ``benchmarks/bench_build.py``, 256 elements build in about a minute on 2 cores, and 512 had not
#: finished after 20 minutes on a loaded machine (8x the work). The beam FMU alone takes up to N_ELEMENTS_MAX.
DESIGN_ELEMENTS_MAX = 256

#: Largest gain ``|g|`` of the controller's direct output feedback mode: beyond it any sensor noise
#: saturates the command (the run-time parameter ``direct_gain``, which no configuration carries).
DIRECT_GAIN_MAX = 1e12

#: (owner, field) -> (lowest, highest, reason) for every bounded number (closed intervals).
#: The owner of a run-time FMU parameter that no configuration class carries is its FMU's name.
BOUNDS: dict[tuple[str, str], tuple[float, float, str]] = {
    ("Mesh", "n_elements"): (1, N_ELEMENTS_MAX, "cost: dense matrices of (2n)^2 values and an O(n^3) "
                             "eigenproblem at set-up"),
    ("BeamProperties", "length"): (1e-4, 1e3, "a beam from 0.1 mm to 1 km"),
    ("BeamProperties", "width"): (1e-6, 10.0, "from 1 µm to 10 m"),
    ("BeamProperties", "thickness"): (1e-7, 1.0, "from 0.1 µm to 1 m"),
    ("BeamProperties", "youngs_modulus"): (1e3, 1e13, "from soft elastomers (1e3 Pa) to beyond diamond (1.2e12 Pa)"),
    ("BeamProperties", "density"): (1.0, 1e5, "from foams (1 kg/m3) to beyond osmium (2.26e4 kg/m3)"),
    ("PiezoPatch", "start"): (0.0, 1e3, "from the clamp, within the beam"),
    ("PiezoPatch", "length"): (1e-7, 1e3, "at least one element, within the beam"),
    ("PiezoPatch", "thickness"): (1e-7, 1.0, "from 0.1 µm to 1 m"),
    ("PiezoPatch", "youngs_modulus"): (1e3, 1e13, "from soft polymers to beyond diamond"),
    ("PiezoPatch", "density"): (1.0, 1e5, "from foams to beyond osmium"),
    ("PiezoPatch", "d31"): (-1e-6, 1e-6, "|d31| <= 1e-6 m/V (PZT: ~1e-10 m/V)"),
    ("PiezoPatch", "e31"): (-1e4, 1e4, "|e31| <= 1e4 (PZT: ~10 C/m2)"),
    ("PiezoPatch", "signal_gain"): (-1e9, 1e9, "|G_c| <= 1e9"),
    ("Damping", "alpha"): (0.0, 1e6, "0 to 1e6 1/s (mass-proportional damping)"),
    ("Damping", "beta"): (0.0, 1.0, "0 to 1 s (stiffness-proportional damping; the reference is 1e-4 s)"),
    ("Experiment", "initial_tip_displacement"): (-1e3, 1e3, "|w0| <= 1 km (a linear model: keep it small "
                                                 "against the beam length)"),
    ("Experiment", "stop_time"): (1e-9, 1e9, "from 1 ns to 1e9 s"),
    ("ControllerSettings", "sample_period"): (1e-6, 10.0, "from 1 µs (1 MHz) to 10 s: a shorter period "
                                              "makes every simulated second cost millions of samples"),
    ("ControllerSettings", "voltage_limit"): (1e-6, 1e5, "from 1 µV to 100 kV"),
    ("ControllerSettings", "observer_speed"): (1.0, 1e3, "an observer faster than the regulator"),
    ("AvcController", "direct_gain"): (-DIRECT_GAIN_MAX, DIRECT_GAIN_MAX,
                                       "beyond it any sensor noise saturates the command"),
    ("ControllerSettings", "lqg_state_weight"): (1e-12, 1e12, "a weight of the modal energy"),
    ("ControllerSettings", "lqg_input_weight"): (1e-12, 1e12, "a weight of (u/V_max)^2"),
    ("ControllerSettings", "lqg_process_noise"): (1e-12, 1e3, "a fraction of the release's modal amplitude"),
    ("ControllerSettings", "lqg_sensor_noise"): (1e-12, 1e3, "a fraction of the release's peak sensor voltage"),
    ("TipForce", "amplitude"): (-1e6, 1e6, "|A| <= 1 MN"),
    ("TipForce", "frequency"): (0.0, 1e6, "0 (a constant force) to 1 MHz"),
    ("TipForce", "start_time"): (-1e9, 1e9, "within the FMUs' times, |t| <= 1e9 s"),
    ("TipForce", "duration"): (0.0, 1e9, "up to 1e9 s (the default: for good)"),
    ("TipForce", "frequency_end"): (0.0, 1e6, "0 to 1 MHz"),
    ("TipForce", "seed"): (0, 2**31 - 1, "a 31-bit seed"),
    ("BaseExcitation", "amplitude"): (-1e6, 1e6, "|A| <= 1e6 m/s2 (1e5 g)"),
    ("BaseExcitation", "frequency"): (0.0, 1e6, "0 (a constant acceleration) to 1 MHz"),
    ("BaseExcitation", "start_time"): (-1e9, 1e9, "within the FMUs' times, |t| <= 1e9 s"),
    ("BaseExcitation", "duration"): (0.0, 1e9, "up to 1e9 s (the default: for good)"),
    ("BaseExcitation", "frequency_end"): (0.0, 1e6, "0 to 1 MHz"),
    ("BaseExcitation", "seed"): (0, 2**31 - 1, "a 31-bit seed"),
    ("Support", "support_mass"): (1e-9, 1e9, "from 1 µg to 1e6 t"),
    ("Support", "support_stiffness"): (0.0, 1e15, "0 (a free mass) to 1e15 N/m"),
    ("Support", "support_damping"): (0.0, 1e12, "0 to 1e12 N s/m"),
    ("Support", "attached_mass"): (0.0, 1e9, "0 to 1e6 t (the bodies' clamp_mass, added to the support's)"),
}
