"""The ``smartbeam`` command line.

A user's mistake (a bad name or value, a missing or unreadable file, an
output path that is a file) is one clear line on stderr, naming what the
user typed, and exit code 2; it is caught where the user's input enters and
raised as :class:`UserError`. Anything else is a bug and shows its traceback.
"""
from __future__ import annotations

import argparse
import sys
import warnings

from smartbeam import __version__
from smartbeam.studies.text import table as _table

__all__ = ["main", "UserError"]


class UserError(Exception):
    """An error the user can fix: printed as one line, exit code 2."""


def _user(what: str, exc: Exception) -> UserError:
    """A user error about ``what`` from a validation error (internal class names as the user's)."""
    from smartbeam.runtime.config import flat_names

    text = flat_names(" ".join(str(exc).split())).replace("ControllerSettings.", "")
    return UserError(f"{what}: {text}" if what else text)


def _out_dir(path: str, flag: str = "--out"):
    """``path`` as an output folder: refused at once if it names an existing file."""
    from pathlib import Path

    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UserError(f"{flag} {path}: exists and is not a folder")
    # a folder that cannot be made is the user's to fix, found before anything runs: made and removed again
    missing = []
    q = p.absolute()
    while not q.exists() and q != q.parent:
        missing.append(q)
        q = q.parent
    try:
        if missing:
            p.mkdir(parents=True)
    except OSError as exc:
        raise UserError(f"{flag} {path}: cannot create it ({exc.strerror or exc})") from None
    finally:
        for d in missing:
            try:
                d.rmdir()
            except OSError:
                pass
    return p


def _cmd_info(args) -> int:
    import numpy as np

    from smartbeam.design.compensator import closed_loop_poles, design_compensator
    from smartbeam.runtime.config import ControllerSettings, reference_config
    from smartbeam.runtime.fem import natural_frequencies
    from smartbeam.design.reduction import full_modes, reduce_model

    settings = ControllerSettings()
    for element in args.element:
        cfg = reference_config(element)
        omega, zeta = full_modes(cfg)
        f = natural_frequencies(cfg)
        print(f"\nReference case, patch on element {element} of {cfg.mesh.n_elements} "
              f"({cfg.patch.start:g}..{cfg.patch.start + cfg.patch.length:g} m), actuator model {cfg.actuator_model}")
        print(_table(["mode", "f [Hz]", "zeta [-]"], [(i + 1, f"{f[i]:.4f}", f"{zeta[i]:.3e}") for i in range(len(f))]))
        for method in ("balanced", "modal"):
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                red = reduce_model(cfg, settings.reduction_order, method)
            print(f"\n{method} truncation to order {red.order}: retained modes {list(red.retained_modes)}"
                  + (f"  -- DROPPED lower mode(s) {list(red.dropped_low_modes)}" if red.dropped_low_modes else ""))
            print(_table(["mode", "f_full [Hz]", "f_reduced [Hz]", "zeta_reduced", "rel. f error"],
                         [(m.mode, f"{m.full_frequency_hz:.4f}", f"{m.reduced_frequency_hz:.4f}",
                           f"{m.damping_ratio:.3e}", f"{m.relative_frequency_error:.2e}") for m in red.retained]))
            comp = design_compensator(red.A, red.B, red.C, settings)
            cl = closed_loop_poles(cfg, comp)
            rows = [(f"{z.real:+.6f}{z.imag:+.6f}j", f"{abs(z):.6f}") for z in comp.regulator_poles]
            print(f"controller (T_s = {settings.sample_period:g} s, zeta_d = {settings.target_damping_ratio:g}, "
                  f"observer speed {settings.observer_speed:g}): regulator poles (z-plane)")
            print(_table(["pole", "|z|"], rows))
            print(f"largest closed-loop |z| (full plant + compensator): {np.abs(cl).max():.6f}"
                  + ("  (stable)" if np.abs(cl).max() < 1 else "  (UNSTABLE: spillover)"))
    return 0


def _load_design(args):
    from smartbeam.runtime.config import ControllerSettings, SmartBeamConfig
    from smartbeam.studies.configfile import load_config_file

    if getattr(args, "config", None):
        try:
            return load_config_file(args.config)
        except (OSError, ValueError) as exc:  # missing, a folder, unreadable, bad TOML/JSON, bad values
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
            raise _user(f"--config {args.config}", reason) from None
    return SmartBeamConfig(), ControllerSettings()


