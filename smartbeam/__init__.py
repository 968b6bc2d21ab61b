"""smartbeam: a smart flexible cantilever beam with piezoelectric sensor/actuator
and its active vibration controller, as a library and as two FMI 2.0
Co-Simulation FMUs.

Layout:

* :mod:`smartbeam.runtime` -- the FMU runtime core (numpy only): configuration,
  FEM, modal model, exact stepping, the controller's run-time step, the FMU
  slaves and their one interface description. This, and only this, is what
  an FMU bundles.
* :mod:`smartbeam.design` -- host-side modelling and design (scipy,
  python-control): reduction, pole placement, the monolithic reference run.
* :mod:`smartbeam.export` -- building the FMUs: pythonfmu and standalone C
  FMUs, build records, SSP, container.
* :mod:`smartbeam.cosim` -- running them: the FMPy master, other engines.
* :mod:`smartbeam.studies` -- the report, the regression, design sweeps.
* :mod:`smartbeam.cli` -- the command line (argparse only).

Each layer imports only from the layers listed before it.
"""
from .runtime.config import PRESETS, ControllerSettings, SmartBeamConfig, reference_config

__version__ = "0.2.0"

__all__ = [
    "SmartBeamConfig",
    "ControllerSettings",
    "reference_config",
    "PRESETS",
    "__version__",
]
