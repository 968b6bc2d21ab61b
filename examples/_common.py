"""Helpers shared by the examples: where the FMUs are, and saving a figure."""
from pathlib import Path


def fmu_paths(fmu_dir=None):
    """SmartBeam.fmu and AvcController.fmu in ``fmu_dir`` (default build/fmus, built there if missing)."""
    from smartbeam.runtime.config import ControllerSettings
    from smartbeam.studies.report import ensure_fmus

    return ensure_fmus(Path(fmu_dir or "build/fmus"), 2, ControllerSettings(), verbose=False)


def tip_axes():
    """A figure and axes for tip-displacement traces [mm] over time [s] (Agg backend: no window)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    ax.set(xlabel="time [s]", ylabel="tip displacement [mm]")
    return fig, ax


def save(fig, name, out_dir=None):
    out = Path(out_dir or "results")
    out.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out / name, dpi=100)
    return out / name
