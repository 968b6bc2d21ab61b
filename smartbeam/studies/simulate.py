"""One co-simulation of a case, open or closed loop (``smartbeam simulate``).

:func:`simulate` builds the configuration and design the parameters ask for (FMUs built to match, once
per configuration), co-simulates them with FMPy, writes the result as a CSV named by the run
(:func:`result_file_name`) and states the run's key figures.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from smartbeam.runtime.config import ControllerSettings, SmartBeamConfig, reference_config
from smartbeam.runtime.interface import by_name, per_pair_names
from smartbeam.runtime.source import SIGNALS, signal
from smartbeam.design.analysis import integrated_squared, settling_time
from smartbeam.export.matched import matched_fmus
from smartbeam.export.pythonfmus import check_design
from smartbeam.cosim.master import CoSimulation, write_results_csv
from smartbeam.studies.report import fmt_t
from smartbeam.studies.text import table

__all__ = ["Simulation", "simulate", "result_file_name", "parse_signal"]


def parse_signal(spec: str, source: str = "TipForce") -> dict[str, Any]:
    """A signal given as ``KIND:NAME=VALUE,...`` (``sweep:amplitude=1,frequency=1,frequency_end=50,duration=20``),
    checked as the source FMU ``source`` (``TipForce`` or ``BaseExcitation``) checks its parameters.

    Parameters
    ----------
    spec : str
        ``KIND`` one of ``burst``, ``sweep``, ``noise``; the names those of the source's parameters
        (``amplitude``, ``frequency``, ``start_time``, ``duration``, ``frequency_end``, ``seed``).
    source : str
        Whose parameters and bounds.

    Returns
    -------
    dict
        ``{"kind": KIND, name: value, ...}``: the keyword arguments of :func:`smartbeam.runtime.source.signal`.

    Raises
    ------
    ValueError
        Naming the part of ``spec`` that is wrong and what is allowed.
    """
    kind, _, rest = spec.partition(":")
    kind = kind.strip()
    if kind not in SIGNALS:
        raise ValueError(f"signal {kind!r} is invalid: must be one of {', '.join(SIGNALS)} (as KIND:NAME=VALUE,...)")
    params = {v.name: v for v in by_name(source).values() if v.causality == "parameter" and v.name != "signal"}
    out: dict[str, Any] = {"kind": kind}
    for item in filter(None, (x.strip() for x in rest.split(","))):
        name, eq, value = item.partition("=")
        var = params.get(name.strip())
        if not eq or var is None:
            raise ValueError(f"{item!r} is invalid: must be NAME=VALUE with NAME one of {', '.join(params)}")
        if var.name in out:
            raise ValueError(f"{var.name} is given twice")
        try:
            number = int(value) if var.type == "Integer" else float(value)
        except ValueError:
            raise ValueError(f"{var.name} = {value!r} is not a valid {var.type}") from None
        var.check_bounds(number)  # the source FMU's own check and message
        out[var.name] = number
    return out


@dataclass(frozen=True)
class Simulation:
    """A co-simulation run, its key figures and where its result was written.

    Parameters
    ----------
    result : numpy.ndarray
        The structured result (``time``, the plant's outputs, ``actuator_voltage``).
    config : SmartBeamConfig
        The beam simulated.
    settings : ControllerSettings
        The controller's design settings (unused in open loop).
    fmus : dict of str to Path
        The FMUs run (``"SmartBeam"``, ``"AvcController"``).
    path : Path
        The CSV written.
    figures : dict of str to float
        ``initial_tip_displacement`` [m], ``settling_time`` [s] (2 %; inf if not settled),
        ``peak_voltage`` [V] (largest ``|actuator_voltage|``), ``integral_w2`` [m^2 s].
    text : str
        The run and its figures as a table (what ``smartbeam simulate`` prints).
    """

    result: np.ndarray
    config: SmartBeamConfig
    settings: ControllerSettings
    fmus: dict[str, Path]
    path: Path
    figures: dict[str, float]
    text: str


def result_file_name(open_loop: bool, element: int, given: dict) -> str:
    """The result file of a run: its loop, case and every parameter set (sorted).

    Runs with other parameters never overwrite each other; the default run's is
    ``closed_loop_element2.csv``.

    Parameters
    ----------
    open_loop : bool
        Whether the run is without the controller.
    element : int
        The patch position of the case (element number).
    given : dict
        The parameters set, by name (beam, design and run-time ones).

    Returns
    -------
    str
        The file name, such as ``closed_loop_element2__target_damping_ratio=0.2.csv``.
    """
    parts = [f"{'open' if open_loop else 'closed'}_loop_element{element}"]
    for k in sorted(given):
        v = given[k]
        text = repr(v) if isinstance(v, float) else str(v)
        parts.append(f"{k}={re.sub(r'[^A-Za-z0-9.+-]', '_', text)}")
    return "__".join(parts) + ".csv"


def _spec_text(spec: dict[str, Any]) -> str:
    return spec["kind"] + ":" + ",".join(f"{k}={v!r}" for k, v in spec.items() if k != "kind")


def simulate(element: int, open_loop: bool, beam_parameters: dict[str, Any] | None = None,
             design_parameters: dict[str, Any] | None = None, runtime_parameters: dict[str, Any] | None = None,
             stop_time: float = 10.0, step: float = 1e-3, fmu_dir: str | Path | None = None,
             out: str | Path = "results", progress: bool = True, tip_force: dict[str, Any] | None = None,
             base_acceleration: dict[str, Any] | None = None) -> Simulation:
    """Co-simulate the reference case with the patch on ``element``, as the parameters change it.

    The controller is designed for this very beam and these settings: FMUs are taken from ``fmu_dir``
    where they match, else built to match below it (:func:`smartbeam.export.matched.matched_fmus`).
    The result is written to ``out`` as the CSV :func:`result_file_name` names.

    Parameters
    ----------
    element : int
        The patch position of the reference case (element number, 2 or 4).
    open_loop : bool
        Run without the controller.
    beam_parameters : dict, optional
        Beam FMU parameters by name (typed), changing the case's beam.
    design_parameters : dict, optional
        Controller design settings (:class:`~smartbeam.runtime.config.ControllerSettings` fields).
    runtime_parameters : dict, optional
        Controller FMU parameters set at the start of the run.
    stop_time, step : float, optional
        The stop time and the communication step [s].
    fmu_dir : path-like, optional
        The FMU folder (default: ``build/fmus``).
    out : path-like, optional
        The folder the CSV is written to (made if missing).
    progress : bool, optional
        Show a progress bar on stderr.
    tip_force, base_acceleration : dict, optional
        A disturbance at the tip and the clamp's prescribed acceleration (base excitation), each as
        :func:`parse_signal` gives it: sampled at every communication point and held, as the source FMUs do.

    Returns
    -------
    Simulation

    Raises
    ------
    ValueError
        For an invalid beam parameter or design setting, or a design the beam does not allow
        (:func:`smartbeam.export.pythonfmus.check_design`); checked before anything is built or run.
    smartbeam.cosim.master.CosimError
        If an FMU refuses a value or the co-simulation fails.
    """
    beam_p, design_p, ctrl_p = dict(beam_parameters or {}), dict(design_parameters or {}), \
        dict(runtime_parameters or {})
    out = Path(out)
    fmu_dir = Path(fmu_dir) if fmu_dir else Path("build/fmus")
    reference = reference_config(element)
    config = SmartBeamConfig.from_parameters(beam_p, reference)
    settings = replace(ControllerSettings(), **design_p)
    if not open_loop:
        check_design(config, settings)
    # a controller designed for this very beam and these settings (built once per configuration)
    fmus = matched_fmus(config, settings, fmu_dir)
    with CoSimulation(fmus["SmartBeam"], False if open_loop else fmus["AvcController"]) as cs:
        r = cs.run(stop_time, step, config.to_parameters(), ctrl_p, progress=progress,
                   tip_force=None if tip_force is None else signal(**tip_force),
                   base_acceleration=None if base_acceleration is None else signal(**base_acceleration))
    out.mkdir(parents=True, exist_ok=True)
    excitation = {name: _spec_text(spec) for name, spec in (("tip_force", tip_force),
                                                             ("base_acceleration", base_acceleration)) if spec}
    given = {**beam_p, **design_p, **ctrl_p, **excitation}
    path = out / result_file_name(open_loop, element, given)
    write_results_csv(path, r)
    w0 = float(r["tip_displacement"][0])
    commands = per_pair_names("actuator_voltage", config.n_pairs)
    figures = {
        "initial_tip_displacement": w0,
        "settling_time": float(settling_time(r["time"], r["tip_displacement"], w0)),
        "peak_voltage": float(max(np.abs(r[c]).max() for c in commands)),  # over every pair
        "integral_w2": float(integrated_squared(r["time"], r["tip_displacement"])),
    }
    # the beam parameters move the reference's patch or add pairs (piezo_start[2] = ...), they cannot remove it
    if config.patches == (reference.patch,):
        case = f"patch on element {element}"
    else:
        case = ("patch " if config.n_pairs == 1 else "patches ") + ", ".join(
            f"{p.start:g}..{p.start + p.length:g} m" for p in config.patches)
    text = table(["quantity", "value"], [
        ("case", case + (" (open loop)" if open_loop else " (closed loop)")),
        *([] if open_loop else [("control law", f"{ctrl_p.get('control_law', settings.control_law)} on the "
                                 f"{ctrl_p.get('reduction_method', settings.reduction_method)} model")]),
        ("parameters set", ", ".join(f"{k}={v}" for k, v in {**beam_p, **design_p, **ctrl_p}.items())
         or "none (the defaults)"),
        *((f"{name} (signal)", text) for name, text in excitation.items()),
        ("FMUs", str(fmus["SmartBeam"].parent)),
        ("initial tip displacement [m]", f"{figures['initial_tip_displacement']:.6g}"),
        ("2 % settling time [s]", fmt_t(figures["settling_time"])),
        ("peak |actuator_voltage| [V]" + (" (of every pair)" if config.n_pairs > 1 else ""),
         f"{figures['peak_voltage']:.3f}"),
        ("integral of w_tip^2 [m^2 s]", f"{figures['integral_w2']:.4e}"),
        ("result file", str(path)),
    ])
    return Simulation(r, config, settings, fmus, path, figures, text)
