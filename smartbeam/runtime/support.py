"""The slave of ``Support.fmu``: the support a mounted beam is clamped to (numpy only).

A mass ``m`` on a spring ``k`` and a damper ``c`` to the ground, which may
move (``ground_acceleration``); ``z`` is the support's displacement from the
ground and ``a = z̈ + a_g`` its absolute acceleration. The attached bodies (the
beam) push on it with ``F_b − m_a a``: ``m_a`` (``attached_mass``, the beam's
``clamp_mass``) is the part that follows the support's acceleration directly,
``F_b`` (``beam_force``, the beam's ``clamp_force_dynamic``) the rest. So

    ``(m + m_a) a = F_d + F_b − c ż − k z``,   ``z̈ = a − a_g``,

an oscillator in ``z`` stepped by its exact zero-order hold over held inputs
(:func:`~.zoh.modal_zoh`), for any step size. ``acceleration`` depends on the
inputs directly (``drive_force``, ``beam_force``) and is made when read.
"""
from __future__ import annotations

import math

import numpy as np

from .interface import SUPPORT
from .slave import STEP_MAX, SafeSlave
from .zoh import modal_zoh

__all__ = ["SupportSlave", "SupportModel"]

#: name -> parameter: the bounded parameters (smartbeam.runtime.bounds, as the C source's)
_BOUNDED = {v.name: v for v in SUPPORT if v.causality == "parameter" and v.bounds is not None}
_INPUTS = ("drive_force", "beam_force", "ground_acceleration")


class SupportModel:
    """The support's equations for one set of parameters (what both kinds of Support FMU step).

    Parameters
    ----------
    mass, stiffness, damping, attached_mass : float
        ``m`` [kg], ``k`` [N/m], ``c`` [N s/m] and ``m_a`` [kg].
    """

    def __init__(self, mass: float, stiffness: float, damping: float, attached_mass: float):
        self.total_mass = mass + attached_mass
        self.stiffness, self.damping = stiffness, damping
        self.w2 = np.array([stiffness / self.total_mass])
        self.c = np.array([damping / self.total_mass])
        # the modal load of [F_d, F_b, a_g] on z
        self.b = np.array([[1.0 / self.total_mass, 1.0 / self.total_mass, -1.0]])
        self._h: float | None = None
        self._step: tuple | None = None

    def acceleration(self, z: float, zd: float, drive_force: float, beam_force: float) -> float:
        """The absolute acceleration ``a`` [m/s²] at the state ``(z, ż)`` and these forces.

        Parameters
        ----------
        z, zd : float
            The displacement from the ground [m] and its rate [m/s].
        drive_force, beam_force : float
            ``F_d`` and ``F_b`` [N].

        Returns
        -------
        float
        """
        return (drive_force + beam_force - self.damping * zd - self.stiffness * z) / self.total_mass

    def discretisation(self, h: float) -> tuple:
        """The exact step map over ``h`` with held inputs (the last step size's, cached).

        Parameters
        ----------
        h : float
            The step [s].

        Returns
        -------
        tuple
            ``(e00, e10, v00, v10, g0, g1)``: ``z⁺ = e00 z + v00 ż + g0·u``, ``ż⁺ = e10 z + v10 ż + g1·u``, with
            ``g0``, ``g1`` lists over ``u = (F_d, F_b, a_g)``.
        """
        if h != self._h:
            Eq, Ev, Gam = modal_zoh(self.w2, self.c, self.b, h)
            self._h, self._step = h, (float(Eq[0, 0]), float(Eq[1, 0]), float(Ev[0, 0]), float(Ev[1, 0]),
                                      Gam[0].tolist(), Gam[1].tolist())
        assert self._step is not None
        return self._step

    def step(self, z: float, zd: float, h: float, u: tuple[float, float, float]) -> tuple[float, float]:
        """``(z, ż)`` after a step ``h`` with the inputs ``u = (F_d, F_b, a_g)`` held (exact).

        Parameters
        ----------
        z, zd : float
            The state at the step's start [m, m/s].
        h : float
            The step [s].
        u : tuple of float
            ``(drive_force, beam_force, ground_acceleration)`` [N, N, m/s²], held over the step.

        Returns
        -------
        tuple of float
            ``(z, ż)`` at the step's end.
        """
        e00, e10, v00, v10, g0, g1 = self.discretisation(h)
        f0 = g0[0] * u[0] + g0[1] * u[1] + g0[2] * u[2]
        f1 = g1[0] * u[0] + g1[1] * u[1] + g1[2] * u[2]
        return e00 * z + v00 * zd + f0, e10 * z + v10 * zd + f1


class SupportSlave(SafeSlave):
    """The slave of ``Support.fmu`` (see the module docstring).

    Parameters
    ----------
    **kwargs
        Passed to pythonfmu's ``Fmi2Slave`` (``instance_name``, ``resources``, ...).
    """
    MODEL = "Support"
    DERIVED = frozenset({"acceleration"})
    description = "Support of a mounted beam: a mass on a spring and damper to a (moving) ground"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self._model: SupportModel | None = None
        self._z = (0.0, 0.0)

    def _apply_parameter(self, name, value):
        _BOUNDED[name].check_bounds(value)

    def _make_model(self) -> SupportModel:
        p = self._params
        return SupportModel(p["support_mass"], p["support_stiffness"], p["support_damping"], p["attached_mass"])

    def _output_getter(self, name):
        values = self._values
        if name != "acceleration":
            return super()._output_getter(name)

        def get():
            model = self._model if self._model is not None and self._mode == "step" else self._make_model()
            z, zd = self._z
            return model.acceleration(z, zd, values["drive_force"], values["beam_force"])
        return get

    def _set_outputs(self):
        self._values["displacement"], self._values["velocity"] = self._z

    def _initialize(self):
        self._model = self._make_model()
        self._z = (0.0, 0.0)  # at rest on the ground
        self._set_outputs()

    def do_step(self, current_time, step_size):
        try:
            msg = self._check_step(current_time, step_size)
            if msg is None and not -STEP_MAX <= current_time + step_size <= STEP_MAX:
                msg = f"the step would end beyond |t| = {STEP_MAX:g} s"
            if msg is None:
                v = self._values
                u = tuple(v[n] for n in _INPUTS)
                assert self._model is not None
                with np.errstate(over="ignore", invalid="ignore"):
                    z = self._model.step(*self._z, step_size, u)
                if not all(math.isfinite(x) for x in z):
                    msg = (f"the step of {step_size!r} s with drive_force = {u[0]!r}, beam_force = {u[1]!r} and "
                           f"ground_acceleration = {u[2]!r} would make the support's state non-finite")
            if msg is not None:
                self._error(f"step refused, state kept at t = {self._time!r} s: {msg}")
                return False
            self._z = z
            self._set_outputs()
            self._time = current_time + step_size
            return True
        except Exception as exc:  # noqa: BLE001 - never into pythonfmu
            return self._step_failed(exc)

    def _save(self):
        return {"z": list(self._z)}

    def _restore(self, state):
        for name, value in state["params"].items():
            self._apply_parameter(name, value)
        z = state.get("z")
        if not (isinstance(z, list) and len(z) == 2 and all(isinstance(e, (int, float)) and not isinstance(e, bool)
                                                            and math.isfinite(e) for e in z)):
            raise ValueError("the state's support state z must be a list of two finite numbers")
        params = dict(state["params"])

        def commit():
            self._z = (float(z[0]), float(z[1]))
            model = SupportModel(params["support_mass"], params["support_stiffness"], params["support_damping"],
                                 params["attached_mass"])
            self._model = model
            self._set_outputs()
        return commit
