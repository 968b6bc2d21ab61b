"""smartbeam: a smart flexible cantilever beam with piezoelectric sensor/actuator
and its active vibration controller, as a library and as two FMI 2.0
Co-Simulation FMUs.

The package import is light (numpy and scipy are loaded by the submodules that
need them; python-control only where reduction and design need it).
"""
from .config import ControllerSettings, SmartBeamConfig, reference_config, PRESETS

__version__ = "0.1.0"

__all__ = [
    "SmartBeamConfig",
    "ControllerSettings",
    "reference_config",
    "PRESETS",
    "__version__",
]
