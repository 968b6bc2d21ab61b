"""Null FMUs for the FMI-floor benchmark: the beam's and the controller's interfaces, doing nothing."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class NullBeam(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in ("actuator_voltage", "tip_force"):
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        for name in ("tip_displacement", "tip_velocity", "sensor_voltage"):
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.output, variability=Fmi2Variability.continuous))

    def do_step(self, current_time, step_size):
        return True
