"""A sweep's results: its rows in case order, held compactly (:class:`Rows`), and its files (``sweep.csv``,
and ``sweep.parquet`` with pyarrow). Each case gives one row: the varied parameters, the first three
natural frequencies, the retained modes, the closed loop's stability with the full plant and its largest
pole modulus, the release's 2 % settling time, ``∫w² dt``, the peak voltage, the actuator energy
``∫u² dt``, a status, and a placement measure of the first three modes
(:func:`smartbeam.design.placement.placement_measures`, Hać & Liu 1993).
"""
from __future__ import annotations

import csv
import sys
from dataclasses import dataclass
from pathlib import Path

from smartbeam.cosim.master import atomic_write
from smartbeam.studies.sweep.cache import atomic_bytes
from smartbeam.studies.sweep.grid import Grid, iter_cases

__all__ = ["COLUMNS", "SweepResult", "Rows", "write_sweep"]

#: The result columns after the varied parameters.
COLUMNS = ("f1_hz", "f2_hz", "f3_hz", "retained_modes", "stable", "max_pole_radius", "settling_time_s",
           "integral_w2", "peak_voltage", "actuator_energy",
           *(f"{m}_mode{i}" for i in (1, 2, 3) for m in ("ctrb", "obsv", "hsv")), "status")


@dataclass
class SweepResult:
    """What :func:`~.scheduler.run_sweep` returns.

    Parameters
    ----------
    rows : list of dict or Rows
        One dict per case, in case order (a sequence of dicts, stored compactly).
    computed : int
        Cases run by this call.
    cached : int
        Cases taken from the cache.
    builds : int
        Configurations built by this call.
    csv : Path or None, optional
        The ``sweep.csv`` written.
    """

    rows: list | Rows  # one dict per case, in case order (a sequence of dicts, stored compactly)
    computed: int  # cases run by this call
    cached: int  # cases taken from the cache
    builds: int  # configurations built by this call
    csv: Path | None = None


class Rows:
    """The rows of a sweep in case order, compactly: each a tuple of :data:`COLUMNS` values (a column a row
    lacks is a marker), read back as a dict; cases with identical parameters share one tuple. A sequence of
    dicts to the caller (indexing, iteration, ``==`` with a list of dicts).

    Parameters
    ----------
    n : int
        The number of cases (rows not set yet read as None).
    """

    _NONE = object()  # a column the row does not have

    def __init__(self, n: int):
        self._rows: list = [None] * n

    def pack(self, row: dict):
        """``row`` stored compactly (what :meth:`set` takes).

        Parameters
        ----------
        row : dict
            A sweep row.

        Returns
        -------
        tuple or dict
            A tuple of :data:`COLUMNS` values, or a copy of ``row`` if it has a column not among them.
        """
        if not set(row) <= _COLUMN_SET:
            return dict(row)  # not a row of this module's: kept as it is
        status = row.get("status")
        return tuple(sys.intern(status) if c == "status" and isinstance(status, str) and len(status) < 64
                     else row.get(c, self._NONE) for c in COLUMNS)

    def set(self, index: int, packed) -> None:
        """Set the row of case ``index``.

        Parameters
        ----------
        index : int
            The case's index.
        packed : tuple or dict
            The row as :meth:`pack` gives it (one object may be shared by several cases).
        """
        self._rows[index] = packed

    def _dict(self, packed) -> dict | None:
        if packed is None or isinstance(packed, dict):
            return packed
        return {c: v for c, v in zip(COLUMNS, packed) if v is not self._NONE}

    def __len__(self) -> int:
        return len(self._rows)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self._dict(p) for p in self._rows[i]]
        return self._dict(self._rows[i])

    def __iter__(self):
        return (self._dict(p) for p in self._rows)

    def __eq__(self, other):
        try:
            return len(self) == len(other) and all(a == b for a, b in zip(self, other))
        except TypeError:
            return NotImplemented

    def __repr__(self) -> str:
        return f"<{len(self)} sweep rows>"


_COLUMN_SET = frozenset(COLUMNS)


def write_sweep(out: Path, grid: Grid, rows) -> Path:
    """``sweep.csv`` written as a stream (through a temporary file, replaced atomically), and
    ``sweep.parquet`` with pyarrow.

    Parameters
    ----------
    out : Path
        The folder written to (made if missing).
    grid : Grid
        The sweep's grid (its varied parameters are the first columns).
    rows : list of dict or Rows
        The rows, in case order.

    Returns
    -------
    Path
        ``sweep.csv``.
    """
    names = grid.varied
    path = out / "sweep.csv"
    out.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([*names, *COLUMNS])
        for case, row in zip(iter_cases(grid), rows):
            w.writerow([case.params.get(n, "") for n in names] + ["" if row.get(c) is None else row.get(c)
                                                                   for c in COLUMNS])
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return path
    table = {n: [c.params.get(n) for c in iter_cases(grid)] for n in names}
    table.update({col: [row.get(col) for row in rows] for col in COLUMNS})
    sink = pa.BufferOutputStream()
    pq.write_table(pa.table(table), sink)
    atomic_bytes(out / "sweep.parquet", sink.getvalue().to_pybytes())
    return path
