"""The report's file writing, without FMUs: atomic writes, the CSV format with units, summary rounding."""
import os

import numpy as np
import pytest

from smartbeam.runtime.interface import RESULT_COLUMNS
from smartbeam.cosim import master as cosim
from smartbeam.cosim.master import atomic_write, read_results_csv, write_results_csv

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _result(n=50):
    r = np.zeros(n, dtype=[("time", float)] + [(c, float) for c in RESULT_COLUMNS])
    r["time"] = np.arange(n) * 1e-3
    r["tip_displacement"] = 0.01 * np.cos(np.arange(n)) + 1e-17
    r["actuator_voltage"] = -100.0 / 3
    return r


class _Breaks:
    """A file object whose ``after``-th write writes half its text, then raises KeyboardInterrupt (Ctrl-C)."""

    def __init__(self, f, after):
        self.f, self.left = f, after

    def write(self, data):
        self.left -= 1
        if self.left <= 0:
            self.f.write(data[: len(data) // 2])
            self.f.flush()
            raise KeyboardInterrupt
        return self.f.write(data)

    def __getattr__(self, name):
        return getattr(self.f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return self.f.__exit__(*exc)


@pytest.fixture
def interrupted(monkeypatch):
    """Make the next file opened by atomic_write break at its third write."""
    real = os.fdopen
    monkeypatch.setattr(cosim.os, "fdopen", lambda *a, **k: _Breaks(real(*a, **k), 3))


@pytest.mark.parametrize("existed", [False, True])
def test_interrupted_csv_write_leaves_no_partial_file(tmp_path, interrupted, existed):
    target = tmp_path / "closed_loop_element2_balanced.csv"
    if existed:
        target.write_text("old content\n")
    with pytest.raises(KeyboardInterrupt):
        write_results_csv(target, _result())
    if existed:
        assert target.read_text() == "old content\n"
    else:
        assert not target.exists()
    assert [p.name for p in tmp_path.iterdir()] == ([target.name] if existed else [])  # no temporary file left


def test_interrupted_text_write_keeps_the_old_file(tmp_path, interrupted):
    target = tmp_path / "summary.json"
    target.write_text('{"old": 1}')
    with pytest.raises(KeyboardInterrupt):
        with atomic_write(target, "w") as f:
            for _ in range(5):
                f.write('{"new": 2}\n')
    assert target.read_text() == '{"old": 1}' and len(list(tmp_path.iterdir())) == 1


def test_interrupted_figure_keeps_the_old_file(tmp_path, monkeypatch):
    import matplotlib.figure
    import matplotlib.pyplot as plt

    from smartbeam.studies.report import save_figure

    target = tmp_path / "laws.png"
    target.write_bytes(b"old png")
    real = matplotlib.figure.Figure.savefig

    def breaks(self, f, **kw):
        real(self, f, **kw)  # the whole PNG into the temporary file, then Ctrl-C before the rename
        raise KeyboardInterrupt

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", breaks)
    fig, ax = plt.subplots()
    ax.plot([0, 1])
    with pytest.raises(KeyboardInterrupt):
        save_figure(fig, target)
    assert target.read_bytes() == b"old png" and len(list(tmp_path.iterdir())) == 1
    assert not plt.fignum_exists(fig.number)
    monkeypatch.undo()
    fig, ax = plt.subplots()
    ax.plot([0, 1])
    save_figure(fig, target)
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_results_csv_has_units_and_the_values_of_fmpy_write_csv(tmp_path):
    """Header ``"name [unit]"``; the data rows byte for byte as fmpy.util.write_csv writes them; read back exact."""
    from fmpy.util import write_csv

    r = _result()
    write_results_csv(tmp_path / "a.csv", r)
    write_csv(str(tmp_path / "b.csv"), r)
    a, b = (tmp_path / "a.csv").read_text().split("\n", 1), (tmp_path / "b.csv").read_text().split("\n", 1)
    assert a[0] == ('"time [s]","tip_displacement [m]","tip_velocity [m/s]","sensor_voltage [V]",'
                    '"actuator_voltage [V]"')
    assert a[1] == b[1]
    np.testing.assert_array_equal(read_results_csv(tmp_path / "a.csv"), r)
    np.testing.assert_array_equal(read_results_csv(tmp_path / "b.csv"), r)


def test_committed_references_still_read():
    """The regression references (written without units) read with the same column names."""
    ref = os.path.join(ROOT, "smartbeam", "studies", "reference", "closed_loop_element2.csv")
    r = read_results_csv(ref)
    assert r.dtype.names == ("time", *RESULT_COLUMNS) and r["tip_displacement"][0] == pytest.approx(0.01)


def test_rounding_rules():
    from smartbeam.studies.report import key_path, round_to

    assert round_to(4.0920000000000005, "3 decimals") == 4.092 and repr(round_to(4.0920000000000005,
                                                                                  "3 decimals")) == "4.092"
    assert round_to(27.429579373735447, "4 significant digits") == 27.43
    assert round_to(3.0649896094868986e-05, "4 significant digits") == 3.065e-05
    assert round_to(0.9999981, "6 decimals") == 0.999998
    assert round_to(float("inf"), "3 decimals") is None and round_to(float("nan"), "exact") is None
    assert round_to(True, "3 decimals") is True and round_to(6, "4 significant digits") == 6
    assert key_path(("element4", "laws", 3, "ise")) == "element<N>.laws[].ise"
    assert key_path(("element2", "frequencies_hz", 1)) == "element<N>.frequencies_hz"


def test_the_report_reads_its_designs_from_the_build_record_and_names_what_one_lacks(monkeypatch, tmp_path):
    """The report states the designs the controller FMU records (it designs nothing again): a record without a
    figure it states (an FMU built before the record had it) is refused, naming the figure."""
    from smartbeam.studies.report import runs

    record = {"direct_max_closed_loop_pole": 0.9, "designs": {m: {
        "retained_modes": [1, 2, 3], "dropped_low_modes": [], "reduced_model": {},
        "laws": {law: {"compensator": {}, "max_closed_loop_pole": 0.99, "first_mode_decay_per_s": 1.0}
                 for law in runs.LAWS[:-1]}} for m in runs.METHODS}}
    monkeypatch.setattr(runs, "read_build_info", lambda fmu: record)
    assert runs.design_record(tmp_path / "AvcController.fmu") is record
    del record["designs"]["modal"]["laws"]["lqg"]["first_mode_decay_per_s"]
    with pytest.raises(ValueError, match=r"lacks designs\.modal\.laws\.lqg\.first_mode_decay_per_s: rebuild it"):
        runs.design_record(tmp_path / "AvcController.fmu")
