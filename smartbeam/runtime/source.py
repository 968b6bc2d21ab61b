"""The slave of ``TipForce.fmu``: a tip-force disturbance source for the closed-loop SSP.

``tip_force(t) = A sin(2π f (t − t0))`` for ``t0 <= t < t0 + d`` (``A`` for
``f = 0``), else 0, evaluated at the communication points and meant to be
held over each step, as the study's master does with its disturbance. Over
steps of one size ``h`` from a point ``t_s``, the points are taken as
``t_s + n h`` (a product, not the master's running sum ``t += h``): a
saturating closed loop turns the last-bit drift of a running sum into
visible differences (0.05 of range in 3 s here). It
lets every SSP engine take the disturbance from a component instead of a
system connector (which libcosim cannot read).
"""
from __future__ import annotations

import math

from .interface import SOURCE
from .slave import SafeSlave

__all__ = ["SourceSlave", "burst"]

#: name -> (min, max, unit, reason): the parameters' bounds (smartbeam.runtime.bounds, as the C source's)
_LIMITS = {v.name: (*v.bounds[:2], v.unit, v.bounds[2]) for v in SOURCE if v.causality == "parameter"
           and v.bounds is not None}


def burst(amplitude: float, frequency: float = 0.0, start_time: float = 0.0, duration: float = 1e9):
    """The source's signal as a function of time (the same arithmetic as the FMU).

    Parameters
    ----------
    amplitude : float
        [N].
    frequency : float, optional
        [Hz]; 0 (the default) gives a constant force.
    start_time : float, optional
        [s].
    duration : float, optional
        [s]: the force is zero outside ``[start_time, start_time + duration)``.

    Returns
    -------
    callable
        ``f(t: float) -> float``, the force [N] at time ``t`` [s].
    """
    def f(t: float) -> float:
        if not start_time <= t < start_time + duration:
            return 0.0
        if frequency == 0.0:
            return float(amplitude)
        return amplitude * math.sin(2.0 * math.pi * frequency * (t - start_time))
    return f


class SourceSlave(SafeSlave):
    """The slave of ``TipForce.fmu`` (see the module docstring).

    Parameters
    ----------
    **kwargs
        Passed to pythonfmu's ``Fmi2Slave`` (``instance_name``, ``resources``, ...).
    """
    MODEL = "TipForce"
    description = "Tip-force disturbance: a sine burst or a constant force over a time window"

    def _apply_parameter(self, name, value):
        lo, hi, unit, why = _LIMITS[name]
        if not (math.isfinite(value) and lo <= value <= hi):
            raise ValueError(f"parameter {name} = {value!r} is invalid: must lie in [{lo:g}, {hi:g}] {unit} ({why})")

    def _signal(self):
        p = self._params
        return burst(p["amplitude"], p["frequency"], p["start_time"], p["duration"])

    def _parameters_changed(self):
        if self._mode == "initialization" and all(k in self._params for k in _LIMITS):
            self._values["tip_force"] = self._signal()(self._time)

    def _initialize(self):
        self._f = self._signal()
        self._grid = (self._time, None, 0)  # (t_s, h, n): the points are t_s + n h
        self._values["tip_force"] = self._f(self._time)

    def do_step(self, current_time, step_size):
        try:
            msg = self._check_step(current_time, step_size)
            if msg is not None:
                self._error(f"step refused, state kept at t = {self._time!r} s: {msg}")
                return False
            ts, h, n = self._grid
            if step_size != h:
                ts, h, n = current_time, step_size, 0
            force = self._f(ts + (n + 1) * h)  # first: nothing changes if it fails
            self._grid = (ts, h, n + 1)
            self._time = current_time + step_size
            self._values["tip_force"] = force
            return True
        except Exception as exc:  # noqa: BLE001 - never into pythonfmu
            return self._step_failed(exc)

    def _save(self):
        grid = getattr(self, "_grid", None)
        return {"grid": None if grid is None else list(grid)}

    def _restore(self, state):
        for name, value in state["params"].items():
            self._apply_parameter(name, value)
        grid = state.get("grid")
        if grid is None and self._stepping(state):
            raise ValueError("the state's time grid is null, but the state is of an initialised source in step mode "
                             "(it would leave an instance that cannot step)")

        def number(g):
            return isinstance(g, (int, float)) and not isinstance(g, bool) and math.isfinite(g)

        if grid is not None and not (
                isinstance(grid, list) and len(grid) == 3 and number(grid[0])
                and isinstance(grid[2], int) and not isinstance(grid[2], bool) and grid[2] >= 0
                and ((grid[1] is None and grid[2] == 0) or (number(grid[1]) and grid[1] > 0))):
            raise ValueError("the state's time grid is invalid")

        def commit():
            self._f = self._signal()
            self._grid = None if grid is None else tuple(grid)
        return commit
