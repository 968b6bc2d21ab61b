"""The ``smartbeam`` command line: argparse only, every command one library call (as FMPy's command line).

Each command parses and checks its arguments, calls one library function and prints its text:
``info`` :func:`smartbeam.studies.info.reference_info`, ``build``
:func:`smartbeam.export.pythonfmus.build_fmus`, ``sweep`` :func:`smartbeam.studies.sweep.sweep_study`,
``report`` :func:`smartbeam.studies.report.run_report`, ``simulate``
:func:`smartbeam.studies.simulate.simulate`, ``regress`` :func:`smartbeam.studies.regress.regress`,
``host-env`` :func:`smartbeam.cosim.hostenv.host_environment`.

A user's mistake (a bad name or value, a missing or unreadable file, an
output path that is a file) is one clear line on stderr, naming what the
user typed, and exit code 2; it is caught where the user's input enters and
raised as :class:`UserError`. Anything else is a bug and shows its traceback.
"""
from __future__ import annotations

import argparse
import logging
import sys
import warnings
from dataclasses import fields
from pathlib import Path
from typing import Any

from smartbeam import __version__
from smartbeam.runtime.config import ControllerSettings, SmartBeamConfig, flat_names
from smartbeam.runtime.interface import DESIGN_ONLY_SETTINGS, by_name, per_pair_name, split_parameters
from smartbeam.export.pythonfmus import build_fmus, check_design
from smartbeam.cosim.hostenv import host_environment
from smartbeam.cosim.master import CosimError
from smartbeam.studies.configfile import load_config_file
from smartbeam.studies.info import reference_info
from smartbeam.studies.regress import regress, source_checkout
from smartbeam.studies.report import run_report
from smartbeam.studies.simulate import parse_signal, simulate
from smartbeam.studies.sweep import MAX_SAMPLES, load_grid, sweep_study

__all__ = ["main", "UserError", "build_parser"]


class UserError(Exception):
    """An error the user can fix: printed as one line, exit code 2."""


def _user(what: str, exc: Exception | str) -> UserError:
    """A user error about ``what`` from a validation error (internal class names as the user's)."""
    text = flat_names(" ".join(str(exc).split())).replace("ControllerSettings.", "")
    return UserError(f"{what}: {text}" if what else text)


def _out_dir(path: str, flag: str = "--out") -> Path:
    """``path`` as an output folder: refused at once if it names an existing file."""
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


def _cmd_info(args: argparse.Namespace) -> int:
    print(reference_info(args.element).text)
    return 0


def _load_design(args: argparse.Namespace) -> tuple[SmartBeamConfig, ControllerSettings]:
    if getattr(args, "config", None):
        try:
            return load_config_file(args.config)
        except (OSError, ValueError) as exc:  # missing, a folder, unreadable, bad TOML/JSON, bad values
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
            raise _user(f"--config {args.config}", reason) from None
    return SmartBeamConfig(), ControllerSettings()


def _check_design(config: SmartBeamConfig, settings: ControllerSettings, source: str | None) -> None:
    """:func:`~smartbeam.export.pythonfmus.check_design` before anything is built: a user error naming the
    setting, as the file (``source``) or --param gave it."""
    try:
        check_design(config, settings)
    except ValueError as exc:
        raise UserError(f"{f'--config {source}' if source else '--param'}: {exc}") from None


def _cmd_sweep(args: argparse.Namespace) -> int:
    try:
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
    try:
        study = sweep_study(grid, out, scheduler=args.scheduler, engine=args.engine, workers=args.workers,
                            progress=not args.quiet)
    except OSError as exc:  # the scheduler cannot be reached (distributed raises OSError and its subclasses)
        if not args.scheduler:
            raise
        raise UserError(f"--scheduler {args.scheduler}: cannot connect ({' '.join(str(exc).split())[:200]})") from None
    print(study.text)
    return 0


def _cmd_build(args: argparse.Namespace) -> int:
    _out_dir(args.out)
    config, settings = _load_design(args)
    _check_design(config, settings, args.config)
    try:
        build_fmus(args.out, config, settings, check=not args.no_validate, container=args.container,
                   standalone=args.standalone)
    except RuntimeError as exc:
        raise UserError(str(exc).replace("\n", "; ")) from None
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    _out_dir(args.out)
    _out_dir(args.fmu_dir, "--fmu-dir")
    if not (args.stop_time > 0 and args.stop_time <= 1e6):
        raise UserError(f"--stop-time {args.stop_time!r}: must be a number of seconds in (0, 1e6]")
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


def _parse_assignments(items: list[str] | None) -> dict[str, str]:
    out: dict[str, str] = {}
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


def _typed(var: Any, value: str) -> Any:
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


def _split_assignments(items: list[str] | None) -> tuple[dict, dict, dict]:
    """``--param NAME=VALUE`` items, typed and sorted by the interface's one rule
    (:func:`smartbeam.runtime.interface.split_parameters`) into beam, design and run-time parameters."""
    params = {**by_name("SmartBeam"), **by_name("AvcController")}
    types = {f.name: f.type for f in fields(ControllerSettings)}
    typed: dict[str, Any] = {}
    for name, value in _parse_assignments(items).items():
        indexed = per_pair_name(name)  # a patch parameter of one of several pairs: typed as the parameter
        var = params.get(indexed[0] if indexed else name)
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


