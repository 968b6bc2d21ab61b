"""The slave of ``AvcController.fmu``: the digital active-vibration controller.

The designs (reduced models; pole placement with an observer, LQG and PPF,
each checked against the full plant) are made at build time and carried in
``resources/build.json``; at initialisation the FMU only loads one (numpy
only): ``control_law`` and ``reduction_method`` choose it, and a design whose
closed loop with the full plant is unstable is refused; ``voltage_limit``,
``enabled`` and ``direct_gain`` are applied at run time; ``sample_period``,
``target_damping_ratio`` and ``observer_speed`` are the design's and fixed
by the build (any other value is refused: rebuild with the new settings).

Samples fall at multiples of ``sample_period`` T; an instant counts as a
sample instant within the communication points' relative tolerance
(``TIME_RTOL``, in units of T). A communication step runs the samples in
``[t, t + h)`` with the input held at its value at t, and is

* accepted if it ends before the next sample instant after t (it runs at
  most the sample at t and otherwise holds the command: any length, e.g. a
  fraction of T, or the 1e-13 s last step of a master that sums t += h and
  clips at the stop time);
* accepted if it ends on a sample instant (whatever it passes: a multiple
  of T runs that many samples with the input held, at the cost of the
  transient, not of the number of samples:
  :meth:`~.laws.ObserverCompensator.run`);
* refused (fmi2Discard, the state kept) if it passes a sample instant and
  ends off the grid: its step size does not fit the sample period, and
  accepting it would take every later sample from an input up to h old,
  silently. Ending on the grid after passing samples is the deliberate long
  step; ending off it is a mismatched grid.

A step shorter than the tolerance at a sample instant is of no length: its
start and end are that instant, it holds the command, and the sample is
taken by the step that leaves the instant.
"""
from __future__ import annotations

import math

import numpy as np

from .bounds import DIRECT_GAIN_MAX
from .interface import PAIR_NAME, per_pair_names
from .laws import DirectFeedback, ObserverCompensator, saturate, saturate_all
from .config import SmartBeamConfig
from .model import modal_model
from .plant import DiscretePlant, direct_feedback_radius
from .slave import STEP_FRACTION, STEP_MAX, TIME_RTOL, SafeSlave

__all__ = ["ControllerSlave", "DIRECT_GAIN_MAX"]


def _sample_tol(e: float) -> float:
    """The tolerance of a time ``e`` (in sample periods) being a sample instant: the time check's relative
    TIME_RTOL, but never more than STEP_FRACTION of a sample (beyond ~5e8 samples the relative one would
    reach half a sample and put samples in the wrong step)."""
    tol = TIME_RTOL * max(1.0, abs(e))
    return tol if tol < STEP_FRACTION else STEP_FRACTION


def _plain(u):
    """A command as JSON takes it: a float, or a list of one per pair."""
    return u.tolist() if isinstance(u, np.ndarray) else float(u)


def _dropped_warning(law: str, method: str, dropped) -> str:
    modes = ", ".join(str(m) for m in dropped)
    return (f"control_law = {law} with reduction_method = {method}: the design model drops mode(s) {modes} below "
            "the highest it keeps, so the law cannot damp them (it is stable, but may not beat open loop); "
            "reduction_method = modal keeps the lowest modes")


