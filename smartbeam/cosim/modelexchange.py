"""The closed loop through the standalone FMUs' Model Exchange interface, integrated by CVode.

What a Modelica tool does with our FMUs when it imports them as Model
Exchange: its own solver integrates the beam's modal states together with
the rest of the model, and the controller's samples (and the disturbance
source's window edges) are time events the FMUs announce with
``nextEventTime``. Here the solver is SUNDIALS CVode as FMPy ships it
(``fmpy.sundials.CVodeSolver``, BDF with a dense Newton solver, absolute
tolerances ``rtol * nominal`` from the beam's nominal values).

The loop is wired as the Co-Simulation master wires it
(:data:`smartbeam.runtime.interface.LOOP`): at every event the controller
takes the beam's sensor voltage at that instant and its command goes to the
beam's actuator input; the source's force is a continuous function of time
fed to the beam at every right-hand side evaluation. The result is the
Co-Simulation result up to the solver's tolerance (the controller sees the
same samples, the beam the same held commands), which the tests check.
"""
from __future__ import annotations

import ctypes
import math
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model
from fmpy.sundials import CVodeSolver

from smartbeam.cosim.master import CosimError
from smartbeam.export.archives import check_archive
from smartbeam.runtime.interface import RESULT_COLUMNS

__all__ = ["run_model_exchange"]