def _cmd_simulate(args: argparse.Namespace) -> int:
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
    if n > MAX_SAMPLES:
        raise UserError(f"--stop-time {args.stop_time!r} with --step {args.step!r} is {n:.3g} steps: at most "
                        f"{MAX_SAMPLES:.0e} (the result is held in memory and written as one CSV row per step)")
    element = int(args.case.replace("element", ""))
    beam_p, design_p, ctrl_p = _split_assignments(args.param)
    if args.open_loop and (design_p or ctrl_p):
        raise UserError(f"--open-loop runs no controller: {', '.join([*design_p, *ctrl_p])} would have no effect")
    signals = {}
    for flag, value, source in (("--tip-force", args.tip_force, "TipForce"),
                                ("--base-acceleration", args.base_acceleration, "BaseExcitation")):
        if value is not None:
            try:
                signals[flag] = parse_signal(value, source)
            except ValueError as exc:
                raise _user(flag, exc) from None
    try:
        sim = simulate(element, args.open_loop, beam_p, design_p, ctrl_p, args.stop_time, args.step,
                       args.fmu_dir, out, tip_force=signals.get("--tip-force"),
                       base_acceleration=signals.get("--base-acceleration"))
    except CosimError as exc:
        raise UserError(str(exc)) from None
    except ValueError as exc:  # a beam parameter or design setting, or the design for this beam
        raise _user("--param", exc) from None
    print(sim.text)
    return 0


def _cmd_regress(args: argparse.Namespace) -> int:
    overrides, design, runtime = _split_assignments(args.param)
    settings_names = {f.name for f in fields(ControllerSettings)}
    for name, value in runtime.items():  # the regression runs the FMUs from their start values: the settings'
        if name not in settings_names:
            raise UserError(f"--param {name}: the regression runs the controller from its build's start values; "
                            f"{name} is not a design setting ({', '.join(sorted(settings_names))})")
        design[name] = value
    if args.update and not args.reference_dir and source_checkout() is None:
        raise UserError("--update would rewrite the references inside the installed package: give "
                        "--reference-dir DIR, or run it from a source checkout")
    if args.update and args.fmus:
        raise UserError("--update rewrites every reference from the FMUs in --fmu-dir: give no FMU files with it")
    if args.update and (overrides or design):
        raise UserError("--update records the reference case: give no --param with it")
    fmu_dir = _out_dir(args.fmu_dir, "--fmu-dir")
    try:
        reg = regress(fmu_dir, overrides, args.fmus, design, args.reference_dir, update_references=args.update)
    except CosimError as exc:  # an FMU refused a --param value: the FMU's own message
        raise UserError(str(exc)) from None
    except ValueError as exc:  # the user's FMU files or design settings, or no references
        raise _user("", exc) from None
    for note in reg.notes:
        print(note, file=sys.stderr)
    print(reg.text)
    if reg.inconclusive:
        raise UserError(reg.inconclusive)
    if reg.failed:
        print(f"REGRESSION in {len(reg.failed)} signal(s): {', '.join(reg.failed)}", file=sys.stderr)
        return 1
    return 0


def _cmd_host_env(args: argparse.Namespace) -> int:
    for line in host_environment(shell=args.shell):
        print(line)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``smartbeam`` command's argument parser, one subcommand per command.

    Returns
    -------
    argparse.ArgumentParser
        Each subcommand's namespace holds its command function as ``func``.
    """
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
    p.add_argument("--fmu-dir",
                   help="folder with SmartBeam.fmu and AvcController.fmu (default: build/fmus, built if missing)")
    p.add_argument("--out", default="results", help="output folder for the CSV (default: results)")
    p.add_argument("--tip-force", metavar="KIND:NAME=VALUE,...",
                   help="a tip force [N]: burst, sweep or noise with TipForce.fmu's parameters, e.g. "
                        "burst:amplitude=0.05,frequency=4.74,duration=2")
    p.add_argument("--base-acceleration", metavar="KIND:NAME=VALUE,...",
                   help="the clamp's acceleration [m/s2] (base excitation; displacements relative to the clamp): "
                        "burst, sweep or noise with BaseExcitation.fmu's parameters, e.g. "
                        "sweep:amplitude=0.5,frequency=1,frequency_end=100,duration=20 or "
                        "noise:amplitude=0.2,frequency=100,seed=7")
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
                       description="Print the LD_PRELOAD (libpython), PYTHONHOME (the base installation) and "
                                   "PYTHONPATH (site-packages) lines a non-Python host needs for this Python.")
    p.add_argument("--shell", choices=["sh", "powershell"], default="sh", help="syntax (default: sh)")
    p.set_defaults(func=_cmd_host_env)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the ``smartbeam`` command.

    Parameters
    ----------
    argv : list of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code: 0, 1 for a regression found, 2 for a user's mistake (one line on stderr), 130 when
        interrupted.

    Raises
    ------
    SystemExit
        From argparse, for ``--help``, ``--version`` and arguments it refuses (exit code 2).
    """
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
    logging.disable(logging.CRITICAL)
    warnings.simplefilter("ignore")


if __name__ == "__main__":
    sys.exit(main())
