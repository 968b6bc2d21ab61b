"""The report's prose: the conclusions report.txt (and ``smartbeam report``) states in words."""
from __future__ import annotations

import numpy as np

from smartbeam.studies.report.runs import CaseResult

__all__ = ["conclusion", "law_conclusion"]


def _settles(t: float, stop: float) -> str:
    return f"settles in {t:.3f} s" if np.isfinite(t) else f"does not settle within {stop:g} s"


def law_conclusion(cases: list[CaseResult]) -> str:
    """Per patch position: the law that settles fastest, those refused, those no better than open loop.

    Parameters
    ----------
    cases : list of CaseResult
        The report's cases, with their law rows (:attr:`~.runs.CaseResult.laws`).

    Returns
    -------
    str
        One line per case.
    """
    out = []
    for c in cases:
        ran = [r for r in c.laws if r.result is not None]
        settled = [r for r in ran if np.isfinite(r.settling)]
        refused = [r.label for r in c.laws if r.result is None]
        worse = [r.label for r in ran if r.ise >= c.ise_open]
        text = f"Element {c.element}: "
        if settled:
            best = min(settled, key=lambda r: r.settling)
            text += (f"{best.label} settles fastest ({best.settling:.2f} s, "
                     f"{c.open_settling / best.settling:.0f}x faster than open loop)")
        else:
            text += f"no law settles within {c.stop_time:g} s"
        if refused:
            text += f"; refused as unstable with the full plant: {', '.join(refused)}"
        if worse:
            text += f"; no better than open loop by integral w^2: {', '.join(worse)}"
        out.append(text + ".")
    return "\n".join(out)


def conclusion(cases: list[CaseResult]) -> str:
    """What the study's runs say about the patch positions (elements 2 and 4) and the design models.

    Parameters
    ----------
    cases : list of CaseResult
        The report's cases.

    Returns
    -------
    str
        The conclusion as one paragraph; empty unless both element 2 and element 4 are among ``cases``.
    """
    by = {c.element: c for c in cases}
    e2, e4 = by.get(2), by.get(4)
    if e2 is None or e4 is None:
        return ""
    stop = e2.stop_time
    t2, t4 = e2.closed_settling["balanced"], e4.closed_settling["balanced"]
    better = (np.isfinite(t2) and not np.isfinite(t4)) or (np.isfinite(t2) and np.isfinite(t4) and t2 < t4)
    lines = []
    if not np.isfinite(t2) and not np.isfinite(t4):
        i2, i4 = e2.ise_closed["balanced"], e4.ise_closed["balanced"]
        lines.append(f"With the study's (balanced) design neither patch position settles within {stop:g} s; by "
                     f"∫w² dt the patch on element {2 if i2 < i4 else 4} does better ({i2:.3e} against {i4:.3e} "
                     "m²s for elements 2 and 4).")
    elif better:
        lines.append(f"With the study's (balanced) design the patch on element 2 suppresses vibration better than on "
                     f"element 4: element 2 {_settles(t2, stop)}, element 4 {_settles(t4, stop)}.")
    else:
        lines.append(f"Our physics does NOT confirm the study here: with the balanced design element 2 "
                     f"{_settles(t2, stop)}, element 4 {_settles(t4, stop)}.")
    lines.append(f"With modal designs element 2 {_settles(e2.closed_settling['modal'], stop)}, element 4 "
                 f"{_settles(e4.closed_settling['modal'], stop)}; by ∫w² dt over {stop:g} s they are "
                 f"{e2.ise_closed['modal']:.3e} and {e4.ise_closed['modal']:.3e} m²s.")
    for c in (e2, e4):
        dropped = c.retained["balanced"][1]
        if not dropped:
            continue
        worse = c.ise_closed["balanced"] > c.ise_open
        lines.append(
            f"For element {c.element}, balanced truncation keeps modes {list(c.retained['balanced'][0])} and drops "
            f"lower mode(s) {list(dropped)}"
            + (", among them mode 1, which dominates the tip displacement" if 1 in dropped else "")
            + "; the first mode's decay rate goes from "
            f"{c.open_first_decay:.4f} 1/s open loop to {c.first_decay['balanced']:.4f} 1/s, and ∫w² dt is "
            f"{c.ise_closed['balanced']:.3e} m²s against {c.ise_open:.3e} m²s open loop: "
            + ("the balanced design is WORSE THAN NO CONTROL." if worse else
               "the balanced design does less than it should.")
            + f" The modal design, which keeps modes {list(c.retained['modal'][0])}, gives "
            f"{c.ise_closed['modal']:.3e} m²s and a first-mode decay rate of {c.first_decay['modal']:.4f} 1/s.")
    return " ".join(lines)