def _cmd_sweep(args) -> int:
    from pathlib import Path

    try:
        from smartbeam.studies.sweep import load_grid, run_sweep
        import dask.distributed  # noqa: F401
    except ImportError:
        raise UserError("smartbeam sweep needs Dask: pip install -e \".[sweep]\"") from None
    out = _out_dir(args.out)
    grid_path = Path(args.grid)
    if not grid_path.is_file():
        raise UserError(f"--grid {args.grid}: no such file")
    try:
        grid = load_grid(grid_path)
    except (OSError, ValueError) as exc:
        text = str(exc)
        if text.startswith(f"grid {grid_path}: "):
            text = text[len(f"grid {grid_path}: "):]
        raise _user(f"--grid {args.grid}", ValueError(text)) from None
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers {args.workers}: must be >= 1")
    if args.workers is not None and args.scheduler:
        raise UserError("--workers sizes a local cluster: with --scheduler the cluster has its own workers")
    from smartbeam.studies.sweep import plot_sweep

    try:
        res = run_sweep(grid, out, scheduler=args.scheduler, engine=args.engine, workers=args.workers,
                        progress=not args.quiet)
    except OSError as exc:  # the scheduler cannot be reached (distributed raises OSError and its subclasses)
        if not args.scheduler:
            raise
        raise UserError(f"--scheduler {args.scheduler}: cannot connect ({' '.join(str(exc).split())[:200]})") from None
    figures = plot_sweep(out, grid, res.rows)
    ok = sum(r.get("status") == "ok" for r in res.rows)
    print(f"\n{len(res.rows)} cases ({res.computed} run, {res.cached} from the cache, {res.builds} configurations "
          f"built): {ok} ok, {len(res.rows) - ok} refused or invalid; {res.csv}"
          + "".join(f", {p.name}" for p in figures))
    return 0


def _cmd_build(args) -> int:
    from smartbeam.export.pythonfmus import build_fmus

    _out_dir(args.out)
    config, settings = _load_design(args)
    _check_design(config, settings, args.config)
    try:
        build_fmus(args.out, config, settings, check=not args.no_validate, container=args.container,
                   standalone=args.standalone)
    except RuntimeError as exc:
        raise UserError(str(exc).replace("\n", "; ")) from None
    return 0


def _check_design(config, settings, source) -> None:
    """The design settings' checks that need the beam (a reduction order beyond its states, ...), made before
    anything is built: a user error naming the setting, as the file or --param gave it."""
    from smartbeam.design.reduction import _check_order
    from smartbeam.export.pythonfmus import check_design_size

    try:
        check_design_size(config)
    except ValueError as exc:
        raise UserError(f"{f'--config {source}' if source else '--param'}: {exc}") from None
    n_states = 2 * config.mesh.n_elements * 2
    try:
        _check_order(settings.reduction_order, n_states)
    except ValueError as exc:
        where = f"--config {source}" if source else "--param"
        raise UserError(f"{where}: reduction_order = {settings.reduction_order!r} is invalid for this beam: "
                        f"{str(exc).split(': ', 1)[-1]} ({config.mesh.n_elements} elements)") from None


def _cmd_report(args) -> int:
    from smartbeam.studies.report import run_report

    _out_dir(args.out)
    _out_dir(args.fmu_dir, "--fmu-dir")
    if not (args.stop_time > 0 and args.stop_time <= 1e6):
        raise UserError(f"--stop-time {args.stop_time!r}: must be a number of seconds in (0, 1e6]")
    from smartbeam.runtime.config import SmartBeamConfig

    config, settings = _load_design(args)
    if config != SmartBeamConfig():
        raise UserError(f"--config {args.config}: the report is the reference study (the reference beam, patch on "
                        "elements 2 and 4); its [beam] section would be ignored -- give only [controller], or run "
                        "`smartbeam simulate` for another beam")
    _check_design(config, settings, args.config)
    rep = run_report(args.out, args.fmu_dir, args.stop_time, settings, progress=not args.quiet)
    print()
    print(rep["text"])
    print(f"results written to {rep['out']}/ (report.txt, summary.json, CSV of every run, "
          f"{len(rep['figures'])} PNG figures)")
    return 0


