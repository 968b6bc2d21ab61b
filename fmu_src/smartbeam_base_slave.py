"""BaseExcitation.fmu: the signal sources as a base acceleration (a shaker table).

A template: the build writes one copy of this file into each FMU, under a
module name of that build's own, with ``smartbeam.runtime`` replaced by the
FMU's private copy of the runtime package.
"""
from smartbeam.runtime.source import BaseExcitationSlave


class BaseExcitation(BaseExcitationSlave):
    """The source: output base_acceleration."""

    def __init__(self, **kwargs):
        # A function of this module: it holds a reference to the module's globals, which pythonfmu
        # 0.7.0's instantiation releases once too often (a module whose dict nothing else holds
        # is freed under it, and the next instance crashes the host).
        super().__init__(**kwargs)