class ControllerSlave(SafeSlave):
    """The slave of ``AvcController.fmu`` (see the module docstring).

    Parameters
    ----------
    **kwargs
        Passed to pythonfmu's ``Fmi2Slave`` (``instance_name``, ``resources``, ...).
    """
    MODEL = "AvcController"
    description = ("Vibration controller of the smart beam: pole placement with an observer, LQG, PPF or direct "
                   "feedback (discrete time, saturated)")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._law = None
        self._law_key = None
        self._last_u = 0.0
        self._on_grid = False
        self._fast_h = None  # the sample period, once initialised (the fast path's step)
        self._enabled = bool(self._params.get("enabled", True))
        # several pairs: a measurement input, a command output and a direct gain per pair (name[k])
        p = self.n_pairs
        self._y_names = per_pair_names("sensor_voltage", p)
        self._u_names = per_pair_names("actuator_voltage", p)
        self._g_names = per_pair_names("direct_gain", p)
        self._zero = 0.0 if p == 1 else np.zeros(p)
        self._last_u = self._zero
        self._direct_plant = None  # several pairs: the full plant of the direct law's stability check
        self._call_gains: dict = {}  # the direct gains of the fmi2SetReal call being applied
        self._restoring = False

    def _safe_set(self, vrs, values, fmi_type):
        if self.n_pairs > 1 and fmi_type == "Real":
            gains = {}
            for vr, value in zip(vrs, values):
                var = self.vars.get(vr)
                if (var is not None and var.name in self._g_names and isinstance(value, (int, float))
                        and math.isfinite(value) and abs(value) <= DIRECT_GAIN_MAX):  # (a bad one is refused alone)
                    gains[var.name] = float(value)
            self._call_gains = gains
        try:
            super()._safe_set(vrs, values, fmi_type)
        finally:
            self._call_gains = {}

    # --- variables ---------------------------------------------------------

    def _measurement(self):
        v = self._values
        return v["sensor_voltage"] if self.n_pairs == 1 else np.array([v[n] for n in self._y_names])

    def _set_command(self, u):
        if self.n_pairs == 1:
            self._values["actuator_voltage"] = u
        else:
            self._values.update(zip(self._u_names, np.broadcast_to(u, (self.n_pairs,)).tolist()))

    def _gains(self, p=None):
        p = self._params if p is None else p
        return p["direct_gain"] if self.n_pairs == 1 else np.array([p[n] for n in self._g_names])

    def _apply_parameter(self, name, value):
        var = self._vars[name]
        build = self._build.get("start_values", {})
        pair = PAIR_NAME.match(name)
        if pair is not None and pair.group(1) == "direct_gain":
            if not (math.isfinite(value) and abs(value) <= DIRECT_GAIN_MAX):
                raise ValueError(f"parameter {name} = {value!r} is invalid: must be a finite number with "
                                 f"|g| <= {DIRECT_GAIN_MAX:g}")
            if self._mode == "step" and self._params.get("control_law") == "direct" and not self._restoring:
                # the gains of one fmi2SetReal call are checked together, with the others' current values
                self._check_direct_gain(self._gains({**self._params, **self._call_gains, name: value}))
            return
        if var.structural:
            if value != build.get(name):
                raise ValueError(
                    f"parameter {name} = {value!r} refused: this FMU's design was made at build time for "
                    f"{name} = {build.get(name)!r} and is fixed (rebuild with `smartbeam build --config FILE` "
                    f"and `{name} = {value!r}` under [controller] for another design)")
        elif name == "voltage_limit":
            var.check_bounds(value)
        elif name == "direct_gain":
            if not (math.isfinite(value) and abs(value) <= DIRECT_GAIN_MAX):
                raise ValueError(f"parameter direct_gain = {value!r} is invalid: must be a finite number with "
                                 f"|g| <= {DIRECT_GAIN_MAX:g}")
            if self._mode == "step" and self._params.get("control_law") == "direct":
                self._check_direct_gain(value)

    def _parameters_changed(self):
        law, p = self._law, self._params
        self._enabled = bool(p.get("enabled", True))
        if law is not None:  # tunable parameters act at once: a lower limit clips the held commands too
            lim = law.voltage_limit = p["voltage_limit"]
            sat = saturate if self.n_pairs == 1 else saturate_all
            law.u = sat(law.u, lim)
            self._last_u = sat(self._last_u, lim)
            if isinstance(law, DirectFeedback):
                law.gain = self._gains()
            if self._mode == "step":  # the command now held: the next sample's at a sample instant
                self._set_command(self._command(law.u if self._on_grid else self._last_u))
        if self._mode == "initialization":
            self._set_command(self._zero)  # every law starts from a zero command

    def _check_direct_gain(self, g):
        """Refuse a direct-feedback gain outside the build's stable interval (the loop with the full plant); with
        several pairs, a gain vector whose loop with the full plant has a pole on or outside the unit circle."""
        if self.n_pairs > 1:
            radius = direct_feedback_radius(self._full_plant(), self._params["sample_period"], g)
            if not radius < 1.0:
                gains = ", ".join(f"{n} = {x!r}" for n, x in zip(self._g_names, np.ravel(g).tolist()))
                raise ValueError(f"{gains} refused for control_law = direct: their loop with the full plant is "
                                 f"unstable (largest pole modulus {radius:.6f} >= 1); the pairs act together, so "
                                 "the gains are checked together")
            return
        lo, hi = (self._build.get("direct_gain_interval") or [None, None])
        lo = -math.inf if lo is None else lo
        hi = math.inf if hi is None else hi
        if not lo < g < hi:
            raise ValueError(f"direct_gain = {g!r} is refused for control_law = direct: its loop with the full plant "
                             f"is unstable; the stable gains are ({lo:.6g}, {hi:.6g}) V/V")

    def _command(self, u):
        return u if self._enabled else self._zero

    def _full_plant(self):
        """The full plant the build designed for (several pairs: the direct law's check needs it)."""
        if self._direct_plant is None:
            config = SmartBeamConfig.from_parameters(self._build["beam_parameters"])
            self._direct_plant = DiscretePlant(modal_model(config))
        return self._direct_plant

    # --- design ------------------------------------------------------------

    def _make_law(self, p=None):
        """A new law for the parameters ``p`` (default the current ones); nothing running is touched."""
        p = self._params if p is None else p
        key = (p["control_law"], p["reduction_method"])
        if p["control_law"] == "direct":
            self._check_direct_gain(self._gains(p))
            law = DirectFeedback(self._gains(p), p["sample_period"], p["voltage_limit"])
        else:
            designs = self._build.get("designs", {})
            if p["reduction_method"] not in designs:
                raise ValueError(f"this FMU carries no design for reduction_method = {p['reduction_method']!r} "
                                 f"(it has {', '.join(designs)})")
            design = designs[p["reduction_method"]]["laws"][p["control_law"]]
            if design.get("compensator") is None:
                raise ValueError(
                    f"control_law = {p['control_law']} with reduction_method = {p['reduction_method']} is refused: "
                    f"it could not be designed for this beam at build time ({design.get('error')}); choose another "
                    "law or reduction_method")
            if not design["stable"]:
                raise ValueError(
                    f"control_law = {p['control_law']} with reduction_method = {p['reduction_method']} is refused: "
                    f"its closed loop with the full plant is unstable (largest pole modulus "
                    f"{design['max_closed_loop_pole']:.6f} >= 1, spillover into modes the design does not model); "
                    "choose another law or reduction_method")
            law = ObserverCompensator.from_design(design["compensator"], voltage_limit=p["voltage_limit"])
        if isinstance(law, DirectFeedback):
            law.gain = self._gains(p)
        return law, key

    def _initialize(self):
        law, key = self._make_law()
        p = self._params
        dropped = self._build.get("designs", {}).get(p["reduction_method"], {}).get("dropped_low_modes")
        if p["control_law"] != "direct" and dropped:
            self._warning(_dropped_warning(p["control_law"], p["reduction_method"], dropped))
        law.reset()
        self._law, self._law_key = law, key
        self._fast_h = self._params["sample_period"]
        self._enabled = bool(self._params["enabled"])
        self._last_u = law.output()
        self._set_command(self._command(self._last_u))
        e = self._time / self._params["sample_period"]
        self._on_grid = abs(e - round(e)) <= _sample_tol(e)

    # --- stepping ----------------------------------------------------------

    def do_step(self, current_time, step_size):
        try:
            # Fast path: one sample period from a sample instant (the usual co-simulation step).
            t = self._time
            if step_size == self._fast_h and self._on_grid and not self._refused and self._mode == "step" \
                    and self.n_pairs == 1:
                tol = 1e-9 * (t if t > 1.0 else 1.0)
                if tol > 1e-3 * step_size:
                    tol = 1e-3 * step_size
                if -tol <= current_time - t <= tol and -STEP_MAX <= t + step_size <= STEP_MAX:
                    law, v = self._law, self._values
                    self._last_u = law.step(v["sensor_voltage"])  # raises before any change
                    v["actuator_voltage"] = law.u if self._enabled else 0.0  # _command, inlined (hot path)
                    self._time = current_time + step_size
                    return True
            return self._step(current_time, step_size)
        except Exception as exc:  # noqa: BLE001 - never into pythonfmu (it would be fmi2Fatal)
            return self._step_failed(exc)

    def _step(self, current_time, step_size):
        T = self._params["sample_period"]
        msg = self._check_step(current_time, step_size)
        if msg is None:
            end = current_time + step_size
            # samples first..stop-1 lie in [t, t + h); sample indices compared with the time check's own
            # relative tolerance (an absolute one would put samples in the wrong step after ~1e4 s of t += h)
            e0, e1 = current_time / T, end / T
            tol0, tol1 = _sample_tol(e0), _sample_tol(e1)
            first = math.ceil(e0 - tol0)
            stop = math.ceil(e1 - tol1)
            at_sample = abs(e1 - round(e1)) <= tol1
            after = first + (abs(e0 - round(e0)) <= tol0)  # the first sample instant after t
            if stop > after and not at_sample:
                msg = (f"communicationStepSize = {step_size!r} s is invalid: from t = {current_time!r} s it "
                       f"passes the sample instant {after * T!r} s and ends off the grid of sample_period = "
                       f"{T!r} s; a step must end before the next sample instant or on one")
        if msg is not None:
            self._error(f"step refused, state kept at t = {self._time!r} s: {msg}")
            return False
        law, y = self._law, self._measurement()
        if stop > first:  # all or nothing: run() leaves the state unchanged when it raises
            self._last_u = law.run(y, stop - first)
        u = law.output() if at_sample else self._last_u
        self._set_command(self._command(u))
        self._time = end
        self._on_grid = at_sample
        return True

    # --- FMU state ---------------------------------------------------------

    def _law_state(self):
        law = self._law
        if law is None:
            return None
        if isinstance(law, DirectFeedback):
            return {"u_next": _plain(law.u_next)}
        return {"x_hat": law.x_hat.tolist(), "u": _plain(law.output())}

    def _set_law_state(self, s):
        if isinstance(self._law, DirectFeedback):
            self._law.u_next = self._as_command(s["u_next"])
        else:
            self._law.set_state(np.array(s["x_hat"], dtype=float), self._as_command(s["u"]))

    def _as_command(self, u):
        return float(u) if self.n_pairs == 1 else np.array(u, dtype=float)

    def _valid_command(self, u, lim) -> bool:
        """Whether a state's command is one finite number within ``lim`` per pair (a number for one pair, a list
        for several)."""
        def ok(x):
            return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) and abs(x) <= lim
        if self.n_pairs == 1:
            return ok(u)
        return isinstance(u, list) and len(u) == self.n_pairs and all(ok(x) for x in u)

    def _save(self):
        return {"law": self._law_state(), "law_key": None if self._law_key is None else list(self._law_key),
                "last_u": _plain(self._last_u), "on_grid": self._on_grid}

    def _restore(self, state):
        params, law_state = state["params"], state.get("law")
        self._restoring = True  # (the state's direct gains are checked together, by _make_law below)
        try:
            for name, value in params.items():
                self._apply_parameter(name, value)  # bounds and the build's structural values
        finally:
            self._restoring = False
        last_u, on_grid = state.get("last_u"), state.get("on_grid")
        if not self._valid_command(last_u, math.inf) or not isinstance(on_grid, bool):
            raise ValueError("the state's last command or sample flag is invalid")
        lim = params["voltage_limit"]
        held = [state["values"].get(n, 0.0) for n in self._u_names]
        if not self._valid_command(last_u, lim) or not all(abs(x) <= lim for x in held):
            raise ValueError(f"the state's commands exceed its voltage_limit = {lim!r} V")
        failed_init = bool({"initialization", "build"} & set(state.get("refused", {})))
        if (law_state is None) != (state["mode"] in ("instantiated", "initialization") or failed_init):
            raise ValueError("the state's control law does not fit its mode (a law exactly when stepping)")
        if law_state is None:
            def commit():
                self._law, self._law_key, self._last_u, self._on_grid = None, None, self._as_command(last_u), on_grid
                self._fast_h, self._enabled = None, bool(params["enabled"])
            return commit
        law, key = self._make_law(params)
        if list(key) != state.get("law_key"):
            raise ValueError("the state's control law is not the one its parameters choose")
        if isinstance(law, DirectFeedback):
            u = law_state.get("u_next") if isinstance(law_state, dict) else None
            if not self._valid_command(u, lim):
                raise ValueError("the state's direct-feedback command is invalid")
        else:
            xh = law_state.get("x_hat") if isinstance(law_state, dict) else None
            u = law_state.get("u") if isinstance(law_state, dict) else None
            if (not isinstance(xh, list) or len(xh) != law.Phi.shape[0]
                    or not all(isinstance(e, (int, float)) and math.isfinite(e) for e in xh)
                    or not self._valid_command(u, lim)):
                raise ValueError("the state's observer state is invalid")

        def commit():
            self._law, self._law_key = law, key
            self._set_law_state(law_state)
            self._last_u, self._on_grid = self._as_command(last_u), on_grid
            self._fast_h = params["sample_period"]
            self._enabled = bool(params["enabled"])
        return commit


