"""A whole design study (``smartbeam sweep``): the sweep on Dask (:func:`~.scheduler.run_sweep`), its
figures (:func:`~.plots.plot_sweep`) and the line that sums it up."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from smartbeam.studies.sweep.grid import Grid
from smartbeam.studies.sweep.plots import plot_sweep
from smartbeam.studies.sweep.results import SweepResult
from smartbeam.studies.sweep.scheduler import run_sweep

__all__ = ["SweepStudy", "sweep_study"]


@dataclass(frozen=True)
class SweepStudy:
    """A sweep's result, its figures and its summary.

    Parameters
    ----------
    result : SweepResult
        :func:`~.scheduler.run_sweep`'s rows and counts.
    figures : list of Path
        The PNG files written (:func:`~.plots.plot_sweep`).
    text : str
        The summary: the cases, how many ran, came from the cache or were refused, and the files written.
    """

    result: SweepResult
    figures: list[Path]
    text: str


def sweep_study(grid: Grid, out: str | Path, scheduler: str | None = None, engine: str = "fmu",
                workers: int | None = None, progress: bool = False) -> SweepStudy:
    """Run every case of ``grid`` on Dask, write ``out/sweep.csv`` and the figures, and sum them up.

    Parameters
    ----------
    grid : Grid
        The cases (:func:`~.grid.load_grid`).
    out : path-like
        The output folder (``sweep.csv``, the cache, the figures).
    scheduler : str, optional
        The address of an existing Dask scheduler (default: a local cluster).
    engine : {"fmu", "monolithic"}, optional
        How each case is run (:func:`~.cases.run_case`).
    workers : int, optional
        The local cluster's size (default: one worker per core).
    progress : bool, optional
        Show a progress bar.

    Returns
    -------
    SweepStudy

    Raises
    ------
    ValueError
        For an unknown ``engine``.
    OSError
        If the scheduler cannot be reached (distributed raises OSError and its subclasses).
    """
    res = run_sweep(grid, out, scheduler=scheduler, engine=engine, workers=workers, progress=progress)
    figures = plot_sweep(out, grid, res.rows)
    ok = sum(r.get("status") == "ok" for r in res.rows)
    text = (f"\n{len(res.rows)} cases ({res.computed} run, {res.cached} from the cache, {res.builds} configurations "
            f"built): {ok} ok, {len(res.rows) - ok} refused or invalid; {res.csv}"
            + "".join(f", {p.name}" for p in figures))
    return SweepStudy(res, figures, text)
