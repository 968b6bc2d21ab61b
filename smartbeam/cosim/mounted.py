"""The mounted beam co-simulated: SmartBeam.fmu clamped to Support.fmu, with or without its controller (FMPy).

At each communication point ``t_k = t_0 + k h`` the master exchanges the
controller's loop as :class:`~smartbeam.cosim.master.CoSimulation` does, then
reads the beam's ``clamp_force_dynamic`` (which depends on the command
directly, not on the base acceleration) into the support's ``beam_force``,
then the support's ``acceleration`` (which depends on it directly) into the
beam's ``base_acceleration``, and steps every FMU over ``[t_k, t_k + h]``
with its inputs held: every input at ``t_k`` is formed from values at ``t_k``. The support is
given the beam's ``clamp_mass`` as its ``attached_mass``: the clamp's direct
feedthrough is inside the support, so the exchange needs no iteration. The
scheme's error is first order in ``h``; its stability condition is
:func:`smartbeam.design.mounted.coupling_spectral_radius`.
"""
from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np
from fmpy.fmi1 import FMICallException

from smartbeam.cosim.master import CosimError, FMUInstance

__all__ = ["MOUNTED_COLUMNS", "run_mounted", "column_name"]

#: The result's columns after ``time``, ``(component, variable)``.
MOUNTED_COLUMNS = (("beam", "tip_displacement"), ("beam", "tip_velocity"), ("beam", "sensor_voltage"),
                   ("beam", "clamp_force"), ("beam", "clamp_moment"), ("support", "acceleration"),
                   ("support", "displacement"), ("support", "velocity"), ("controller", "actuator_voltage"))


def column_name(comp: str, var: str) -> str:
    """The result's column of ``comp``'s variable ``var``: the beam's and the controller's by their own names, the
    others' as ``<comp>_<var>``.

    Parameters
    ----------
    comp, var : str
        A component of :data:`MOUNTED_COLUMNS` and its variable.

    Returns
    -------
    str
    """
    return var if comp in ("beam", "controller") else f"{comp}_{var}"


def run_mounted(beam_fmu: str | Path, support_fmu: str | Path, stop_time: float, step_size: float,
                controller_fmu: str | Path | None = None, drive_force: Callable[[float], float] | None = None,
                ground_acceleration: Callable[[float], float] | None = None,
                beam_parameters: Mapping[str, object] | None = None,
                support_parameters: Mapping[str, object] | None = None) -> np.ndarray:
    """Co-simulate the beam on its support (see the module docstring); the result at ``t_0 .. t_n``.

    Parameters
    ----------
    beam_fmu, support_fmu : path-like
        ``SmartBeam.fmu`` and ``Support.fmu`` (either kind).
    stop_time, step_size : float
        [s]; ``stop_time`` a whole number of steps.
    controller_fmu : path-like, optional
        ``AvcController.fmu`` in its loop with the beam (None: no controller, the actuator at 0 V).
    drive_force, ground_acceleration : callable, optional
        ``f(t)``: the support's inputs, sampled at each ``t_k`` and held (None: 0).
    beam_parameters, support_parameters : mapping, optional
        Parameter values set before initialisation (the support's ``attached_mass`` is the beam's ``clamp_mass``
        unless given).

    Returns
    -------
    numpy structured array
        Fields ``time`` and :data:`MOUNTED_COLUMNS` (the support's as ``support_<name>``, the command as
        ``actuator_voltage``).

    Raises
    ------
    CosimError
        If an FMU refuses a value or a step (its message included), or ``stop_time`` is not a whole number of
        steps.
    """
    n = round(stop_time / step_size)
    if n < 1 or abs(n * step_size - stop_time) > 1e-9 * max(1.0, stop_time):
        raise CosimError(f"stop_time = {stop_time!r} s is not a whole number of steps of {step_size!r} s")
    insts: dict[str, FMUInstance] = {}
    try:
        insts["beam"] = FMUInstance(beam_fmu, "beam")
        insts["support"] = FMUInstance(support_fmu, "support")
        if controller_fmu is not None:
            insts["controller"] = FMUInstance(controller_fmu, "controller")
        for inst in insts.values():
            inst.fmu.setupExperiment(startTime=0.0)
            inst.fmu.enterInitializationMode()
        beam, sup = insts["beam"], insts["support"]
        for name, value in (beam_parameters or {}).items():
            beam.set(name, value)
        params = dict(support_parameters or {})
        params.setdefault("attached_mass", beam.get_real(["clamp_mass"])[0])
        for name, value in params.items():
            sup.set(name, value)
        for inst in insts.values():
            inst.fmu.exitInitializationMode()
        vr = {c: {v: i.vr(v) for v in i.variables} for c, i in insts.items()}
        ctrl = insts.get("controller")
        out = np.zeros(n + 1, dtype=[("time", float)] + [(column_name(c, v), float) for c, v in MOUNTED_COLUMNS])
        def zero(t: float) -> float:
            return 0.0

        fd, ag = drive_force or zero, ground_acceleration or zero
        for k in range(n + 1):
            t = k * step_size
            if ctrl is not None:  # first: the beam's force on the support depends on the command directly
                ctrl.fmu.setReal([vr["controller"]["sensor_voltage"]],
                                 beam.fmu.getReal([vr["beam"]["sensor_voltage"]]))
                beam.fmu.setReal([vr["beam"]["actuator_voltage"]],
                                 ctrl.fmu.getReal([vr["controller"]["actuator_voltage"]]))
            force = beam.fmu.getReal([vr["beam"]["clamp_force_dynamic"]])
            sup.fmu.setReal([vr["support"]["beam_force"], vr["support"]["drive_force"],
                             vr["support"]["ground_acceleration"]], [force[0], float(fd(t)), float(ag(t))])
            a = sup.fmu.getReal([vr["support"]["acceleration"]])
            beam.fmu.setReal([vr["beam"]["base_acceleration"]], a)
            row = [t]
            for c, v in MOUNTED_COLUMNS:
                row.append(insts[c].fmu.getReal([vr[c][v]])[0] if c in insts else 0.0)
            out[k] = tuple(row)
            if k == n:
                break
            for c, inst in insts.items():
                try:
                    inst.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step_size)
                except FMICallException:
                    raise CosimError(f"{c} refused the step at t = {t!r} s: {inst.last_messages(2)}") from None
        return out
    except FMICallException as exc:
        msgs = " | ".join(i.last_messages(1) for i in insts.values() if i.messages)
        raise CosimError(f"the mounted co-simulation failed ({exc}): {msgs}") from None
    finally:
        for inst in insts.values():
            inst.free()
