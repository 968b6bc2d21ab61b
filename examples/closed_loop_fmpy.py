"""The reference closed loop: SmartBeam.fmu + AvcController.fmu co-simulated by FMPy.

    python examples/closed_loop_fmpy.py
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import numpy as np  # noqa: E402  (numpy, scipy, control before the FMUs: smartbeam.cosim.master imports them)

from smartbeam.design.analysis import settling_time  # noqa: E402
from smartbeam.cosim.master import CoSimulation  # noqa: E402
from _common import fmu_paths, save, tip_axes  # noqa: E402


def run(show_plot=False, fmu_dir=None, out_dir=None):
    fmus = fmu_paths(fmu_dir)
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        closed = cs.run(stop_time=10.0, step_size=1e-3)
        opened = cs.run(stop_time=10.0, step_size=1e-3, controller_parameters={"enabled": False})
    t_cl = settling_time(closed["time"], closed["tip_displacement"], 0.01)
    print(f"closed loop: 2 % settling time {t_cl:.3f} s, peak actuator voltage "
          f"{np.abs(closed['actuator_voltage']).max():.1f} V")
    if show_plot:
        fig, ax = tip_axes()
        ax.plot(opened["time"], 1e3 * opened["tip_displacement"], color="0.6", lw=0.6, label="controller disabled")
        ax.plot(closed["time"], 1e3 * closed["tip_displacement"], label="closed loop")
        ax.legend()
        print("figure:", save(fig, "example_closed_loop.png", out_dir))
    return closed


if __name__ == "__main__":
    run(show_plot=True)
