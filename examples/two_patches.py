"""Where should two patches go? Every pair of positions of two 7.5 cm patches on the 16-element reference beam.

    python examples/two_patches.py [--quick] [--engine fmu]

A sweep (smartbeam.studies.sweep, on a local Dask cluster; the monolithic engine, or with ``--engine fmu`` the
standalone FMUs of two pairs built for every layout: the same rows to the FMUs' round-off) of the reference
beam, 16 elements, with two 7.5 cm sensor/actuator pairs at every pair of node-aligned
positions that do not overlap, against the best single 15 cm patch (the same piezo volume) and the best single
7.5 cm patch. Each case is controlled by pole placement, LQG and PID, designed on the balanced model of order 6
(the study's method and order) and checked against the full plant; each runs the 1 cm release for 10 s.

It prints, per law, the best two-patch layout by ∫w² dt against the best single patches, with its settling time
and peak voltage, and why it works: which modes each of its patches controls, from the modal placement measures
of each patch alone (its Hankel singular value per mode, Hać & Liu 1993) -- every statement computed from the
rows. Writes two_patches.csv and two_patches.png (∫w² over both patches' positions, one panel per law).
``--quick``: positions two elements apart and 2 s runs (the test's).
"""
import sys
from pathlib import Path

import numpy as np

from smartbeam.runtime.config import SmartBeamConfig, reference_config
from smartbeam.design.placement import placement_measures
from smartbeam.studies.sweep import Grid, expand, run_sweep

N_ELEMENTS = 16
LE = 0.3 / N_ELEMENTS  # element length [m]
SHORT, LONG = 4, 8  # patch lengths in elements: 7.5 cm and 15 cm
LAWS = ("pole_placement", "lqg", "pid")


def _x(node):
    return round(node * LE, 12)


def cases(stride=1, laws=LAWS):
    """The study's cases: two 7.5 cm patches (pair 1 the nearer to the clamp), one 15 cm, one 7.5 cm."""
    out = []
    for law in laws:
        for i in range(0, N_ELEMENTS - 2 * SHORT + 1, stride):
            for j in range(i + SHORT, N_ELEMENTS - SHORT + 1, stride):
                out.append({"n_elements": N_ELEMENTS, "piezo_start[1]": _x(i), "piezo_length[1]": _x(SHORT),
                            "piezo_start[2]": _x(j), "piezo_length[2]": _x(SHORT), "control_law": law})
        for length in (LONG, SHORT):
            for i in range(0, N_ELEMENTS - length + 1, stride):
                out.append({"n_elements": N_ELEMENTS, "piezo_start": _x(i), "piezo_length": _x(length),
                            "control_law": law})
    return out


def _layout(p):
    if "piezo_start[1]" in p:
        return ("two", p["piezo_start[1]"], p["piezo_start[2]"])
    return ("long" if round(p["piezo_length"] / LE) == LONG else "short", p["piezo_start"], None)


def _describe(layout):
    kind, a, b = layout
    if kind == "two":
        return f"two 7.5 cm patches at {a:.4f}..{a + SHORT * LE:.4f} m and {b:.4f}..{b + SHORT * LE:.4f} m"
    n = LONG if kind == "long" else SHORT
    return f"one {n * LE * 100:g} cm patch at {a:.4f}..{a + n * LE:.4f} m"


def _modes_of(start):
    """A 7.5 cm patch's Hankel singular value per mode (1-3) on its own, relative to its largest."""
    cfg = SmartBeamConfig.from_parameters({"n_elements": N_ELEMENTS, "piezo_start": start,
                                           "piezo_length": SHORT * LE}, reference_config(2))
    m = placement_measures(cfg, 3)
    return np.array([m[f"hsv_mode{i}"] for i in (1, 2, 3)])


def conclusions(grid, rows):
    """Per law: the best layout of each kind by ∫w², and why the best pair works (from the rows)."""
    table = {}
    refused = []  # (law, start 1, start 2) of the two-patch cases not run
    others = 0
    for case, row in zip(expand(grid), rows):
        p = case.params
        if row.get("status") != "ok":
            layout = _layout(p)
            if layout[0] == "two":
                refused.append((p["control_law"], layout[1], layout[2]))
            else:
                others += 1
            continue
        table.setdefault(p["control_law"], {}).setdefault(_layout(p)[0], []).append((_layout(p), row))
    lines, best = [], {}
    for law in LAWS:
        kinds = table.get(law, {})
        if "two" not in kinds:
            continue
        top = {k: min(v, key=lambda lr: lr[1]["integral_w2"]) for k, v in kinds.items()}
        best[law] = top
        lines.append(f"{law}:")
        for kind in ("two", "long", "short"):
            if kind not in top:
                continue
            layout, r = top[kind]
            ts = r["settling_time_s"]
            lines.append(f"  best {_describe(layout)}: ∫w² {r['integral_w2']:.3g} m²s, settling "
                         + (f"{ts:.2f} s" if ts is not None else "not within the run")
                         + f", peak {r['peak_voltage']:.0f} V, design modes {r['retained_modes']}")
        two = top["two"][1]["integral_w2"]
        for kind, name in (("long", "the best single 15 cm patch"), ("short", "the best single 7.5 cm patch")):
            if kind in top:
                ratio = top[kind][1]["integral_w2"] / two
                lines.append(f"  the best two patches leave {1 / ratio:.2f}x the ∫w² of {name}")
        (_, a, b), _ = top["two"]
        ha, hb = _modes_of(a), _modes_of(b)
        lines.append(f"  why: Hankel singular values of modes 1/2/3, each patch alone, relative to mode 1 of the "
                     f"patch at {a:.4f} m: {_ratios(ha / ha[0])} there, {_ratios(hb / ha[0])} at {b:.4f} m")
    if refused or others:
        lines.append(f"{len(refused) + others} case(s) refused (see the CSV's status column): "
                     + ", ".join(f"{law} at {a:.4f} + {b:.4f} m" for law, a, b in refused)
                     + (f"{', ' if refused else ''}{others} single-patch" if others else ""))
    return lines, table, refused


