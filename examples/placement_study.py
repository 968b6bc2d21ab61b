"""Where should the patch go? Every node-aligned patch position, two patch lengths, 4- and 16-element beams.

    python examples/placement_study.py [--quick] [--engine monolithic|fmu]

A sweep (smartbeam.studies.sweep, on a local Dask cluster) of the reference beam with the patch at every
element node that leaves room for it, 7.5 cm and 15 cm long, on the 4- and the 16-element mesh, each
controlled by pole placement (the study's law) designed on the balanced model (the study's method) and on
the modal one. It prints, per mesh and length, where the patch works best (least ∫w² dt of the 1 cm
release over 10 s) and ranks the positions against the mode-1 Hankel singular value of the patch (how
strongly it drives and senses the mode that carries the tip displacement), next to the study's
element-2-versus-element-4 result -- every statement computed from the rows. Writes placement_study.csv
and placement_study.png.
"""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import numpy as np  # noqa: E402

from smartbeam.studies.sweep import Grid, expand, run_sweep  # noqa: E402
from _common import save  # noqa: E402

BEAM_LENGTH = 0.3
LENGTHS = (0.075, 0.15)


def cases(meshes=(4, 16), methods=("balanced", "modal")):
    out = []
    for n in meshes:
        le = BEAM_LENGTH / n
        for length in LENGTHS:
            starts = [round(k * le, 12) for k in range(n) if round(k * le + length, 12) <= BEAM_LENGTH + 1e-12]
            for start in starts:
                for method in methods:
                    out.append({"n_elements": n, "piezo_length": length, "piezo_start": start,
                                "reduction_method": method})
    return out


def _rank(x):
    return np.argsort(np.argsort(x))


def conclusions(grid, rows):
    """Per mesh, length and design model: the best and the worst position by ∫w², and how well mode 1's Hankel
    singular value ranks the positions (Spearman's rank correlation with ∫w²: −1 would mean the stronger the
    patch couples to mode 1, the smaller the response). All from the rows."""
    lines = []
    table = {}
    refused = []
    for case, row in zip(expand(grid), rows):
        p = case.params
        if row.get("status") == "ok":
            table.setdefault((p["n_elements"], p["piezo_length"], p["reduction_method"]), []).append((p, row))
        else:
            refused.append(f"{p['n_elements']} elements, {100 * p['piezo_length']:g} cm "
                           f"at x_s = {p['piezo_start']:.4f} m, {p['reduction_method']}: {row.get('status')}")
    for (n, length, method), items in sorted(table.items()):
        items.sort(key=lambda pr: pr[0]["piezo_start"])
        ise = np.array([r["integral_w2"] for _, r in items])
        hsv = np.array([r["hsv_mode1"] for _, r in items])
        best, worst = items[int(np.argmin(ise))], items[int(np.argmax(ise))]
        # Spearman over fewer than 5 positions can take only a few coarse values: not stated
        rho = float(np.corrcoef(_rank(ise), _rank(hsv))[0, 1]) if len(items) >= 5 else float("nan")
        ts = best[1]["settling_time_s"]
        lines.append(f"{n:2d} elements, patch {100 * length:4.1f} cm, {method:8s} design: best at x_s = "
                     f"{best[0]['piezo_start']:.4f} m (∫w² {best[1]['integral_w2']:.3g} m²s, settling "
                     + (f"{ts:.2f} s" if ts is not None else "not within 10 s")
                     + f"), worst at {worst[0]['piezo_start']:.4f} m "
                     f"({worst[1]['integral_w2'] / best[1]['integral_w2']:.1f}"
                     f"x the best)" + (f"; rank correlation of ∫w² with the mode-1 Hankel s.v. {rho:+.2f} over "
                                       f"{len(items)} positions" if np.isfinite(rho) else ""))
    study = {p["piezo_start"]: r for (n, length, method), items in table.items() if (n, length, method) ==
             (4, 0.075, "balanced") for p, r in items}
    if 0.075 in study and 0.225 in study:
        lines.append(f"The study's comparison (4 elements, 7.5 cm, balanced): element 2 ∫w² "
                     f"{study[0.075]['integral_w2']:.3g} m²s, element 4 {study[0.225]['integral_w2']:.3g} m²s -- "
                     + ("element 2 better, as the study found" if study[0.075]["integral_w2"] <
                        study[0.225]["integral_w2"] else "element 4 better, against the study"))
    lines += [f"not run (refused or invalid): {r}" for r in refused]
    return lines, table


def run(show_plot=False, fmu_dir=None, out_dir=None, quick=False, engine="monolithic", client=None):
    """The study (``quick``: the 4-element beam only). Returns the sweep's rows."""
    grid = Grid(beam={}, controller={}, cases=tuple(cases(meshes=(4,) if quick else (4, 16))), stop_time=10.0)
    out = Path(out_dir) if out_dir else Path("results")
    res = run_sweep(grid, out / "placement_study", engine=engine, workers=None, client=client)
    lines, table = conclusions(grid, res.rows)
    print("\n".join(lines))
    (out / "placement_study.csv").write_text((out / "placement_study" / "sweep.csv").read_text())
    if show_plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        for (n, length, method), items in sorted(table.items()):
            xs = [p["piezo_start"] for p, _ in items]
            axes[0].plot(xs, [r["integral_w2"] for _, r in items], marker="o", ms=3, lw=1,
                         label=f"{n} el., {100 * length:g} cm, {method}")
            axes[1].plot(xs, [r["hsv_mode1"] for _, r in items], marker="o", ms=3, lw=1)
        axes[0].set_yscale("log")
        axes[1].set_yscale("log")
        axes[0].set_ylabel("∫w² dt [m²s]")
        axes[1].set_ylabel("mode-1 Hankel s.v.")
        axes[1].set_xlabel("patch start x_s [m]")
        axes[0].legend(fontsize=6, ncol=2)
        print("figure:", save(fig, "placement_study.png", out_dir))
    return res.rows


if __name__ == "__main__":
    run(show_plot=True, quick="--quick" in sys.argv, engine="fmu" if "--engine=fmu" in sys.argv
        or ("--engine" in sys.argv and sys.argv[sys.argv.index("--engine") + 1] == "fmu") else "monolithic")
