"""Co-simulation through FMPy against the library's monolithic references; report; CLI; examples."""
import importlib.util
import subprocess
import sys
from pathlib import Path

import control
import matplotlib.image
import numpy as np
import pytest

from smartbeam.design.compensator import design_compensator, simulate
from smartbeam.runtime.config import ControllerSettings, reference_config
from smartbeam.cosim.master import CoSimulation
from smartbeam.design.reduction import balanced_truncation
from smartbeam.design.statespace import state_space
from smartbeam.runtime.model import initial_state

pytestmark = pytest.mark.integration
ROOT = Path(__file__).resolve().parents[1]


def rel_err(a, b):
    return np.max(np.abs(a - b)) / np.max(np.abs(b))


@pytest.mark.parametrize("voltage_limit", [100.0, 20.0])
def test_cosim_closed_loop_equals_monolithic(fmus, voltage_limit):
    cfg = reference_config(2)
    settings = ControllerSettings(voltage_limit=voltage_limit)
    red = balanced_truncation(cfg, 6)
    mono = simulate(cfg, design_compensator(red.A, red.B, red.C, settings), stop_time=10.0)
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        co = cs.run(10.0, 1e-3, controller_parameters={"voltage_limit": voltage_limit})
    assert np.abs(co["actuator_voltage"]).max() == voltage_limit  # the actuator saturates in this run
    for c in ("tip_displacement", "tip_velocity", "sensor_voltage", "actuator_voltage"):
        assert rel_err(co[c], mono[c]) <= 1e-9, c


def test_open_loop_equals_exact_continuous_free_response(fmus):
    cfg = reference_config(2)
    with CoSimulation(fmus["SmartBeam"], controller_fmu=False) as cs:
        co = cs.run(10.0, 1e-3)
    sys_ = state_space(cfg)
    resp = control.initial_response(sys_, T=co["time"], X0=initial_state(cfg))
    y = np.asarray(resp.outputs)
    assert rel_err(co["tip_displacement"], y[1]) <= 1e-9
    assert rel_err(co["sensor_voltage"], y[0]) <= 1e-9


def test_reused_instances_give_identical_runs(fmus):
    with CoSimulation(fmus["SmartBeam"], fmus["AvcController"]) as cs:
        a = cs.run(1.0, 1e-3)
        cs.run(0.5, 1e-3, plant_parameters={"rayleigh_beta": 2e-4})
        b = cs.run(1.0, 1e-3)
    np.testing.assert_array_equal(a, b)


@pytest.fixture(scope="module")
def report(fmus, tmp_path_factory):
    from smartbeam.studies.report import run_report

    d = tmp_path_factory.mktemp("report")
    fmu_dir = d / "fmus"
    fmu_dir.mkdir()
    for p in fmus.values():
        (fmu_dir / p.name).write_bytes(p.read_bytes())
    return run_report(d / "results", fmu_dir, progress=False)


@pytest.mark.slow
def test_report_reference_case_figures(report):
    s = report["summary"]["element2"]
    assert s["balanced_closed_loop_settling_s"] * 10 <= s["open_loop_settling_s"]
    assert s["balanced_peak_actuator_voltage_V"] <= ControllerSettings().voltage_limit
    r = report["cases"][0].closed_loop["balanced"]
    assert np.abs(r["actuator_voltage"]).max() <= ControllerSettings().voltage_limit
    # The study's conclusion, by settling time: element 2 suppresses vibration better than element 4.
    s4 = report["summary"]["element4"]
    assert s["balanced_closed_loop_settling_s"] < s4["balanced_closed_loop_settling_s"]
    assert s["modal_closed_loop_settling_s"] < s4["modal_closed_loop_settling_s"]
    assert s4["balanced_retained_modes"] == [2, 3, 4] and s4["modal_retained_modes"] == [1, 2, 3]
    assert "dropped low modes" in report["text"]


