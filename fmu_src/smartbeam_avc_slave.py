"""AvcController.fmu: the digital active-vibration controller as an FMI 2.0 CS slave.

A template: the build writes one copy of this file into each FMU, under a
module name of that build's own, with ``smartbeam.runtime`` replaced by the
FMU's private copy of the runtime package. The design it runs was made at
build time and travels in the FMU's ``resources/build.json``.
"""
from smartbeam.runtime.controller import ControllerSlave


class AvcController(ControllerSlave):
    """The controller: input sensor_voltage; output actuator_voltage."""

    def __init__(self, **kwargs):
        # A function of this module: it holds a reference to the module's globals, which pythonfmu
        # 0.7.0's instantiation releases once too often (a module whose dict nothing else holds
        # is freed under it, and the next instance crashes the host).
        super().__init__(**kwargs)
