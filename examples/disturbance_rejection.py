"""Disturbance rejection: the beam at rest, hit by a tip-force pulse, with and without control.

    python examples/disturbance_rejection.py
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import numpy as np  # noqa: E402

from smartbeam.cosim.master import CoSimulation  # noqa: E402
from _common import fmu_paths, save, tip_axes  # noqa: E402

PULSE = (0.5, 0.55, 0.05)  # start [s], end [s], force [N]


def pulse(t):
    return PULSE[2] if PULSE[0] <= t < PULSE[1] else 0.0


def run(show_plot=False, fmu_dir=None, out_dir=None):
    fmus = fmu_paths(fmu_dir)
    rest = {"initial_tip_displacement": 0.0}
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        closed = cs.run(5.0, 1e-3, plant_parameters=rest, tip_force=pulse)
        opened = cs.run(5.0, 1e-3, plant_parameters=rest, controller_parameters={"enabled": False}, tip_force=pulse)
    late = closed["time"] > 3.0
    print(f"tip amplitude after 3 s: open loop {np.abs(opened['tip_displacement'][late]).max() * 1e3:.3f} mm, "
          f"closed loop {np.abs(closed['tip_displacement'][late]).max() * 1e3:.3f} mm")
    if show_plot:
        fig, ax = tip_axes()
        ax.plot(opened["time"], 1e3 * opened["tip_displacement"], color="0.6", lw=0.6, label="uncontrolled")
        ax.plot(closed["time"], 1e3 * closed["tip_displacement"], label="controlled")
        ax.axvspan(PULSE[0], PULSE[1], color="C1", alpha=0.3, label=f"{PULSE[2]} N tip-force pulse")
        ax.legend()
        print("figure:", save(fig, "example_disturbance.png", out_dir))
    return opened, closed


if __name__ == "__main__":
    run(show_plot=True)
