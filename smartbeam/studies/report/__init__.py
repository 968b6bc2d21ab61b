"""The reference-case report (``smartbeam report``): the study's figures, reproduced from the FMUs.

Every time response in the report comes from the FMUs co-simulated by FMPy
(:mod:`smartbeam.cosim.master`); the controller designs it states come from the controller FMU's build
record; frequency responses come from the library's models.

The modules: :mod:`.runs` (the co-simulations and the designs read from the build records),
:mod:`.tables` (report.txt's tables and summary.json's numbers), :mod:`.prose` (the conclusions in words),
:mod:`.plots` (the figures); :func:`run_report` writes them all.
"""
from __future__ import annotations

import json
from pathlib import Path

# matplotlib (an extension-heavy import) before any FMU is loaded: see smartbeam.cosim.master.
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot  # noqa: E402,F401

from smartbeam.runtime.config import ControllerSettings  # noqa: E402
from smartbeam.cosim.master import atomic_write  # noqa: E402
from smartbeam.studies.report.plots import law_plot, save_figure, study_plots, transmissibility_study  # noqa: E402
from smartbeam.studies.report.prose import conclusion, law_conclusion  # noqa: E402
from smartbeam.studies.report.runs import (ELEMENTS, METHODS, CaseResult, CsvFiles, LawResult,  # noqa: E402
                                           ensure_fmus, run_case)
from smartbeam.studies.report.tables import (fmt_t, key_path, law_table, round_to, study_tables,  # noqa: E402
                                             summary_for_json, summary_numbers, transmissibility_table)

__all__ = ["CaseResult", "LawResult", "run_report", "ensure_fmus", "conclusion", "fmt_t", "key_path",
           "round_to", "summary_for_json", "save_figure", "ELEMENTS", "METHODS"]


def run_report(out_dir: str | Path = "results", fmu_dir: str | Path = "build/fmus", stop_time: float = 10.0,
               settings: ControllerSettings | None = None, progress: bool = True, laws: bool = True) -> dict:
    """Produce the reference-case report into ``out_dir``; return its text, figures, summary and cases.

    ``summary`` holds the numbers unrounded; ``summary.json`` rounds them to the precision its ``keys``
    description states (:func:`summary_for_json`). Every file is written atomically.

    ``laws``: also compare every control law (:func:`~.runs.run_laws`); without it, the study's figures only.

    FMUs: those in ``fmu_dir`` where their build records fit the case, else pairs built to fit
    below it (:func:`ensure_fmus`).

    Parameters
    ----------
    out_dir : path-like, optional
        The folder written to (made if missing).
    fmu_dir : path-like, optional
        The FMU folder.
    stop_time : float, optional
        The length of every closed-loop co-simulation and of the open-loop run [s].
    settings : ControllerSettings, optional
        The controller design settings (default: the reference design).
    progress : bool, optional
        Print what runs, with progress bars.
    laws : bool, optional
        Also compare every control law.

    Returns
    -------
    dict
        ``text`` (report.txt's), ``figures`` (the PNG paths), ``summary`` (unrounded), ``cases`` (the
        :class:`CaseResult` of each patch position) and ``out`` (the folder, a Path).

    Raises
    ------
    ValueError
        If a controller FMU's build record lacks a figure the report reads (:func:`~.runs.design_record`).
    smartbeam.cosim.master.CosimError
        If an FMU refuses a value or a co-simulation fails.
    """
    settings = settings or ControllerSettings()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fmu_dir = Path(fmu_dir)
    cases = []
    files = CsvFiles(out)
    for element in ELEMENTS:
        if progress:
            print(f"patch on element {element}: co-simulating open and closed loop ...", flush=True)
        cases.append(run_case(element, fmu_dir, settings, stop_time, out, progress, laws, files))
    tables = study_tables(cases, settings)
    words = conclusion(cases)
    figures = study_plots(cases, settings, out)
    text = tables + "\n\n" + words + "\n"
    if laws:
        figures.append(law_plot(cases, out))
        text += "\n" + law_table(cases) + "\n\n" + law_conclusion(cases) + "\n"
    tr_figure, peaks, curves = transmissibility_study(cases, settings, out)
    figures.append(tr_figure)
    text += "\n" + transmissibility_table(peaks) + "\n"
    with atomic_write(out / "transmissibility.csv", "w", encoding="utf-8") as f:
        loops = ("open", *METHODS)
        f.write("frequency [Hz]," + ",".join(f"element{e}_{loop} [s^2]" for e in curves for loop in loops) + "\n")
        freq = next(iter(curves.values()))["frequency"]
        for i, fi in enumerate(freq):
            f.write(repr(float(fi)) + "," + ",".join(repr(float(curves[e][loop][i])) for e in curves for loop in loops)
                    + "\n")
    with atomic_write(out / "report.txt", "w", encoding="utf-8") as f:
        f.write(text)
    summary = summary_numbers(cases, settings)
    with atomic_write(out / "summary.json", "w", encoding="utf-8") as f:
        f.write(json.dumps(summary_for_json(summary), indent=2, allow_nan=False, ensure_ascii=False) + "\n")
    return {"text": text, "figures": figures, "summary": summary, "cases": cases, "out": out}
