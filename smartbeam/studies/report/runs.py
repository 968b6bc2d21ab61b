"""The report's co-simulations: per patch position the study's closed loops (both design models), the open
loop (and its long run), and every control law the controller FMU carries (:func:`run_case`).

Every time response comes from the FMUs co-simulated by FMPy (:mod:`smartbeam.cosim.master`); the
controller designs -- retained modes, regulator poles, each design's largest closed-loop pole modulus and
first-mode decay rate, the reduced models -- are read from the controller FMU's build record
(``resources/build.json``, :func:`smartbeam.export.records.read_build_info`): what the FMU runs, not a
design made again here.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from smartbeam.runtime.config import ControllerSettings, reference_config
from smartbeam.runtime.fem import natural_frequencies
from smartbeam.runtime.laws import ObserverCompensator
from smartbeam.design.analysis import integrated_squared, settling_time
from smartbeam.design.reduction import full_modes
from smartbeam.export.matched import matched_fmus
from smartbeam.export.records import read_build_info
from smartbeam.cosim.master import CoSimulation, CosimError, write_results_csv

__all__ = ["CaseResult", "LawResult", "CsvFiles", "ensure_fmus", "run_case", "run_laws", "cfg_element",
           "design_record", "ELEMENTS", "METHODS", "LAWS", "OPEN_LOOP_LONG_RUN", "SETTLING_BAND"]

ELEMENTS = (2, 4)
METHODS = ("balanced", "modal")
#: Every law the controller FMU carries, in the report's order.
LAWS = ("pole_placement", "lqg", "ppf", "pid", "direct")  # the designed laws, then direct
# Open loop barely decays in 10 s (first-mode damping ratio ~1e-3): its settling
# time comes from a longer run of the beam FMU alone (exact for any step size).
OPEN_LOOP_LONG_RUN = (400.0, 2e-3)
# Settling: |w| stays within this fraction of the initial tip displacement (smartbeam.design.analysis.settling_time).
SETTLING_BAND = 0.02


@dataclass
class CaseResult:
    """The report's runs and designs for one patch position (:func:`run_case`).

    Parameters
    ----------
    element : int
        The element the patch covers (2 or 4).
    frequencies_hz : numpy.ndarray
        The full model's first three natural frequencies [Hz].
    retained : dict
        Design model (method) -> (retained modes, dropped low modes).
    poles : dict
        Method -> the regulator's z-poles.
    max_closed_loop_pole : dict
        Method -> largest ``|z|`` of the full plant with the compensator.
    open_loop : numpy.ndarray
        The open-loop result over ``stop_time``.
    closed_loop : dict
        Method -> the closed-loop result.
    open_settling : float
        The open loop's 2 % settling time [s] (from ``open_loop_long``).
    closed_settling : dict
        Method -> the closed loop's 2 % settling time [s].
    peak_voltage : dict
        Method -> the largest ``|actuator_voltage|`` [V].
    ise_open : float
        ∫w² dt of the open loop over ``stop_time`` [m²s].
    ise_closed : dict
        Method -> ∫w² dt of the closed loop [m²s].
    open_first_decay : float, optional
        ζ1 ω1 [1/s] of the beam alone.
    first_decay : dict, optional
        Method -> decay rate [1/s] of the closed loop's pole at mode 1.
    stop_time : float, optional
        The length of the co-simulations [s].
    laws : list of LawResult, optional
        Every control law and design model through the FMUs.
    open_loop_long : numpy.ndarray or None, optional
        The :data:`OPEN_LOOP_LONG_RUN` the open-loop settling comes from.
    csv : dict or None, optional
        Run (``"open_loop"``, ``"open_loop_long"``, method) -> the CSV file holding it (a name in the
        report's folder).
    designs : dict, optional
        The controller FMU's build record's ``designs`` (method -> reduced model, laws, ...).
    """

    element: int
    frequencies_hz: np.ndarray
    retained: dict  # method -> (retained modes, dropped low modes)
    poles: dict  # method -> regulator z-poles
    max_closed_loop_pole: dict  # method -> max |z| of full plant + compensator
    open_loop: np.ndarray
    closed_loop: dict  # method -> result
    open_settling: float
    closed_settling: dict
    peak_voltage: dict
    ise_open: float
    ise_closed: dict
    open_first_decay: float = float("nan")  # ζ1 ω1 [1/s] of the beam alone
    first_decay: dict = field(default_factory=dict)  # method -> decay rate [1/s] of the closed loop's pole at mode 1
    stop_time: float = 10.0
    # LawResult rows: every control law and design model through the FMUs
    laws: list[LawResult] = field(default_factory=list)
    open_loop_long: np.ndarray | None = None  # the OPEN_LOOP_LONG_RUN the open-loop settling comes from
    # run ("open_loop", "open_loop_long", method) -> the CSV file holding it (a name in out)
    csv: dict[str, str] | None = None
    # the controller FMU's build record's "designs" (method -> reduced model, laws, ...)
    designs: dict = field(default_factory=dict)


@dataclass
class LawResult:
    """One control law and design model on one case, co-simulated through the FMUs (or refused).

    Parameters
    ----------
    law : str
        The control law (one of :data:`LAWS`).
    method : str or None
        The design model; None for direct feedback (no design model).
    max_closed_loop_pole : float
        The largest closed-loop pole modulus with the full plant (the build record's).
    result : numpy.ndarray or None
        The run; None if the FMU refused the design (unstable with the full plant).
    settling : float, optional
        The 2 % settling time [s].
    ise : float, optional
        ∫w² dt over the run [m²s].
    peak_voltage : float, optional
        The largest ``|actuator_voltage|`` [V].
    gain_fraction : float or None, optional
        PPF: the γ its rule settled on.
    csv : str or None, optional
        The CSV file holding the run (shared with the study's run it equals).
    """

    law: str
    method: str | None  # None for direct feedback (no design model)
    max_closed_loop_pole: float
    result: np.ndarray | None  # None: the FMU refused the design (unstable with the full plant)
    settling: float = float("nan")
    ise: float = float("nan")
    peak_voltage: float = float("nan")
    gain_fraction: float | None = None  # PPF: the γ its rule settled on; PID: the fraction of its gains kept
    csv: str | None = None  # the CSV file holding the run (shared with the study's run it equals)

    @property
    def label(self) -> str:
        extra = [self.method] if self.method else []
        if self.gain_fraction is not None:
            extra.append(f"{'gains x' if self.law == 'pid' else 'gamma '}{self.gain_fraction:g}")
        return self.law + (f" ({', '.join(extra)})" if extra else "")


def ensure_fmus(fmu_dir: Path, element: int, settings: ControllerSettings, verbose: bool = True) -> dict:
    """FMUs built for the reference beam with the patch on ``element`` and ``settings``.

    Those in ``fmu_dir`` if their build records say so, else a matching pair
    (built once) in ``fmu_dir/matched/<key>`` (:func:`~smartbeam.export.matched.matched_fmus`).

    Parameters
    ----------
    fmu_dir : Path
        The FMU folder.
    element : int
        The element the patch covers.
    settings : ControllerSettings
        The controller design settings.
    verbose : bool, optional
        Say which FMUs are used or built.

    Returns
    -------
    dict of str to Path
        The FMU files, by model name (``"SmartBeam"``, ``"AvcController"``).
    """
    return matched_fmus(reference_config(element), settings, fmu_dir, verbose=verbose)


def design_record(fmu: Path) -> dict:
    """The build record of the controller FMU ``fmu``, checked to hold every figure the report reads from it.

    Parameters
    ----------
    fmu : Path
        The controller FMU.

    Returns
    -------
    dict
        Its build record (``resources/build.json``).

    Raises
    ------
    ValueError
        If the record lacks one (an FMU built by a smartbeam that did not record it): rebuild the FMU.
    """
    build = read_build_info(fmu)
    missing = [] if "direct_max_closed_loop_pole" in build else ["direct_max_closed_loop_pole"]
    for method in METHODS:
        d = build.get("designs", {}).get(method, {})
        missing += [f"designs.{method}.{k}" for k in ("retained_modes", "dropped_low_modes", "reduced_model")
                    if k not in d]
        for law in LAWS[:-1]:
            rec = d.get("laws", {}).get(law, {})
            missing += [f"designs.{method}.laws.{law}.{k}" for k in
                        ("compensator", "max_closed_loop_pole", "first_mode_decay_per_s") if k not in rec]
    if missing:
        raise ValueError(f"FMU {fmu}: its build record lacks {', '.join(missing)}: rebuild it (smartbeam build)")
    return build


class CsvFiles:
    """The report's CSV files: one per distinct result. A run bit-identical to one already written (the law
    comparison's pole_placement rows are the study's closed-loop runs) is not written again; its rows point at
    the first file.

    Parameters
    ----------
    out : Path
        The folder the files are written to.
    """

    def __init__(self, out: Path):
        self.out = out
        self._written: dict[bytes, str] = {}  # result bytes (dtype and values) -> file name

    def write(self, name: str, result: np.ndarray) -> str:
        """Write ``result`` as ``name`` unless an identical result is written already; the file holding it.

        Parameters
        ----------
        name : str
            The file name (in the folder).
        result : numpy.ndarray
            The structured result.

        Returns
        -------
        str
            The name of the file holding ``result``: ``name``, or the earlier file with the same result.
        """
        key = str(result.dtype).encode() + result.tobytes()
        if key not in self._written:
            write_results_csv(self.out / name, result)
            self._written[key] = name
        return self._written[key]


def _settling(r: np.ndarray, w0: float) -> float:
    return settling_time(r["time"], r["tip_displacement"], w0, SETTLING_BAND)


def run_case(element: int, fmu_dir: Path, settings: ControllerSettings, stop_time: float, out: Path,
             progress: bool, laws: bool = True, files: CsvFiles | None = None) -> CaseResult:
    """The report's runs with the patch on ``element``, and the designs the controller FMU records.

    Parameters
    ----------
    element : int
        The element the patch covers.
    fmu_dir : Path
        The FMU folder (:func:`ensure_fmus`).
    settings : ControllerSettings
        The controller design settings.
    stop_time : float
        The length of the co-simulations [s].
    out : Path
        The folder the CSV files are written to.
    progress : bool
        Show progress and which FMUs are used.
    laws : bool, optional
        Also run every control law (:func:`run_laws`).
    files : CsvFiles, optional
        The CSV files written so far (default: new ones in ``out``).

    Returns
    -------
    CaseResult

    Raises
    ------
    ValueError
        If the controller FMU's build record lacks a figure the report reads (:func:`design_record`).
    smartbeam.cosim.master.CosimError
        If an FMU refuses a value or a co-simulation fails.
    """
    files = files or CsvFiles(out)
    csv = {}
    cfg = reference_config(element)
    fmus = ensure_fmus(fmu_dir, element, settings, verbose=progress)
    designs = design_record(fmus["AvcController"])["designs"]
    w0 = cfg.experiment.initial_tip_displacement
    retained, poles, maxpole, closed, t_closed, peak, ise_closed = {}, {}, {}, {}, {}, {}, {}
    omega, zeta = full_modes(cfg)
    decay = {}
    (patch,) = cfg.patches  # the reference cases have one pair
    beam_params = {"piezo_start": patch.start, "piezo_length": patch.length}
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        for method in METHODS:
            d = designs[method]
            study = d["laws"]["pole_placement"]  # the study's controller
            retained[method] = (tuple(d["retained_modes"]), tuple(d["dropped_low_modes"]))
            poles[method] = ObserverCompensator.from_design(study["compensator"]).regulator_poles
            maxpole[method] = float(study["max_closed_loop_pole"])
            decay[method] = float(study["first_mode_decay_per_s"])
            r = cs.run(stop_time, settings.sample_period, beam_params, {"reduction_method": method}, progress=progress)
            closed[method] = r
            csv[method] = files.write(f"closed_loop_element{element}_{method}.csv", r)
            t_closed[method] = _settling(r, w0)
            peak[method] = float(np.abs(r["actuator_voltage"]).max())
            ise_closed[method] = integrated_squared(r["time"], r["tip_displacement"])
    law_rows = run_laws(cfg, fmus, beam_params, settings, stop_time, files, progress) if laws else []
    with CoSimulation(fmus["SmartBeam"], controller_fmu=False) as cs:
        opened = cs.run(stop_time, settings.sample_period, beam_params, progress=progress)
        csv["open_loop"] = files.write(f"open_loop_element{element}.csv", opened)
        long_stop, long_step = OPEN_LOOP_LONG_RUN
        long = cs.run(long_stop, long_step, beam_params, progress=progress)
        csv["open_loop_long"] = files.write(f"open_loop_element{element}_long.csv", long)
    return CaseResult(element, natural_frequencies(cfg, 3), retained, poles, maxpole, opened, closed,
                      _settling(long, w0), t_closed, peak,
                      integrated_squared(opened["time"], opened["tip_displacement"]), ise_closed,
                      float(zeta[0] * omega[0]), decay, stop_time, law_rows, long, csv, designs)


def run_laws(cfg, fmus, beam_params, settings, stop_time, files: CsvFiles, progress) -> list[LawResult]:
    """Every control law the controller FMU carries, with both design models, through the FMUs; a design the
    build found unstable with the full plant is asked for too, and its refusal by the FMU is recorded. Each
    law's largest closed-loop pole modulus is the build record's (direct: at the FMU's start value of
    ``direct_gain``).

    Parameters
    ----------
    cfg : SmartBeamConfig
        The case's beam.
    fmus : dict of str to Path
        The FMU files, by model name.
    beam_params : dict
        The beam FMU parameters of the case.
    settings : ControllerSettings
        The controller design settings (the sample period).
    stop_time : float
        The length of the co-simulations [s].
    files : CsvFiles
        The report's CSV files.
    progress : bool
        Show progress bars.

    Returns
    -------
    list of LawResult
        One row per law and design model, in :data:`LAWS` order.

    Raises
    ------
    ValueError
        If the controller FMU's build record lacks a figure the report reads (:func:`design_record`).
    smartbeam.cosim.master.CosimError
        If a co-simulation fails other than by the FMU refusing a design its build found unstable.
    """
    build = design_record(fmus["AvcController"])
    designs = build["designs"]
    w0 = cfg.experiment.initial_tip_displacement
    rows = []
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        for law in LAWS:
            for method in (METHODS if law != "direct" else (None,)):
                if law == "direct":
                    radius = float(build["direct_max_closed_loop_pole"])
                else:
                    radius = designs[method]["laws"][law]["max_closed_loop_pole"]
                gamma = designs[method]["laws"][law].get("gain_fraction") if method else None
                params = {"control_law": law, **({"reduction_method": method} if method else {})}
                try:
                    r = cs.run(stop_time, settings.sample_period, beam_params, params, progress=progress)
                except CosimError as exc:
                    if "is refused" not in str(exc) or radius < 1:
                        raise
                    rows.append(LawResult(law, method, radius, None, gain_fraction=gamma))
                    continue
                name = f"law_{law}" + (f"_{method}" if method else "")
                csv = files.write(f"{name}_element{cfg_element(cfg)}.csv", r)
                rows.append(LawResult(law, method, radius, r, _settling(r, w0),
                                      integrated_squared(r["time"], r["tip_displacement"]),
                                      float(np.abs(r["actuator_voltage"]).max()), gamma, csv))
    return rows


def cfg_element(cfg) -> int:
    """The reference patch element of ``cfg`` (1-based).

    Parameters
    ----------
    cfg : SmartBeamConfig
        A beam with a patch.

    Returns
    -------
    int
        The element the patch starts on.
    """
    return int(round(cfg.patches[0].start / cfg.element_length)) + 1