@pytest.mark.slow
def test_report_says_what_the_physics_says(report):
    """Element 4's balanced design drops mode 1: worse than no control by ∫w², and the report says so."""
    import dataclasses
    import json

    from smartbeam.studies.report import conclusion

    s4 = report["summary"]["element4"]
    assert s4["balanced_ise"] > s4["open_loop_ise"]  # 4.8e-4 against 4.0e-4 m²s (10 s run)
    assert s4["balanced_first_mode_decay_per_s"] < s4["open_loop_first_mode_decay_per_s"] / 5
    assert "the balanced design is WORSE THAN NO CONTROL" in report["text"]
    # strict JSON: a time that is not one is null, not Infinity
    text = (report["out"] / "summary.json").read_text()
    data = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in summary.json"))
    assert data["element4"]["balanced_closed_loop_settling_s"] is None
    # the wording follows the stop time, whatever it is
    short = [dataclasses.replace(c, stop_time=0.5, closed_settling={m: float("inf") for m in c.closed_settling})
             for c in report["cases"]]
    assert "element 2 does not settle within 0.5 s" in conclusion(short) and "settled s" not in conclusion(short)


@pytest.mark.slow
def test_report_after_a_custom_build_uses_fmus_built_for_the_reference(fmus, report, tmp_path):
    """`smartbeam build --config other.toml` into the report's FMU folder: the report's FMU choice
    (`ensure_fmus`, what `run_report` calls per case) builds FMUs for the reference case instead (their build
    records say what they are), and they give the report's own closed loop."""
    from smartbeam.runtime.config import ControllerSettings
    from smartbeam.export.records import read_build_info
    from smartbeam.studies.report import ensure_fmus

    cfg = tmp_path / "other.toml"
    cfg.write_text("[beam]\nrayleigh_beta = 2e-4\n[controller]\ntarget_damping_ratio = 0.05\n")
    fmu_dir = tmp_path / "fmus"
    r = cli("build", "--config", str(cfg), "--out", str(fmu_dir))
    assert r.returncode == 0, r.stderr
    assert read_build_info(fmu_dir / "SmartBeam.fmu")["start_values"]["rayleigh_beta"] == 2e-4
    for case in report["cases"]:
        chosen = ensure_fmus(fmu_dir, case.element, ControllerSettings(), verbose=False)
        assert chosen["AvcController"].parent.parent.name == "matched"  # the custom FMUs were not used
        info = read_build_info(chosen["AvcController"])
        assert info["beam_parameters"] == reference_config(case.element).to_parameters()
        with CoSimulation(chosen["SmartBeam"], chosen["AvcController"]) as cs:
            beam = {"piezo_start": reference_config(case.element).patch.start,
                    "piezo_length": reference_config(case.element).patch.length}
            run = cs.run(1.0, 1e-3, beam)
        ref = case.closed_loop["balanced"]
        for sig in ("tip_displacement", "actuator_voltage"):
            np.testing.assert_array_equal(run[sig], ref[sig][: len(run)])  # the report's run, bit for bit


def test_monolithic_simulate_does_not_step_the_callers_compensator():
    cfg = reference_config(2)
    red = balanced_truncation(cfg, 6)
    comp = design_compensator(red.A, red.B, red.C, ControllerSettings())
    a, b = simulate(cfg, comp, stop_time=1.0), simulate(cfg, comp, stop_time=1.0)
    np.testing.assert_array_equal(a["actuator_voltage"], b["actuator_voltage"])
    assert not comp.x_hat.any()  # the caller's object is untouched