def _parse_assignments(items):
    out = {}
    for item in items or []:
        if "=" not in item:
            raise UserError(f"--param {item!r}: expected NAME=VALUE")
        name, value = item.split("=", 1)
        name = name.strip()
        if name in out:
            raise UserError(f"--param {name} is given twice ({name}={out[name]} and {name}={value.strip()}): "
                            "give each parameter once")
        out[name] = value.strip()
    return out


def _typed(var, value: str):
    """A command-line value as the FMU variable ``var`` takes it (Enumerations by item name)."""
    try:
        if var.type == "Real":
            return float(value)
        if var.type == "Integer":
            return int(value)
        if var.type == "Boolean":
            if value.lower() not in ("true", "false", "1", "0"):
                raise ValueError
            return value.lower() in ("true", "1")
        if value not in var.items:
            raise UserError(f"--param {var.name}={value}: must be one of {', '.join(var.items)}")
        return value
    except ValueError:
        raise UserError(f"--param {var.name}={value}: {var.name} = {value!r} is not a valid {var.type}") from None


def _split_assignments(items) -> tuple[dict, dict, dict]:
    """``--param NAME=VALUE`` items, typed and sorted by the interface's one rule
    (:func:`smartbeam.runtime.interface.split_parameters`) into beam, design and run-time parameters."""
    from dataclasses import fields

    from smartbeam.runtime.config import ControllerSettings
    from smartbeam.runtime.interface import DESIGN_ONLY_SETTINGS, by_name, split_parameters

    params = {**by_name("SmartBeam"), **by_name("AvcController")}
    types = {f.name: f.type for f in fields(ControllerSettings)}
    typed = {}
    for name, value in _parse_assignments(items).items():
        var = params.get(name)
        if var is not None and var.causality == "parameter":
            typed[name] = _typed(var, value)
        elif name in DESIGN_ONLY_SETTINGS:
            try:
                typed[name] = int(value) if types[name] in (int, "int") else float(value)
            except ValueError:
                raise UserError(f"--param {name}={value}: {name} = {value!r} is not a valid "
                                f"{'Integer' if types[name] in (int, 'int') else 'Real'}") from None
        else:
            typed[name] = value  # unknown: split_parameters names it and what is allowed
    try:
        return split_parameters(typed)
    except ValueError as exc:
        raise UserError(f"--param: {exc}") from None


def _cmd_simulate(args) -> int:
    from dataclasses import replace
    from pathlib import Path

    import numpy as np

    from smartbeam.design.analysis import integrated_squared, settling_time
    from smartbeam.runtime.config import ControllerSettings, SmartBeamConfig, reference_config
    from smartbeam.cosim.master import CoSimulation, CosimError, write_results_csv
    from smartbeam.export.matched import matched_fmus
    from smartbeam.studies.report import fmt_t

    out = _out_dir(args.out)
    if args.fmu_dir:
        _out_dir(args.fmu_dir, "--fmu-dir")
    if not (0 < args.step <= 10.0):
        raise UserError(f"--step {args.step!r}: must be a number of seconds in (0, 10]")
    if not (args.step <= args.stop_time <= 1e6):
        raise UserError(f"--stop-time {args.stop_time!r}: must lie in [--step, 1e6] s")
    n = round(args.stop_time / args.step)
    if abs(n * args.step - args.stop_time) > 1e-9 * args.stop_time:
        raise UserError(f"--stop-time {args.stop_time!r}: must be a whole number of --step {args.step!r} s")
    from smartbeam.studies.sweep import MAX_SAMPLES

    if n > MAX_SAMPLES:
        raise UserError(f"--stop-time {args.stop_time!r} with --step {args.step!r} is {n:.3g} steps: at most "
                        f"{MAX_SAMPLES:.0e} (the result is held in memory and written as one CSV row per step)")
    element = int(args.case.replace("element", ""))
    fmu_dir = Path(args.fmu_dir) if args.fmu_dir else Path("build/fmus")
    beam_p, design_p, ctrl_p = _split_assignments(args.param)
    if args.open_loop and (design_p or ctrl_p):
        raise UserError(f"--open-loop runs no controller: {', '.join([*design_p, *ctrl_p])} would have no effect")
    try:
        config = SmartBeamConfig.from_parameters(beam_p, reference_config(element))
        settings = replace(ControllerSettings(), **design_p)
    except ValueError as exc:
        raise _user("--param", exc) from None
    if not args.open_loop:
        _check_design(config, settings, None)
    try:
        # a controller designed for this very beam and these settings (built once per configuration)
        fmus = matched_fmus(config, settings, fmu_dir)
        with CoSimulation(fmus["SmartBeam"], False if args.open_loop else fmus["AvcController"]) as cs:
            r = cs.run(args.stop_time, args.step, config.to_parameters(), ctrl_p, progress=True)
    except CosimError as exc:
        raise UserError(str(exc)) from None
    out.mkdir(parents=True, exist_ok=True)
    given = {**beam_p, **design_p, **ctrl_p}
    name = _run_name(args.open_loop, args.case, given)
    write_results_csv(out / name, r)
    w0 = r["tip_displacement"][0]
    print(_table(["quantity", "value"], [
        ("case", (f"patch on element {element}" if config.patch == reference_config(element).patch else
                  f"patch {config.patch.start:g}..{config.patch.start + config.patch.length:g} m")
         + (" (open loop)" if args.open_loop else " (closed loop)")),
        *([] if args.open_loop else [("control law", f"{ctrl_p.get('control_law', settings.control_law)} on the "
                                      f"{ctrl_p.get('reduction_method', settings.reduction_method)} model")]),
        ("parameters set", ", ".join(f"{k}={v}" for k, v in given.items()) or "none (the defaults)"),
        ("FMUs", str(fmus["SmartBeam"].parent)),
        ("initial tip displacement [m]", f"{w0:.6g}"),
        ("2 % settling time [s]", fmt_t(settling_time(r["time"], r["tip_displacement"], w0))),
        ("peak |actuator_voltage| [V]", f"{np.abs(r['actuator_voltage']).max():.3f}"),
        ("integral of w_tip^2 [m^2 s]", f"{integrated_squared(r['time'], r['tip_displacement']):.4e}"),
        ("result file", str(out / name)),
    ]))
    return 0


