"""The slaves of ``TipForce.fmu`` and ``BaseExcitation.fmu``: signal sources (a tip force, a base acceleration).

Inside the window ``t0 <= t < t0 + d`` (else 0), with ``τ = t − t0``, by ``signal``:

* ``burst``: ``A sin(2π f τ)`` (``A`` for ``f = 0``);
* ``sweep``: a linear swept sine ``A sin(2π (f τ + (f_end − f) τ² / (2 d)))``, from ``f`` at ``t0`` to
  ``f_end`` at ``t0 + d``;
* ``noise``: band-limited noise of RMS ``A``, a random-phase multisine
  ``A √(2/N) Σ_k sin(2π k f τ / N + φ_k)`` over ``N`` = :data:`NOISE_LINES` lines up to ``f``, the phases
  from ``seed`` (splitmix64, the same numbers in both kinds of FMU): flat up to ``f``, nothing above it,
  periodic with period ``N / f``, and any time can be evaluated.

Each is evaluated at the communication points and meant to be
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

from .interface import INTERFACES
from .slave import SafeSlave

__all__ = ["SourceSlave", "BaseExcitationSlave", "burst", "sweep", "noise", "signal", "noise_phases", "NOISE_LINES",
           "SIGNALS"]

#: model -> name -> parameter: the bounded parameters (smartbeam.runtime.bounds, as the C source's)
_BOUNDED = {model: {v.name: v for v in INTERFACES[model] if v.causality == "parameter" and v.bounds is not None}
            for model in ("TipForce", "BaseExcitation")}
#: The signals, in the order of the ``signal`` parameter's values 1, 2, 3.
SIGNALS = ("burst", "sweep", "noise")
#: The noise's lines: ``k f / N`` for ``k = 1 .. N``.
NOISE_LINES = 64
_MASK = (1 << 64) - 1


def noise_phases(seed: int) -> list[float]:
    """The noise's phases ``φ_k = 2π u_k`` [rad], ``u_k`` from splitmix64 started at ``seed`` (53-bit fractions).

    Parameters
    ----------
    seed : int
        Any integer in ``[0, 2^31 - 1]``.

    Returns
    -------
    list of float
        :data:`NOISE_LINES` phases.
    """
    state, out = seed & _MASK, []
    for _ in range(NOISE_LINES):
        state = (state + 0x9E3779B97F4A7C15) & _MASK
        z = state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & _MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & _MASK
        z ^= z >> 31
        out.append(2.0 * math.pi * ((z >> 11) * (1.0 / 9007199254740992.0)))
    return out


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


def sweep(amplitude: float, frequency: float, frequency_end: float, start_time: float = 0.0,
          duration: float = 1.0):
    """The linear swept sine from ``frequency`` to ``frequency_end`` over the window (module docstring).

    Parameters
    ----------
    amplitude : float
        ``A``.
    frequency, frequency_end : float
        [Hz] at the window's start and end.
    start_time, duration : float, optional
        The window [s].

    Returns
    -------
    callable
        ``f(t: float) -> float``.
    """
    rate = (frequency_end - frequency) / (2.0 * duration) if duration > 0.0 else 0.0

    def f(t: float) -> float:
        if not start_time <= t < start_time + duration:
            return 0.0
        tau = t - start_time
        return amplitude * math.sin(2.0 * math.pi * (frequency * tau + rate * tau * tau))
    return f


def noise(amplitude: float, frequency: float, seed: int = 0, start_time: float = 0.0, duration: float = 1e9):
    """Band-limited noise of RMS ``amplitude`` up to ``frequency`` (module docstring).

    Parameters
    ----------
    amplitude : float
        The RMS ``A``.
    frequency : float
        The band's upper edge ``f`` [Hz].
    seed : int, optional
        The phases' seed.
    start_time, duration : float, optional
        The window [s].

    Returns
    -------
    callable
        ``f(t: float) -> float``.
    """
    phases = noise_phases(seed)
    scale = amplitude * math.sqrt(2.0 / NOISE_LINES)
    w = [2.0 * math.pi * frequency * (k + 1) / NOISE_LINES for k in range(NOISE_LINES)]

    def f(t: float) -> float:
        if not start_time <= t < start_time + duration:
            return 0.0
        tau = t - start_time
        total = 0.0
        for wk, pk in zip(w, phases):
            total += math.sin(wk * tau + pk)
        return scale * total
    return f


def signal(kind: str = "burst", amplitude: float = 0.0, frequency: float = 0.0, start_time: float = 0.0,
           duration: float = 1e9, frequency_end: float = 0.0, seed: int = 0):
    """The source's signal ``kind`` (:data:`SIGNALS`) as a function of time, as the FMUs compute it.

    Parameters
    ----------
    kind : str
        ``burst``, ``sweep`` or ``noise``.
    amplitude, frequency, start_time, duration, frequency_end, seed
        The sources' parameters (module docstring).

    Returns
    -------
    callable
        ``f(t: float) -> float``.

    Raises
    ------
    ValueError
        If ``kind`` is none of :data:`SIGNALS`.
    """
    if kind == "burst":
        return burst(amplitude, frequency, start_time, duration)
    if kind == "sweep":
        return sweep(amplitude, frequency, frequency_end, start_time, duration)
    if kind == "noise":
        return noise(amplitude, frequency, int(seed), start_time, duration)
    raise ValueError(f"signal = {kind!r} is invalid: must be one of {', '.join(SIGNALS)}")


class SourceSlave(SafeSlave):
    """The slave of ``TipForce.fmu`` (see the module docstring); :class:`BaseExcitationSlave` is the same with
    the output ``base_acceleration``.

    Parameters
    ----------
    **kwargs
        Passed to pythonfmu's ``Fmi2Slave`` (``instance_name``, ``resources``, ...).
    """
    MODEL = "TipForce"
    OUTPUT = "tip_force"
    description = "Tip-force disturbance: a sine burst, a swept sine or band-limited noise over a time window"

    def _apply_parameter(self, name, value):
        var = _BOUNDED[self.MODEL].get(name)
        if var is not None:  # (the choice is checked by the base)
            var.check_bounds(value)

    def _signal(self):
        p = self._params
        return signal(p["signal"], p["amplitude"], p["frequency"], p["start_time"], p["duration"],
                      p["frequency_end"], p["seed"])

    def _parameters_changed(self):
        if self._mode == "initialization" and all(k in self._params for k in _BOUNDED[self.MODEL]):
            self._values[self.OUTPUT] = self._signal()(self._time)

    def _initialize(self):
        self._f = self._signal()
        self._grid = (self._time, None, 0)  # (t_s, h, n): the points are t_s + n h
        self._values[self.OUTPUT] = self._f(self._time)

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
            self._values[self.OUTPUT] = force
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


class BaseExcitationSlave(SourceSlave):
    """The slave of ``BaseExcitation.fmu``: the sources' signals as a base acceleration [m/s²] (a shaker's table,
    to the beam's ``base_acceleration``).

    Parameters
    ----------
    **kwargs
        Passed to pythonfmu's ``Fmi2Slave`` (``instance_name``, ``resources``, ...).
    """
    MODEL = "BaseExcitation"
    OUTPUT = "base_acceleration"
    description = "Base excitation: a sine burst, a swept sine or band-limited noise of the clamp's acceleration"