@pytest.mark.slow
def test_cli_simulate_element4_is_the_reports_element4_row(fmus, report, tmp_path):
    """simulate --case element4 runs the element-4 beam with the element-4 design (built to match)."""
    r = cli("simulate", "--case", "element4", "--fmu-dir", str(fmus["SmartBeam"].parent), "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    s4 = report["summary"]["element4"]
    assert f"{s4['balanced_ise']:.4e}" in r.stdout
    assert "not settled" in r.stdout and f"{s4['balanced_peak_actuator_voltage_V']:.3f}" in r.stdout


@pytest.mark.slow
def test_report_writes_every_figure_and_csv(report):
    names = {p.name for p in report["figures"]}
    assert names == {"bode_full_vs_reduced.png", "bode_full_reduced_closed.png", "free_response.png",
                     "controlled_vs_uncontrolled_element2.png", "controlled_vs_uncontrolled_element4.png",
                     "actuator_voltage.png", "bode_element4.png", "laws.png", "transmissibility.png"}
    for p in report["figures"]:
        img = matplotlib.image.imread(p)
        assert img.shape[0] > 100 and img.shape[1] > 100 and img.std() > 0
    csvs = {p.name for p in report["out"].glob("*.csv")} - {"transmissibility.csv"}  # the one that is no run
    assert (report["out"] / "transmissibility.csv").is_file()
    ran = [r for c in report["cases"] for r in c.laws if r.result is not None]
    # the study's 8 runs, and one per control law that ran, except the pole_placement rows: those are the
    # study's closed-loop runs, bit for bit, and point at their files
    study = {c.csv[k] for c in report["cases"] for k in ("open_loop", "open_loop_long", "balanced", "modal")}
    assert len(study) == 8 and study <= csvs
    for c in report["cases"]:
        for r in c.laws:
            if r.law == "pole_placement" and r.result is not None:
                assert r.csv == c.csv[r.method]
                np.testing.assert_array_equal(r.result, c.closed_loop[r.method])
    # rows that ran the same law bit for bit share a file (PID's design uses only the retained modes: element 2's
    # balanced and modal models keep the same ones)
    others = [r for r in ran if r.law != "pole_placement"]
    assert len(csvs) == 8 + len({r.csv for r in others})
    for a in others:
        for b in others:
            if a.csv == b.csv and a is not b:
                np.testing.assert_array_equal(a.result, b.result)
    assert csvs == study | {r.csv for r in ran}  # every file is a run's, every run has its file


def _readme_report_outputs():
    text = (ROOT / "docs" / "user" / "report.md").read_text()
    section = text.split("## What `smartbeam report` writes", 1)[1].split("\n#", 1)[0]
    return section


@pytest.mark.slow
def test_readme_lists_every_figure_of_the_report(report):
    """Every figure the report writes is in the docs' list (user/report.md), with a sentence, and exists."""
    import re

    section = _readme_report_outputs()
    listed = set(re.findall(r"`([\w.]+\.png)`", section))
    assert listed == {p.name for p in report["figures"]}
    for name in listed:
        assert (report["out"] / name).is_file(), name
        line = next(ln for ln in section.splitlines() if f"`{name}`" in ln)
        assert len(line.split(" — ", 1)[-1].split()) >= 6, line  # one sentence on what it shows
    assert set(p.name for p in report["out"].glob("*.png")) == listed


@pytest.mark.slow
def test_report_output_files_are_all_distinct(report):
    """No two output files are byte-identical (no CSV copied under a second name)."""
    import hashlib

    digests = {}
    for p in sorted(report["out"].iterdir()):
        digests.setdefault(hashlib.sha256(p.read_bytes()).hexdigest(), []).append(p.name)
    assert [names for names in digests.values() if len(names) > 1] == []
    assert not [p.name for p in report["out"].iterdir() if p.name.startswith(".")]  # no temporary file left


@pytest.mark.slow
def test_report_summary_json_states_precision_and_meaning_of_every_key(report):
    import json
    import re

    from smartbeam.studies.report import key_path

    data = json.loads((report["out"] / "summary.json").read_text())
    keys = data.pop("keys")
    for k, d in keys.items():
        assert set(d) == {"meaning", "unit", "precision"} and len(d["meaning"]) > 10, k
        assert re.fullmatch(r"exact|\d+ (significant digits|decimals)", d["precision"]), k
    seen = set()

    def walk(v, path):
        if path:
            seen.add(key_path(path))
            assert key_path(path) in keys, f"{key_path(path)} is not explained"
        if isinstance(v, dict):
            for k, x in v.items():
                walk(x, (*path, k))
        elif isinstance(v, list):
            for i, x in enumerate(v):
                walk(x, (*path, i))
        elif isinstance(v, float):
            n, _, kind = keys[key_path(path)]["precision"].partition(" ")
            if kind == "significant digits":
                digits = re.sub(r"e.*$", "", repr(v)).replace(".", "").replace("-", "").lstrip("0").rstrip("0")
                assert len(digits) <= int(n), (key_path(path), v)
            elif kind == "decimals":
                assert "e" not in repr(v) and len(repr(v).split(".")[1].rstrip("0")) <= int(n), (key_path(path), v)

    walk(data, ())
    assert seen | {"keys"} == set(keys)  # and no key is explained that the file does not have
    s2 = data["element2"]
    assert s2["frequencies_hz"] == [4.738, 27.43, 81.87]
    assert s2["balanced_closed_loop_settling_s"] == round(report["summary"]["element2"]
                                                          ["balanced_closed_loop_settling_s"], 3)


@pytest.mark.slow
def test_report_csv_headers_carry_units(report):
    """Every CSV names each column with its unit (from the FMUs' interface) and reads back as the run."""
    from smartbeam.runtime.interface import by_name
    from smartbeam.cosim.master import read_results_csv

    units = {"time": "s", **{n: v.unit for n, v in by_name("SmartBeam").items() if v.unit},
             "actuator_voltage": "V"}
    for p in report["out"].glob("*.csv"):
        header = p.read_text().split("\n", 1)[0]
        cols = [h.strip('"') for h in header.split(",")]
        if p.name == "transmissibility.csv":  # no run: the frequency responses, each column with its unit
            assert cols[0] == "frequency [Hz]" and cols[1:] and all(c.endswith(" [s^2]") for c in cols[1:])
            continue
        names = [c.split(" [")[0] for c in cols]
        assert names[0] == "time" and cols == [f"{n} [{units[n]}]" for n in names], (p.name, header)
    c = report["cases"][1]
    np.testing.assert_array_equal(read_results_csv(report["out"] / c.csv["balanced"]), c.closed_loop["balanced"])


@pytest.mark.slow
def test_report_compares_every_law_on_both_patches(report):
    """9 rows per patch (4 designed laws x 2 design models + direct); a refused row is exactly a design the
    build found unstable with the full plant; the conclusion names the fastest law."""
    for c in report["cases"]:
        assert len(c.laws) == 9
        for r in c.laws:
            assert (r.result is None) == (r.max_closed_loop_pole >= 1), r.label
            if r.result is not None:
                assert np.abs(r.result["actuator_voltage"]).max() <= 100.0
    text = report["text"]
    assert "Control laws compared" in text and "ppf (modal, gamma 0.075)" in text  # the rule's gain, stated
    assert "Element 2: pole_placement (balanced) settles fastest" in text


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "smartbeam.cli", *args], capture_output=True, text=True,
                          timeout=300, cwd=cwd)