def _run_name(open_loop: bool, case: str, given: dict) -> str:
    """The result file of a ``simulate`` run: its loop, case and every parameter set (sorted), so that runs
    with other parameters never overwrite each other (``closed_loop_element2.csv`` for the default run)."""
    import re

    parts = [f"{'open' if open_loop else 'closed'}_loop_{case}"]
    for k in sorted(given):
        v = given[k]
        text = repr(v) if isinstance(v, float) else str(v)
        parts.append(f"{k}={re.sub(r'[^A-Za-z0-9.+-]', '_', text)}")
    return "__".join(parts) + ".csv"


def _cmd_regress(args) -> int:
    from pathlib import Path

    from dataclasses import fields

    from smartbeam.runtime.config import ControllerSettings
    from smartbeam.studies.regress import RANGE_TOL, REFERENCE_DIR, SENSITIVITY_MARGIN, compare, run_cases, source_checkout, update

    fmu_dir = Path(args.fmu_dir)
    overrides, design, runtime = _split_assignments(args.param)
    settings_names = {f.name for f in fields(ControllerSettings)}
    for name, value in runtime.items():  # the regression runs the FMUs from their start values: the settings'
        if name not in settings_names:
            raise UserError(f"--param {name}: the regression runs the controller from its build's start values; "
                            f"{name} is not a design setting ({', '.join(sorted(settings_names))})")
        design[name] = value
    ref_dir = Path(args.reference_dir) if args.reference_dir else REFERENCE_DIR
    from smartbeam.cosim.master import CosimError

    if args.update and not args.reference_dir and source_checkout() is None:
        raise UserError("--update would rewrite the references inside the installed package: give "
                        "--reference-dir DIR, or run it from a source checkout")
    if args.update and args.fmus:
        raise UserError("--update rewrites every reference from the FMUs in --fmu-dir: give no FMU files with it")
    if args.update and (overrides or design):
        raise UserError("--update records the reference case: give no --param with it")
    _out_dir(args.fmu_dir, "--fmu-dir")
    from smartbeam.studies.regress import classify_fmus

    try:
        classify_fmus(args.fmus)  # the user's FMU files: ours, and for a reference case?
        ControllerSettings(**design)  # the design settings: valid?
    except ValueError as exc:
        raise _user("", exc) from None
    try:
        results = run_cases(fmu_dir, overrides, args.fmus, design)
    except CosimError as exc:  # an FMU refused a --param value: the FMU's own message
        raise UserError(str(exc)) from None
    for element, paths in sorted(results.get("fmus", {}).items()):
        where = sorted({str(p.parent) for p in paths.values()})
        if where != [str(fmu_dir)]:
            print(f"element {element}: ran the FMUs in {', '.join(where)} (built for the case; those in "
                  f"{fmu_dir} were not)", file=sys.stderr)
    if args.update:
        for line in update(results, fmu_dir, ref_dir):
            print(line)
        print(f"references written to {ref_dir}")
        return 0
    if not (ref_dir / "reference.json").is_file():
        raise UserError(f"no references in {ref_dir}: run `smartbeam regress --update` first")
    rows = compare(results, ref_dir)
    sens = results.get("sensitivity", {})
    print(_table(["case", "signal", "outliers", "max dev / range", "round-off sensitivity", "result"],
                 [(c, s, f"{f:.1%}", f"{d:.2e}", f"{sens[c][s]:.1e}" if c in sens else "-", "pass" if ok else "FAIL")
                  for c, s, f, d, ok in rows]))
    worst = max((v for case in sens.values() for v in case.values()), default=0.0)
    if worst * SENSITIVITY_MARGIN > RANGE_TOL:
        raise UserError(f"not conclusive: the closed loop's own round-off sensitivity here ({worst:.1e} of range) "
                        f"is within 1/{SENSITIVITY_MARGIN:g} of the tolerance {RANGE_TOL:g}")
    print(f"closed loops' round-off sensitivity (a 4-ulp change of the initial state): at most {worst:.1e} of "
          f"range, {RANGE_TOL / max(worst, 1e-300):.0e} times below the tolerance {RANGE_TOL:g}")
    failed = [f"{c}.{s}" for c, s, _, _, ok in rows if not ok]
    if failed:
        print(f"REGRESSION in {len(failed)} signal(s): {', '.join(failed)}", file=sys.stderr)
        return 1
    print(f"all {len(rows)} signals within tolerance")
    return 0


