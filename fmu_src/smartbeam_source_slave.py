"""TipForce.fmu: the tip-force disturbance source of the closed-loop SSP.

A template: the build writes one copy of this file into each FMU, under a
module name of that build's own, with ``smartbeam.runtime`` replaced by the
FMU's private copy of the runtime package.
"""
from smartbeam.runtime.source import SourceSlave


class TipForce(SourceSlave):
    """The source: output tip_force."""

    def __init__(self, **kwargs):
        # A function of this module: it holds a reference to the module's globals, which pythonfmu
        # 0.7.0's instantiation releases once too often (a module whose dict nothing else holds
        # is freed under it, and the next instance crashes the host).
        super().__init__(**kwargs)