def _ratios(h):
    return " / ".join(f"{v:.3g}" for v in h)


def run(show_plot=False, fmu_dir=None, out_dir=None, quick=False, client=None, engine="monolithic"):
    """The study (``quick``: every second position, 2 s runs; ``engine``: the sweep's). Returns the sweep's rows."""
    grid = Grid(beam={}, controller={}, cases=tuple(cases(stride=2 if quick else 1)),
                stop_time=2.0 if quick else 10.0)
    out = Path(out_dir) if out_dir else Path("results")
    res = run_sweep(grid, out / "two_patches", engine=engine, workers=None, client=client)
    lines, table, refused = conclusions(grid, res.rows)
    print("\n".join(lines))
    (out / "two_patches.csv").write_text((out / "two_patches" / "sweep.csv").read_text())
    if show_plot:
        print("figure:", _plot(table, refused, out_dir))
    return res.rows


def _plot(table, refused, out_dir):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    laws = [law for law in LAWS if "two" in table.get(law, {})]
    fig, axes = plt.subplots(1, len(laws), figsize=(4.2 * len(laws) + 1.2, 4.8), squeeze=False,
                             layout="constrained")
    values = [r["integral_w2"] for law in laws for _, r in table[law]["two"]]
    norm = LogNorm(vmin=min(values), vmax=max(values))
    nodes = np.arange(N_ELEMENTS + 2) * LE - LE / 2  # cell edges around each node
    im = None
    for ax, law in zip(axes[0], laws):
        M = np.full((N_ELEMENTS + 1, N_ELEMENTS + 1), np.nan)
        for (_, a, b), r in table[law]["two"]:
            M[int(round(b / LE)), int(round(a / LE))] = r["integral_w2"]
        im = ax.pcolormesh(nodes, nodes, M, norm=norm, cmap="viridis_r", shading="flat")
        bad = [(a, b) for (lw, a, b) in refused if lw == law]
        if bad:
            ax.plot(*zip(*bad), ls="none", marker="x", ms=7, color="0.35", label="refused: unstable with the plant")
        (_, a, b), r = min(table[law]["two"], key=lambda lr: lr[1]["integral_w2"])
        ax.plot(a, b, ls="none", marker="*", ms=15, color="tab:red", mec="white", label=f"best: {r['integral_w2']:.3g}")
        singles = {k: min(table[law][k], key=lambda lr: lr[1]["integral_w2"])[1]["integral_w2"]
                   for k in ("long", "short") if k in table[law]}
        ax.set_title(law, loc="left", fontsize=11)
        ax.text(0.98, 0.03, "best single patch:\n" + "\n".join(
            f"{'15' if k == 'long' else '7.5'} cm: {v:.3g}" for k, v in singles.items()),
            transform=ax.transAxes, ha="right", va="bottom", fontsize=8)
        ax.set(xlabel="start of patch 1 (nearer the clamp) [m]", ylabel="start of patch 2 [m]", aspect="equal",
               xlim=(-LE / 2, (N_ELEMENTS - 2 * SHORT + 0.5) * LE), ylim=((SHORT - 0.5) * LE,
                                                                          (N_ELEMENTS - SHORT + 0.5) * LE))
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), fontsize=8, frameon=False, ncol=2)
    fig.colorbar(im, ax=axes[0].tolist(), label="∫w² dt of the 1 cm release [m² s]", shrink=0.85)
    fig.suptitle("Two 7.5 cm patches on the 16-element beam: ∫w² dt by position (balanced design, order 6)")
    out = Path(out_dir or "results")
    out.mkdir(parents=True, exist_ok=True)
    fig.savefig(out / "two_patches.png", dpi=100)
    plt.close(fig)
    return out / "two_patches.png"


if __name__ == "__main__":
    run(show_plot=True, quick="--quick" in sys.argv,
        engine=sys.argv[sys.argv.index("--engine") + 1] if "--engine" in sys.argv[:-1] else "monolithic")
