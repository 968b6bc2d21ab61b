"""The same closed loop in three engines: SmartBeamAVC.ssp in libcosim and in
FMPy's simulate_ssp, and the container FMU SmartBeamAVC.fmu in FMPy, against
our FMPy master; prints each engine's largest deviation and plots the runs.

    python examples/ssp_engines.py
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import numpy as np  # noqa: E402

from smartbeam.cosim.master import CoSimulation  # noqa: E402  (imports numpy, scipy, control before the FMUs)
from smartbeam.cosim.engines import run_container, run_fmpy_ssp, run_libcosim  # noqa: E402
from _common import fmu_paths, save, tip_axes  # noqa: E402


def run(show_plot=False, fmu_dir=None, out_dir=None, stop_time=10.0, step=1e-3):
    fmus = fmu_paths(fmu_dir)
    d = Path(fmus["SmartBeam"]).parent
    ssp, container = d / "SmartBeamAVC.ssp", d / "SmartBeamAVC.fmu"
    if not ssp.is_file() or not container.is_file():
        from smartbeam.runtime.config import ControllerSettings, SmartBeamConfig
        from smartbeam.export.pythonfmus import build_fmus

        built = build_fmus(d, SmartBeamConfig(), ControllerSettings(), verbose=False, container=True)
        ssp, container = built["ssp"], built["container"]
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        ours = cs.run(stop_time, step)
    import importlib.util

    runs = {}
    if importlib.util.find_spec("libcosimpy") is not None:  # no release of it for every Python
        runs["libcosim (SSP)"] = run_libcosim(stop_time, step, ssp=ssp)
    else:
        print("libcosimpy is not installed: libcosim left out")
    runs["FMPy simulate_ssp"] = run_fmpy_ssp(ssp, stop_time, step)
    runs["FMPy container FMU"] = run_container(container, stop_time, step)
    for name, r in runs.items():
        idx = np.rint(r["time"] / step).astype(int)
        dev = np.abs(r["tip_displacement"] - ours["tip_displacement"][idx]).max()
        print(f"{name:>20}: {len(r)} rows, max |w_tip - ours| = {dev:.2e} m")
    if show_plot:
        fig, ax = tip_axes()
        ax.plot(ours["time"], 1e3 * ours["tip_displacement"], lw=2.5, color="0.8", label="our FMPy master")
        for (name, r), ls in zip(runs.items(), ["-", "--", ":"]):
            ax.plot(r["time"], 1e3 * r["tip_displacement"], ls, lw=0.8, label=name)
        ax.set(xlim=(0, min(stop_time, 3.0)), title="Closed loop, reference case: one system, four engines")
        ax.legend()
        print("figure:", save(fig, "example_ssp_engines.png", out_dir))
    return runs


if __name__ == "__main__":
    run(show_plot=True)