@pytest.mark.parametrize("command", ["info", "build", "simulate", "report", "host-env", "regress", "sweep"])
def test_cli_help(command, capsys):
    """In-process (what `main(argv)` does is what the console script does; the subprocess tests below check
    the real exit path)."""
    from smartbeam.cli import main

    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0 and f"usage: smartbeam {command}" in capsys.readouterr().out


# Every user mistake: one line on stderr naming what the user typed, exit code 2, and nothing run.
# {fmus}: the session's FMU folder; {file}: an existing file; {dir}: a folder; {typo}, {misaligned}:
# config files (written below).
CLI_MISTAKES = [
    (["simulate", "--param", "beam_lenght=0.3"], "unknown parameter 'beam_lenght'"),
    (["simulate", "--param", "rayleigh_beta=abc"], "rayleigh_beta = 'abc' is not a valid Real"),
    (["simulate", "--param", "beam_length=-1"], "beam_length = -1.0 is invalid"),
    (["simulate", "--param", "piezo_start=0.08"], "piezo_start = 0.08 m does not fall on an element node"),
    (["simulate", "--param", "target_damping_ratio=1.5"], "target_damping_ratio = 1.5 is invalid: must lie in (0, 1)"),
    (["simulate", "--param", "actuator_model=bimorph"], "must be one of force_pair, moment_pair"),
    (["simulate", "--param", "rayleigh_beta"], "expected NAME=VALUE"),
    (["simulate", "--base-acceleration", "swep:amplitude=1"], "--base-acceleration: signal 'swep' is invalid: must be "
     "one of burst, sweep, noise"),
    (["simulate", "--base-acceleration", "noise:amplitude=1,seed=-3"], "seed = -3 is invalid: must lie in "
     "[0, 2147483647]"),
    (["simulate", "--tip-force", "burst:amplitude=1,amplitud=2"], "'amplitud=2' is invalid: must be NAME=VALUE with "
     "NAME one of amplitude"),
    (["simulate", "--tip-force", "burst:amplitude=1,amplitude=2"], "amplitude is given twice"),
    (["simulate", "--out", "{file}"], "--out {file}: exists and is not a folder"),
    (["simulate", "--open-loop", "--param", "voltage_limit=5"], "--open-loop runs no controller"),
    (["simulate", "--stop-time", "1e12"], "--stop-time 1000000000000.0: must lie in [--step, 1e6] s"),
    (["simulate", "--stop-time", "0.0015"], "must be a whole number of --step 0.001 s"),
    (["simulate", "--fmu-dir", "{file}"], "--fmu-dir {file}: exists and is not a folder"),
    (["regress", "--fmu-dir", "{file}"], "--fmu-dir {file}: exists and is not a folder"),
    (["regress", "--param", "rayleigh_beta=abc"], "rayleigh_beta = 'abc' is not a valid Real"),
    (["build", "--config", "{dir}"], "--config {dir}: Is a directory"),
    (["build", "--config", "{typo}"], "unknown controller setting 'target_damping' under [controller]"),
    (["build", "--config", "{misaligned}"], "piezo_start = 0.08 m does not fall on an element node"),
    (["build", "--config", "{dir}/missing.toml"], "No such file or directory"),
    (["build", "--out", "{file}"], "--out {file}: exists and is not a folder"),
    (["report", "--out", "{file}"], "--out {file}: exists and is not a folder"),
    (["report", "--stop-time", "-1"], "--stop-time -1.0: must be a number of seconds"),
    (["regress", "{file}"], "not an FMU"),
    (["sweep", "--grid", "{dir}/missing.toml", "--out", "{dir}/out"], "no such file"),
    (["sweep", "--grid", "{typo}", "--out", "{dir}/out"], "unknown controller parameter 'target_damping'"),
    (["sweep", "--grid", "{file}", "--out", "{dir}/out"], "--grid"),
    (["sweep", "--grid", "{typo}", "--out", "{file}"], "exists and is not a folder"),
    (["sweep", "--grid", "{sweepgrid}", "--out", "{dir}/out", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
     "--workers sizes a local cluster"),
    (["sweep", "--grid", "{sweepgrid}", "--out", "{dir}/out", "--scheduler", "tcp://127.0.0.1:1"],
     "--scheduler tcp://127.0.0.1:1: cannot connect"),
    # issue 19/20: each of these was a traceback, silently ignored or silently used
    (["build", "--config", "{listjson}"], "the top level must be a table (an object)"),
    (["sweep", "--grid", "{listjson}", "--out", "{dir}/out"], "the top level must be a table (an object)"),
    (["build", "--config", "{order100}"], "reduction_order = 100 is invalid for this beam"),
    (["build", "--config", "{huge}"], "n_elements = 1000 is invalid for a controller build: at most"),
    (["simulate", "--param", "n_elements=1000"], "n_elements = 1000 is invalid for a controller build"),
    (["simulate", "--param", "rayleigh_beta=1e-4", "--param", "rayleigh_beta=2e-4"],
     "--param rayleigh_beta is given twice"),
    (["simulate", "--stop-time", "1e6", "--step", "1e-9"], "at most 1e+07"),
    (["simulate", "--out", "/proc/smartbeam/out"], "--out /proc/smartbeam/out: cannot create it"),
    (["sweep", "--grid", "{misspelt}", "--out", "{dir}/out"],
     "control_law = 'pole_placment' is invalid: must be one of"),
    (["sweep", "--grid", "{floatint}", "--out", "{dir}/out"], "n_elements = 4.0 is invalid: must be an integer"),
    (["sweep", "--grid", "{longrun}", "--out", "{dir}/out"], "steps: a case may have 1 to 1e+07"),
]


def _mistake_argv(fmus, args, tmp_path):
    paths = {"fmus": str(fmus["SmartBeam"].parent), "file": str(tmp_path / "a_file.txt"), "dir": str(tmp_path),
             "typo": str(tmp_path / "typo.toml"), "misaligned": str(tmp_path / "misaligned.toml"),
             "sweepgrid": str(tmp_path / "sweep.toml")}
    (tmp_path / "sweep.toml").write_text("[beam]\npiezo_start = [0.075]\n")
    (tmp_path / "a_file.txt").write_text("not a folder")
    (tmp_path / "typo.toml").write_text("[controller]\ntarget_damping = 0.2\n")
    (tmp_path / "misaligned.toml").write_text("[beam]\npiezo_start = 0.08\n")
    extra = {"listjson": "[1, 2]", "order100": "[controller]\nreduction_order = 100\n",
             "huge": "[beam]\nn_elements = 1000\n",
             "misspelt": "[controller]\ncontrol_law = [\"pole_placment\"]\n",
             "floatint": "[beam]\nn_elements = [4.0]\n", "longrun": "stop_time = 1e6\nstep_size = 1e-6\n[beam]\n"}
    for name, text in extra.items():
        f = tmp_path / (f"{name}.json" if name == "listjson" else f"{name}.toml")
        f.write_text(text)
        paths[name] = str(f)
    argv = [a.format(**paths) for a in args]
    if argv[0] in ("simulate", "regress", "report") and "--fmu-dir" not in argv:
        argv += ["--fmu-dir", paths["fmus"]]
    if argv[0] in ("simulate", "report", "build") and "--out" not in argv:
        argv += ["--out", str(tmp_path / "out")]
    return argv, paths


@pytest.mark.parametrize("args,text", CLI_MISTAKES, ids=[" ".join(a) for a, _ in CLI_MISTAKES])
def test_cli_user_mistakes_are_one_line_and_exit_2(fmus, args, text, tmp_path, capsys):
    """In-process (`main(argv)` returns the exit code the console script exits with): what is printed and
    returned; the subprocess test below checks the real exit path once."""
    from smartbeam.cli import main

    argv, paths = _mistake_argv(fmus, args, tmp_path)
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's own refusals
        rc = exc.code
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == 2, err
    assert len(lines) == 1 and text.format(**paths) in lines[0], err
    assert not (tmp_path / "out").exists()  # nothing was run or written


@pytest.mark.parametrize("args,text", CLI_MISTAKES[:1], ids=[" ".join(a) for a, _ in CLI_MISTAKES[:1]])
def test_cli_user_mistake_in_a_subprocess(fmus, args, text, tmp_path):
    argv, paths = _mistake_argv(fmus, args, tmp_path)
    r = cli(*argv)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr
    assert len(lines) == 1 and text.format(**paths) in lines[0], r.stderr
    assert not (tmp_path / "out").exists()  # nothing was run or written


@pytest.mark.slow
def test_cli_sweep_writes_rows_and_figures(tmp_path, capsys):
    """`smartbeam sweep` end to end (monolithic engine, one local worker): a row per case, the placement curve
    and the heatmap; the rows equal the library's run_case."""
    pytest.importorskip("dask.distributed")
    from smartbeam.cli import main
    from smartbeam.studies.sweep import expand, load_grid, run_case

    grid = tmp_path / "grid.toml"
    grid.write_text("stop_time = 2.0\n[beam]\npiezo_start = [0.0, 0.075]\n[controller]\n"
                    "voltage_limit = [50.0, 100.0]\n")
    out = tmp_path / "out"
    assert main(["sweep", "--grid", str(grid), "--out", str(out), "--engine", "monolithic", "--workers", "1",
                 "--quiet"]) == 0
    assert "4 cases (4 run, 0 from the cache" in capsys.readouterr().out
    assert (out / "placement.png").is_file() and (out / "heatmap.png").is_file()
    rows = (out / "sweep.csv").read_text().splitlines()
    assert len(rows) == 5
    g = load_grid(grid)
    first = run_case(expand(g)[0], g, "monolithic")
    assert rows[1].split(",")[:3] == ["0.0", "50.0", repr(first["f1_hz"])]


def test_cli_simulate_writes_csv(fmus, tmp_path):
    r = cli("simulate", "--fmu-dir", str(fmus["SmartBeam"].parent), "--stop-time", "0.5", "--param",
            "target_damping_ratio=0.2", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    # named by the parameter set, so the default run's CSV is never overwritten
    assert (tmp_path / "closed_loop_element2__target_damping_ratio=0.2.csv").is_file() and "settling" in r.stdout
    assert not (tmp_path / "closed_loop_element2.csv").exists()


@pytest.mark.parametrize("name", ["closed_loop_fmpy", "swap_controller", "disturbance_rejection",
                                  *(pytest.param(n, marks=pytest.mark.slow)  # whole studies: the slow tier
                                    for n in ("ssp_engines", "placement_study", "two_patches"))])
def test_examples_run(fmus, name, tmp_path):
    if name in ("placement_study", "two_patches"):
        pytest.importorskip("dask.distributed")
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    extra = {"quick": True} if name in ("placement_study", "two_patches") else {}  # (a coarser study)
    result = mod.run(show_plot=True, fmu_dir=fmus["SmartBeam"].parent, out_dir=tmp_path, **extra)
    assert result is not None
    assert list(tmp_path.glob("*.png"))


@pytest.mark.integration
def test_ctrl_c_during_report_is_one_line_exit_130_and_no_partial_file(fmus, tmp_path):
    """SIGINT once the report has written its first CSV: one line, exit 130, and every file it left is whole
    (a CSV used to be cut mid-row): no temporary file, and every CSV reads back with all its columns."""
    import signal
    import time

    from smartbeam.cosim.master import read_results_csv

    out = tmp_path / "results"
    proc = subprocess.Popen([sys.executable, "-m", "smartbeam.cli", "report", "--out", str(out), "--fmu-dir",
                             str(Path(fmus["SmartBeam"]).parent), "--quiet"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=_default_sigint)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not list(out.glob("*.csv")) and proc.poll() is None:
        time.sleep(0.02)
    assert proc.poll() is None, "the report ended before it could be interrupted"
    time.sleep(0.3)  # inside the next run or write
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == ["smartbeam report: interrupted"], err
    files = [p for p in out.rglob("*") if p.is_file()]
    assert not [p for p in files if p.name.startswith(".") or p.suffix in (".tmp", ".part")], files
    csvs = [p for p in files if p.suffix == ".csv"]
    assert csvs
    for p in csvs:
        r = read_results_csv(p)
        assert r.dtype.names[0] == "time" and len(r) > 1 and np.all(np.isfinite(r["time"]))


def _default_sigint() -> None:
    """In the child: Ctrl-C's default action, as in a terminal (a shell's background job, CI's for one, may
    have started this process with SIGINT ignored, which a child inherits and Python then keeps)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_DFL)