def _cmd_host_env(args) -> int:
    from smartbeam.cosim.hostenv import host_environment

    for line in host_environment(shell=args.shell):
        print(line)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="smartbeam",
        description="Smart piezoelectric cantilever beam and its vibration controller as FMI 2.0 Co-Simulation FMUs.",
    )
    parser.add_argument("--version", action="version", version=f"smartbeam {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    p = sub.add_parser("info", help="print natural frequencies, retained modes and controller poles",
                       description="Print the reference case's natural frequencies [Hz], the modes each reduction "
                                   "retains and the controller's poles, as tables.")
    p.add_argument("--element", type=int, nargs="+", default=[2, 4], choices=[1, 2, 3, 4],
                   help="patch position(s): element number of 4 (default: 2 4)")
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("build", help="build SmartBeam.fmu, AvcController.fmu and SmartBeamAVC.ssp",
                       description="Build both FMUs, complete their model descriptions and validate them with FMPy; "
                                   "write the closed loop as the SSP SmartBeamAVC.ssp (validated against FMPy's "
                                   "SSP schema) and, with --container, as one FMPy container FMU SmartBeamAVC.fmu.")
    p.add_argument("--out", default="build/fmus", help="output folder (default: build/fmus)")
    p.add_argument("--config", help="TOML or JSON file describing another beam ([beam]) and design ([controller])")
    p.add_argument("--no-validate", action="store_true", help="skip FMPy validation of the two FMUs")
    p.add_argument("--container", action="store_true",
                   help="also build the closed loop as one container FMU SmartBeamAVC.fmu (fmpy.container_fmu)")
    p.add_argument("--standalone", action="store_true",
                   help="also write standalone/SmartBeam.fmu and standalone/AvcController.fmu: the same model as "
                        "C-source FMUs that need no Python at the importer (compiled with the system C compiler)")
    p.set_defaults(func=_cmd_build)

    p = sub.add_parser("sweep", help="a design study: the full factorial of a grid, co-simulated on Dask",
                       description="Run every case of GRID.toml ([beam] and [controller] lists of values, or [[case]] "
                                   "tables; stop_time, step_size) and write one row per case to OUT/sweep.csv: "
                                   "frequencies, retained modes, stability, settling, integral of w^2, peak voltage, "
                                   "actuator energy, placement measures and a status. Needs the [sweep] extra.")
    p.add_argument("--grid", required=True, help="the grid file (TOML or JSON)")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler (default: a local cluster)")
    p.add_argument("--engine", choices=("fmu", "monolithic"), default="fmu",
                   help="fmu: co-simulate the standalone C FMUs of each configuration (default); monolithic: the "
                        "same model and design in one process")
    p.add_argument("--workers", type=int, help="local cluster size (default: one worker per core)")
    p.add_argument("--out", default="results/sweep", help="output folder (default: results/sweep)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("report", help="the main job: build the FMUs if missing, co-simulate, print and plot",
                       description="Reference-case report: natural frequencies, retained modes, controller poles, "
                                   "open/closed-loop 2%% settling times [s] and peak actuator voltage [V] for the "
                                   "patch on element 2 and on element 4, from FMPy co-simulations of the FMUs; "
                                   "writes report.txt, summary.json, CSV results and PNG figures.")
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--fmu-dir", default="build/fmus",
                   help="FMU folder (default: build/fmus; FMUs for the other case are built below it, in matched/)")
    p.add_argument("--stop-time", type=float, default=10.0, help="co-simulation stop time [s] (default: 10)")
    p.add_argument("--config", help="TOML/JSON file with [controller] design settings")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(func=_cmd_report)

    p = sub.add_parser("simulate", help="co-simulate one case, open or closed loop",
                       description="Co-simulate SmartBeam.fmu (+ AvcController.fmu) with FMPy and write a CSV.")
    p.add_argument("--case", choices=["element2", "element4"], default="element2",
                   help="patch position (default: element2)")
    p.add_argument("--open-loop", action="store_true", help="without the controller")
    p.add_argument("--stop-time", type=float, default=10.0, help="stop time [s] (default: 10)")
    p.add_argument("--step", type=float, default=1e-3, help="communication step [s] (default: 0.001)")
    p.add_argument("--param", action="append", metavar="NAME=VALUE",
                   help="set an FMU parameter by its variable name, in its unit (SI), e.g. rayleigh_beta=2e-4 or "
                        "target_damping_ratio=0.2; repeatable")
    p.add_argument("--fmu-dir", help="folder with SmartBeam.fmu and AvcController.fmu (default: build/fmus, built if missing)")
    p.add_argument("--out", default="results", help="output folder for the CSV (default: results)")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser("regress", help="re-run the reference runs and compare with the committed references",
                       description="Re-run the open- and closed-loop reference runs of both patch positions through "
                                   "the FMUs and compare every signal with the committed references (FMPy "
                                   "validate_signal tolerance tube); exit 1 on a regression.")
    p.add_argument("fmus", nargs="*", metavar="FMU",
                   help="FMU files to regress instead of those in --fmu-dir (a SmartBeam FMU: all cases; an "
                        "AvcController FMU: the closed-loop cases of the patch position it was designed for)")
    p.add_argument("--fmu-dir", default="build/fmus", help="FMU folder (default: build/fmus, built if missing)")
    p.add_argument("--param", action="append", metavar="NAME=VALUE",
                   help="a beam parameter (set into the beam FMU: a perturbed beam under the reference controller) or "
                        "a controller design setting (FMUs built for it); repeatable")
    p.add_argument("--update", action="store_true", help="rewrite the references and say what changed")
    p.add_argument("--reference-dir", help="reference folder (default: the references installed with smartbeam)")
    p.set_defaults(func=_cmd_regress)

    p = sub.add_parser("host-env", help="print the environment a non-Python FMI host needs for our FMUs",
                       description="Print the LD_PRELOAD (libpython), PYTHONHOME (the base installation) and PYTHONPATH (site-packages) lines a non-Python host needs for this Python.")
    p.add_argument("--shell", choices=["sh", "powershell"], default="sh", help="syntax (default: sh)")
    p.set_defaults(func=_cmd_host_env)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "func", None) is None:
        parser.print_help()
        return 0
    try:
        return args.func(args)
    except UserError as exc:
        print(f"smartbeam {args.command}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # every file the tools write is written whole or not at all
        _quiet_exit()
        print(f"smartbeam {args.command}: interrupted", file=sys.stderr, flush=True)
        return 130


def _quiet_exit() -> None:
    """After Ctrl-C: no tracebacks from the shutdown of a local Dask cluster or of loaded FMUs."""
    import logging

    logging.disable(logging.CRITICAL)
    warnings.simplefilter("ignore")


if __name__ == "__main__":
    sys.exit(main())
