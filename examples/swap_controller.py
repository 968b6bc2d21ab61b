"""Swap the controller: the observer design against direct output feedback u = -g V_s.

The direct mode is a parameter of the same AvcController.fmu; any other
controller FMU with an input for the sensor voltage and an output for the
actuator voltage can be wired the same way (``Wiring`` in smartbeam.cosim.master).

    python examples/swap_controller.py
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import numpy as np  # noqa: E402

from smartbeam.design.analysis import integrated_squared  # noqa: E402
from smartbeam.cosim.master import CoSimulation  # noqa: E402
from _common import fmu_paths, save, tip_axes  # noqa: E402


def run(show_plot=False, fmu_dir=None, out_dir=None, gain=1e7):
    fmus = fmu_paths(fmu_dir)
    results = {}
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        results["observer"] = cs.run(10.0, 1e-3)
        results["direct"] = cs.run(10.0, 1e-3, controller_parameters={"control_law": "direct", "direct_gain": gain})
        results["off"] = cs.run(10.0, 1e-3, controller_parameters={"enabled": False})
    for name, r in results.items():
        print(f"{name:>8}: integral of w_tip^2 over 10 s = "
              f"{integrated_squared(r['time'], r['tip_displacement']):.3e} m^2 s,"
              f" peak |u| = {np.abs(r['actuator_voltage']).max():.1f} V")
    if show_plot:
        fig, ax = tip_axes()
        for name, r in results.items():
            ax.plot(r["time"], 1e3 * r["tip_displacement"], lw=0.7, label=name)
        ax.legend()
        print("figure:", save(fig, "example_swap_controller.png", out_dir))
    return results


if __name__ == "__main__":
    run(show_plot=True)
