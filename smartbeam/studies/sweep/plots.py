"""A sweep's figures (:func:`plot_sweep`): the placement curve and a heatmap (matplotlib's object
interface: no pyplot, no backend chosen for the caller)."""
from __future__ import annotations

import io
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from smartbeam.studies.sweep.cache import atomic_bytes
from smartbeam.studies.sweep.grid import Grid, iter_cases

if TYPE_CHECKING:
    from smartbeam.studies.sweep.results import Rows

__all__ = ["plot_sweep"]


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _save_figure(fig, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, dpi=110, format="png")
    atomic_bytes(path, buf.getvalue())


def plot_sweep(out: str | Path, grid: Grid, rows: list[dict] | Rows) -> list[Path]:
    """The sweep's figures (PNG in ``out``): with ``piezo_start`` varied, the placement curve -- each metric
    against the patch position, one line per control law (and patch length); with two numeric parameters
    varied, a heatmap of ``integral_w2`` over them (the others at their first value).

    Parameters
    ----------
    out : path-like
        The folder the figures are written to.
    grid : Grid
        The sweep's grid.
    rows : list of dict or Rows
        The sweep's rows, in case order.

    Returns
    -------
    list of Path
        The figures written (``placement.png``, ``heatmap.png``; none if neither applies).
    """
    out = Path(out)
    figures = []
    if "piezo_start" in grid.varied:
        metrics = [("integral_w2", "∫w² dt [m²s]"), ("settling_time_s", "2 % settling [s]"),
                   ("hsv_mode1", "mode-1 Hankel s.v."), ("peak_voltage", "peak |u| [V]")]
        others = [n for n in grid.varied if n != "piezo_start"]
        fig = Figure(figsize=(8, 2.4 * len(metrics)))
        axes = fig.subplots(len(metrics), 1, sharex=True)
        groups: dict = {}
        for case, row in zip(iter_cases(grid), rows):
            if row.get("status") != "ok" or "piezo_start" not in case.params:
                continue
            label = ", ".join(f"{n}={case.params[n]}" for n in others if n in case.params) or "all"
            groups.setdefault(label, []).append((case.params["piezo_start"], row))
        for ax, (key, name) in zip(axes, metrics):
            for label, pts in sorted(groups.items()):
                pts.sort(key=lambda p: p[0])
                xs = [p for p, r in pts if r.get(key) is not None]
                ys = [r[key] for _, r in pts if r.get(key) is not None]
                if xs:
                    ax.plot(xs, ys, marker="o", ms=3, lw=1, label=label)
            ax.set_ylabel(name, fontsize=8)
            if key in ("integral_w2", "hsv_mode1"):
                ax.set_yscale("log")
        axes[0].legend(fontsize=6, ncol=2)
        axes[-1].set_xlabel("patch start x_s [m] (unsettled or refused cases left out)")
        fig.tight_layout()
        figures.append(out / "placement.png")
        _save_figure(fig, figures[-1])
    numeric = [n for n in grid.varied if not grid.cases and _numeric((grid.beam | grid.controller)[n])]
    if len(numeric) >= 2:
        a, b = numeric[:2]
        va, vb = (grid.beam | grid.controller)[a], (grid.beam | grid.controller)[b]
        first = {n: (grid.beam | grid.controller)[n][0] for n in grid.varied if n not in (a, b)}
        Z = np.full((len(vb), len(va)), np.nan)
        ia, ib = {v: i for i, v in reversed(list(enumerate(va)))}, {v: i for i, v in reversed(list(enumerate(vb)))}
        for case, row in zip(iter_cases(grid), rows):
            if all(case.params[n] == v for n, v in first.items()) and row.get("integral_w2") is not None:
                Z[ib[case.params[b]], ia[case.params[a]]] = row["integral_w2"]
        fig = Figure(figsize=(6, 4.5))
        ax = fig.subplots()
        im = ax.imshow(np.log10(Z), origin="lower", aspect="auto", cmap="viridis")
        ax.set_xticks(range(len(va)), [f"{v:g}" for v in va], fontsize=7)
        ax.set_yticks(range(len(vb)), [f"{v:g}" for v in vb], fontsize=7)
        ax.set_xlabel(a)
        ax.set_ylabel(b)
        ax.set_title("log10 ∫w² dt" + (f" ({', '.join(f'{n}={v}' for n, v in first.items())})" if first else ""),
                     fontsize=8)
        fig.colorbar(im, ax=ax)
        fig.tight_layout()
        figures.append(out / "heatmap.png")
        _save_figure(fig, figures[-1])
    return figures