class _Block:
    """One FMU instantiated for Model Exchange, its variables by name."""

    def __init__(self, fmu: Path, where: Path, name: str):
        problems = check_archive(fmu, f"FMU {fmu}", verify=True)
        if problems:
            raise CosimError("; ".join(problems))
        md = read_model_description(str(fmu))
        if md.modelExchange is None:
            raise CosimError(f"{fmu} does not implement Model Exchange (build it with `smartbeam build --standalone`)")
        self.md = md
        self.vars = {v.name: v for v in md.modelVariables}
        unzipped = extract(str(fmu), unzipdir=str(where / name))
        self.fmu = FMU2Model(guid=md.guid, unzipDirectory=unzipped,
                             modelIdentifier=md.modelExchange.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        self.nx = md.numberOfContinuousStates

    def set(self, name: str, value: Any) -> None:
        v = self.vars.get(name)
        if v is None:
            raise CosimError(f"{self.fmu.instanceName} has no variable {name!r}")
        if v.type == "Real":
            self.fmu.setReal([v.valueReference], [float(value)])
        elif v.type == "Boolean":
            self.fmu.setBoolean([v.valueReference], [bool(value)])
        else:
            self.fmu.setInteger([v.valueReference], [int(value)])

    def get(self, name: str) -> float:
        return float(self.fmu.getReal([self.vars[name].valueReference])[0])

    def event(self) -> float:
        """One event iteration at the current time; the next time event (inf: none)."""
        while True:
            more, terminate, _, _, defined, next_time = self.fmu.newDiscreteStates()
            if terminate:
                raise CosimError(f"{self.fmu.instanceName} asked to terminate the simulation")
            if not more:
                return next_time if defined else math.inf

    def close(self) -> None:
        self.fmu.terminate()
        self.fmu.freeInstance()


def _states(block: _Block) -> tuple:
    """The block's continuous states as FMPy's setContinuousStates takes them (a ctypes array and its size)."""
    x = (ctypes.c_double * block.nx)()
    block.fmu.getContinuousStates(x, block.nx)
    return x, block.nx


class _NoInput:
    """CVodeSolver's input object: the inputs are set by the loop itself."""

    @staticmethod
    def apply(time, continuous=True, discrete=True, after_event=False):  # noqa: ARG004 - FMPy's signature
        return None


def run_model_exchange(beam_fmu: str | Path, controller_fmu: str | Path | None = None,
                       source_fmu: str | Path | None = None, stop_time: float = 10.0,
                       output_interval: float = 1e-3, relative_tolerance: float = 1e-10,
                       beam_parameters: Mapping[str, Any] | None = None,
                       controller_parameters: Mapping[str, Any] | None = None,
                       source_parameters: Mapping[str, Any] | None = None) -> np.ndarray:
    """The beam (with the controller in the loop, and the disturbance source if given) in Model Exchange.

    Parameters
    ----------
    beam_fmu : path-like
        The standalone ``SmartBeam.fmu``.
    controller_fmu : path-like, optional
        The standalone ``AvcController.fmu`` (None: open loop, zero actuator voltage).
    source_fmu : path-like, optional
        The standalone ``TipForce.fmu`` (None: no tip force).
    stop_time : float, optional
        [s].
    output_interval : float, optional
        The result's time grid ``k * output_interval`` [s] (the solver takes its own steps).
    relative_tolerance : float, optional
        CVode's relative tolerance.
    beam_parameters, controller_parameters, source_parameters : mapping, optional
        Start values by FMU variable name.

    Returns
    -------
    numpy structured array
        Fields ``time`` and the result columns (those the FMUs have: without a controller
        ``actuator_voltage`` is 0), at ``t_0 .. t_n``; each row after the events at its time.

    Raises
    ------
    CosimError
        If an FMU fails the archive checks, does not implement Model Exchange, refuses a call (its logged
        reason is on stderr) or CVode fails.
    """
    if not (math.isfinite(stop_time) and stop_time > 0 and math.isfinite(output_interval) and output_interval > 0):
        raise CosimError(f"stop_time = {stop_time!r} and output_interval = {output_interval!r} must be positive")
    n = int(round(stop_time / output_interval))
    tmp = Path(tempfile.mkdtemp(prefix="smartbeam_me_"))
    blocks: list[_Block] = []
    solver = None
    try:
        beam = _Block(Path(beam_fmu), tmp, "beam")
        blocks.append(beam)
        ctrl = src = None
        if controller_fmu is not None:
            ctrl = _Block(Path(controller_fmu), tmp, "controller")
            blocks.append(ctrl)
        if source_fmu is not None:
            src = _Block(Path(source_fmu), tmp, "disturbance")
            blocks.append(src)
        for block, params in ((beam, beam_parameters), (ctrl, controller_parameters), (src, source_parameters)):
            if block is None:
                continue
            block.fmu.setupExperiment(startTime=0.0)
            for name, value in (params or {}).items():
                block.set(name, value)
            block.fmu.enterInitializationMode()
            block.fmu.exitInitializationMode()

        def feed_force(t: float) -> None:
            if src is not None:
                src.fmu.setTime(t)
                beam.set("tip_force", src.get("tip_force"))

        def events(t: float) -> float:
            """The event iteration of every block at t, in the loop's order; the next time event."""
            next_times = [beam.event()]
            feed_force(t)
            if src is not None:
                next_times.append(src.event())
                beam.set("tip_force", src.get("tip_force"))
            if ctrl is not None:
                ctrl.set("sensor_voltage", beam.get("sensor_voltage"))
                next_times.append(ctrl.event())
                beam.set("actuator_voltage", ctrl.get("actuator_voltage"))
            return min(next_times)

        def set_time(t: float) -> None:
            beam.fmu.setTime(t)
            feed_force(t)

        next_event = events(0.0)
        for block in blocks:
            block.fmu.enterContinuousTimeMode()
        solver = CVodeSolver(nx=beam.nx, nz=0, get_x=beam.fmu.getContinuousStates,
                             set_x=beam.fmu.setContinuousStates, get_dx=beam.fmu.getDerivatives,
                             get_z=beam.fmu.getEventIndicators, get_nominals=beam.fmu.getNominalsOfContinuousStates,
                             set_time=set_time, input=_NoInput(), startTime=0.0, maxStep=stop_time / 50.0,
                             relativeTolerance=relative_tolerance, maxNumSteps=100000)
        names = [c for c in RESULT_COLUMNS]
        out = np.zeros(n + 1, dtype=[("time", float)] + [(c, float) for c in names])

        def record(k: int) -> None:
            out["time"][k] = k * output_interval
            for c in names:
                block = beam if c in beam.vars else ctrl if ctrl is not None and c in ctrl.vars else None
                out[c][k] = block.get(c) if block is not None else 0.0

        record(0)
        t, k = 0.0, 1
        while k <= n:
            t_out = k * output_interval
            tol = 1e-9 * max(1.0, abs(t_out))
            target = t_out if next_event > t_out + tol else next_event
            if target - t > 1e-12 * max(1.0, abs(t)):
                _, _, t = solver.step(t, target)
            else:  # an event a few ulps after the last one (0.1 + 0.2 against 300 * 0.001): no step to take
                t = target
                beam.fmu.setContinuousStates(*_states(beam))
            set_time(t)
            if abs(t - next_event) <= 1e-9 * max(1.0, abs(t)):
                for block in blocks:
                    block.fmu.setTime(t)
                    block.fmu.enterEventMode()
                next_event = events(t)
                for block in blocks:
                    block.fmu.enterContinuousTimeMode()
                solver.reset(t)
            if abs(t - t_out) <= tol:
                record(k)
                k += 1
        return out
    except CosimError:
        raise
    except Exception as exc:  # FMPy's FMICallException, CVode's RuntimeError: one error type for the caller
        raise CosimError(f"Model Exchange run failed: {exc}") from exc
    finally:
        del solver
        for block in blocks:
            try:
                block.close()
            except Exception:  # noqa: BLE001 - the run's own error (if any) is the one to report
                pass
        shutil.rmtree(tmp, ignore_errors=True)
