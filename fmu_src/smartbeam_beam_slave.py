"""SmartBeam.fmu: the smart cantilever beam (plant) as an FMI 2.0 CS slave.

A template: the build writes one copy of this file into each FMU, under a
module name of that build's own, with ``smartbeam.runtime`` replaced by the
FMU's private copy of the runtime package. The physics is there.
"""
from smartbeam.runtime.beam import BeamSlave


class SmartBeam(BeamSlave):
    """The plant: inputs actuator_voltage, tip_force; outputs sensor_voltage, tip_displacement, tip_velocity."""

    def __init__(self, **kwargs):
        # A function of this module: it holds a reference to the module's globals, which pythonfmu
        # 0.7.0's instantiation releases once too often (a module whose dict nothing else holds
        # is freed under it, and the next instance crashes the host).
        super().__init__(**kwargs)
