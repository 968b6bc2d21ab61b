"""Null controller FMU for the FMI-floor benchmark."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class NullController(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.sensor_voltage = 0.0
        self.actuator_voltage = 0.0
        self.register_variable(Real("sensor_voltage", causality=Fmi2Causality.input,
                                    variability=Fmi2Variability.continuous))
        self.register_variable(Real("actuator_voltage", causality=Fmi2Causality.output,
                                    variability=Fmi2Variability.discrete))

    def do_step(self, current_time, step_size):
        return True
