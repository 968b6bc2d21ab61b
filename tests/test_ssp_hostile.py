"""SSP and FMU archives as untrusted files: every input fed once, broken archives, zip slip, zip bombs.

Every file here is one a user may have been sent: validate_ssp must return
its problems (never raise), the SSP runners must refuse it with a CosimError
before they run anything, and nothing may be written outside the folder an
archive is extracted to.
"""
import importlib.util
import re
import shutil
import zipfile

import pytest

from smartbeam.cosim.master import CosimError
from smartbeam.cosim.engines import run_fmpy_ssp, run_libcosim
from smartbeam.export.records import rewrite_zip
from smartbeam.export.ssp import validate_ssp

pytestmark = pytest.mark.integration
H = 1e-3
HAVE_LIBCOSIM = importlib.util.find_spec("libcosimpy") is not None


def runners(ssp):
    """Both SSP runners on ``ssp`` (libcosim where libcosimpy is installed), each a short run."""
    out = [("fmpy", lambda: run_fmpy_ssp(ssp, 0.01, H))]
    if HAVE_LIBCOSIM:
        out.append(("libcosim", lambda: run_libcosim(0.01, H, ssp=ssp)))
    return out


def assert_refused(ssp, expected):
    """validate_ssp reports ``expected`` and every runner raises CosimError naming it."""
    problems = validate_ssp(ssp)
    assert any(expected in p for p in problems), problems
    for name, run in runners(ssp):
        with pytest.raises(CosimError, match="is not the closed loop") as info:
            run()
        assert expected in str(info.value), (name, str(info.value))


def edit_ssd(ssp, old: bytes, new: bytes):
    def edit(name, data):
        if name != "SystemStructure.ssd":
            return data
        assert old in data
        return data.replace(old, new)

    rewrite_zip(ssp, edit)
    return ssp


# --- every input fed exactly once ----------------------------------------------------------

FEEDBACK = (b'<ssd:Connection startElement="controller" startConnector="actuator_voltage" endElement="beam" '
            b'endConnector="actuator_voltage" />')


def test_an_input_fed_twice_is_refused(fmus, tmp_path):
    """A second connection into beam.actuator_voltage: simulate_ssp ran it open loop in silence (issue #20)."""
    bad = shutil.copy(fmus["ssp"], tmp_path / "twice.ssp")
    second = b'<ssd:Connection startElement="disturbance" startConnector="tip_force" endElement="beam" ' \
             b'endConnector="actuator_voltage" />'
    edit_ssd(bad, FEEDBACK, FEEDBACK + b"\n      " + second)
    assert_refused(bad, "input beam.actuator_voltage is fed by 2 connections (controller.actuator_voltage, "
                        "disturbance.tip_force)")


def test_the_same_connection_twice_is_refused(fmus, tmp_path):
    bad = shutil.copy(fmus["ssp"], tmp_path / "dup.ssp")
    edit_ssd(bad, FEEDBACK, FEEDBACK + b"\n      " + FEEDBACK)
    assert_refused(bad, "input beam.actuator_voltage is fed by 2 connections")


def test_our_ssp_still_passes(fmus):
    assert validate_ssp(fmus["ssp"]) == []


# --- helpers: archives built from ours ---------------------------------------------------------

def rebuild(src, dst, replace=None, extra=()):
    """Copy the zip ``src`` to ``dst``: ``replace`` maps a member to new bytes (None: left out);
    ``extra`` adds ``(name or ZipInfo, bytes)`` members at the end."""
    replace = replace or {}
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = replace.get(item.filename, zin.read(item.filename))
            if data is not None:
                zout.writestr(item, data)
        for name, data in extra:
            zout.writestr(name, data)
    return dst


def fmu_bytes(fmu, tmp_path, **kw):
    """The bytes of a copy of ``fmu`` rebuilt with :func:`rebuild`."""
    return rebuild(fmu, tmp_path / "rebuilt.fmu", **kw).read_bytes()


def symlink(name, target=b"/etc/passwd"):
    info = zipfile.ZipInfo(name)
    info.create_system = 3
    info.external_attr = 0o120777 << 16
    return info, target


# --- broken archives: problems, not tracebacks ---------------------------------------------------

def _not_a_zip(fmus, tmp_path):
    p = tmp_path / "bad.ssp"
    p.write_text("not an archive\n")
    return p


def _truncated(fmus, tmp_path):
    p = tmp_path / "bad.ssp"
    p.write_bytes(fmus["ssp"].read_bytes()[: fmus["ssp"].stat().st_size // 2])
    return p


def _no_ssd(fmus, tmp_path):
    return rebuild(fmus["ssp"], tmp_path / "bad.ssp", {"SystemStructure.ssd": None})


def _ssd_not_xml(fmus, tmp_path):
    return rebuild(fmus["ssp"], tmp_path / "bad.ssp", {"SystemStructure.ssd": b"<ssd:System <<"})


def _component_not_fmu(fmus, tmp_path):
    return rebuild(fmus["ssp"], tmp_path / "bad.ssp", {"resources/SmartBeam.fmu": b"just text\n"})


def _fmu_without_md(fmus, tmp_path):
    fmu = fmu_bytes(fmus["SmartBeam"], tmp_path, replace={"modelDescription.xml": None})
    return rebuild(fmus["ssp"], tmp_path / "bad.ssp", {"resources/SmartBeam.fmu": fmu})


def _md_not_xml(fmus, tmp_path):
    fmu = fmu_bytes(fmus["SmartBeam"], tmp_path, replace={"modelDescription.xml": b"<fmiModelDescription"})
    return rebuild(fmus["ssp"], tmp_path / "bad.ssp", {"resources/SmartBeam.fmu": fmu})


def _corrupt_member(fmus, tmp_path):
    """A member whose data no longer match its CRC (FMPy's extract in simulate_ssp raised BadZipFile)."""
    p = tmp_path / "bad.ssp"
    with zipfile.ZipFile(fmus["ssp"]) as zin, zipfile.ZipFile(p, "w") as zout:
        for item in zin.infolist():
            zout.writestr(item, zin.read(item.filename))
        zout.writestr("resources/notes.txt", b"A" * 64, compress_type=zipfile.ZIP_STORED)
    data = p.read_bytes()
    assert data.count(b"A" * 64) == 1
    p.write_bytes(data.replace(b"A" * 64, b"B" * 64))
    return p


@pytest.mark.parametrize("make, expected", [
    (_not_a_zip, "SSP bad.ssp: not a zip archive"),
    (_truncated, "SSP bad.ssp: not a zip archive, or a truncated one"),
    (_no_ssd, "SSP bad.ssp: no SystemStructure.ssd in the archive"),
    (_ssd_not_xml, "SSP bad.ssp: SystemStructure.ssd is not XML"),
    (_component_not_fmu, "component beam (resources/SmartBeam.fmu): not a zip archive"),
    (_fmu_without_md, "component beam (resources/SmartBeam.fmu): not an FMU (There is no item named "
                      "'modelDescription.xml'"),
    (_md_not_xml, "component beam (resources/SmartBeam.fmu): not an FMU"),
    (_corrupt_member, "SSP bad.ssp: member resources/notes.txt is corrupt"),
], ids=["not-a-zip", "truncated", "no-ssd", "ssd-not-xml", "component-not-fmu", "fmu-without-md",
        "md-not-xml", "corrupt-member"])
def test_a_broken_archive_is_a_problem_not_a_traceback(fmus, tmp_path, make, expected):
    assert_refused(make(fmus, tmp_path), expected)


# --- zip slip, links --------------------------------------------------------------------------

@pytest.mark.parametrize("extra, expected", [
    (("../evil", b"x"), "member '../evil' has a '..' component"),
    (("resources/../../evil", b"x"), "member 'resources/../../evil' has a '..' component"),
    (("/abs/evil", b"x"), "member '/abs/evil' is an absolute path"),
    (symlink("resources/link.fmu"), "member 'resources/link.fmu' is a symbolic link"),
], ids=["dotdot", "nested-dotdot", "absolute", "symlink"])
def test_a_member_that_could_leave_the_folder_is_refused(fmus, tmp_path, extra, expected):
    bad = rebuild(fmus["ssp"], tmp_path / "slip.ssp", extra=[extra])
    assert_refused(bad, f"SSP slip.ssp: {expected}")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["slip.ssp"]  # nothing written beside it


def test_a_component_loaded_by_a_dotdot_name_is_refused(fmus, tmp_path):
    """A source '../SmartBeam.fmu' with a member of that name: extracted into the folder, it was then
    loaded from beside the folder -- a file the archive does not hold."""
    with zipfile.ZipFile(fmus["ssp"]) as z:
        beam, ssd = z.read("resources/SmartBeam.fmu"), z.read("SystemStructure.ssd")
    ssd = ssd.replace(b'source="resources/SmartBeam.fmu"', b'source="../SmartBeam.fmu"')
    bad = rebuild(fmus["ssp"], tmp_path / "slip.ssp", {"SystemStructure.ssd": ssd},
                  extra=[("../SmartBeam.fmu", beam)])
    assert_refused(bad, "SSP slip.ssp: member '../SmartBeam.fmu' has a '..' component")


def test_safe_extract_writes_nothing_outside_its_folder(tmp_path):
    from smartbeam.export.archives import ArchiveError, safe_extract

    for name in ("../evil", "/abs/evil", "a/../../evil"):
        z = tmp_path / "slip.zip"
        with zipfile.ZipFile(z, "w") as zf:
            zf.writestr("ok.txt", b"fine")
            zf.writestr(name, b"evil")
        dest = tmp_path / "dest"
        dest.mkdir()
        with pytest.raises(ArchiveError, match=re.escape(repr(name))):
            safe_extract(z, dest)
        assert list(dest.iterdir()) == []  # refused before anything was written
        assert sorted(p.name for p in tmp_path.iterdir()) == ["dest", "slip.zip"]
        dest.rmdir()


# --- sources outside the archive --------------------------------------------------------------

@pytest.mark.parametrize("source", ["../x.fmu", "/etc/x.fmu", "file:///etc/passwd", "http://example.com/x.fmu"])
def test_a_component_source_outside_the_archive_is_refused(fmus, tmp_path, source):
    bad = shutil.copy(fmus["ssp"], tmp_path / "out.ssp")
    edit_ssd(bad, b'source="resources/SmartBeam.fmu"', f'source="{source}"'.encode())
    assert_refused(bad, f"component beam: source {source!r} points outside the archive")


def test_a_parameter_set_source_outside_the_archive_is_refused(fmus, tmp_path):
    """libcosim and FMPy read a ParameterBinding's source (an .ssv file): it must be in the archive too."""
    bad = shutil.copy(fmus["ssp"], tmp_path / "out.ssp")
    edit_ssd(bad, b"<ssd:ParameterBinding>", b'<ssd:ParameterBinding source="../../params.ssv">')
    assert_refused(bad, "ParameterBinding: source '../../params.ssv' points outside the archive")


# --- zip bombs: refused from the central directory, before anything is inflated ------------------

@pytest.fixture(scope="module")
def bomb(tmp_path_factory):
    """An honest zip bomb: 1.1 GiB of zeros in one member, about 5 MB on disk (2.5 s to write)."""
    from smartbeam.export.archives import MAX_TOTAL_SIZE

    p = tmp_path_factory.mktemp("bomb") / "bomb.fmu"
    chunk = bytes(1 << 24)
    with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED, compresslevel=1) as z:
        z.writestr("modelDescription.xml", b"<fmiModelDescription/>")
        with z.open("resources/zeros", "w", force_zip64=True) as f:
            for _ in range(int(1.1 * (1 << 30)) // len(chunk)):
                f.write(chunk)
    assert p.stat().st_size < 8 << 20
    with zipfile.ZipFile(p) as z:
        assert sum(i.file_size for i in z.infolist()) > MAX_TOTAL_SIZE
    return p


def test_a_zip_bomb_is_refused_before_extraction(bomb, tmp_path):
    from smartbeam.export.archives import ArchiveError, check_archive, safe_extract

    problems = check_archive(bomb, "FMU bomb.fmu")
    assert any("bytes uncompressed, more than the 1073741824 (1 GiB) allowed" in p for p in problems), problems
    assert any("member 'resources/zeros' expands" in p and "more than 100 times" in p for p in problems), problems
    dest = tmp_path / "dest"
    dest.mkdir()
    with pytest.raises(ArchiveError, match="1 GiB"):
        safe_extract(bomb, dest)
    assert list(dest.iterdir()) == []
    with pytest.raises(CosimError, match="1 GiB"):  # our master loads no such FMU
        from smartbeam.cosim.master import FMUInstance

        FMUInstance(bomb, "bomb")


def test_an_ssp_holding_a_zip_bomb_fmu_is_refused(fmus, bomb, tmp_path):
    """The bomb stored in the SSP (no ratio there): the component's own check refuses it."""
    bad = rebuild(fmus["ssp"], tmp_path / "bomb.ssp", {"resources/SmartBeam.fmu": None})
    with zipfile.ZipFile(bad, "a") as z:
        z.write(bomb, "resources/SmartBeam.fmu", compress_type=zipfile.ZIP_STORED)
    assert_refused(bad, "bytes uncompressed, more than the 1073741824 (1 GiB) allowed")
    assert validate_ssp(bad)[0].startswith("component beam (resources/SmartBeam.fmu): ")


@pytest.mark.parametrize("bound, value, make, expected", [
    ("MAX_MEMBERS", 10, lambda z: [z.writestr(f"m{i}", b"") for i in range(11)], "11 members, more than the 10"),
    ("MAX_TOTAL_SIZE", 1000, lambda z: [z.writestr(f"m{i}", bytes(range(256)) * 2) for i in range(2)],
     "1024 bytes uncompressed, more than the 1000"),
], ids=["members", "total-size"])
def test_the_bounds_are_applied(tmp_path, monkeypatch, bound, value, make, expected):
    from smartbeam.export import archives

    p = tmp_path / "a.zip"
    with zipfile.ZipFile(p, "w", zipfile.ZIP_STORED) as z:
        make(z)
    assert archives.check_archive(p) == []
    monkeypatch.setattr(archives, bound, value)
    problems = archives.check_archive(p, "a.zip")
    assert any(expected in q for q in problems), problems


def test_a_small_member_may_compress_well_a_large_one_not(tmp_path):
    from smartbeam.export.archives import RATIO_FLOOR, check_archive

    p = tmp_path / "a.zip"
    with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("small", bytes(RATIO_FLOOR))  # ~1000:1, but 1 MiB: allowed
    assert check_archive(p) == []
    with zipfile.ZipFile(p, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("large", bytes(RATIO_FLOOR + 1))
    assert any("member 'large' expands 1048577 bytes" in q for q in check_archive(p))


# --- FMUs given to the other tools --------------------------------------------------------------

@pytest.fixture
def hostile_beam(fmus, tmp_path):
    """Our SmartBeam FMU, build record and all, with one member more: '/abs/evil'."""
    d = tmp_path / "hostile"
    d.mkdir()
    rebuild(fmus["SmartBeam"], d / "SmartBeam.fmu", extra=[("/abs/evil", b"evil")])
    shutil.copy(fmus["AvcController"], d / "AvcController.fmu")
    return d / "SmartBeam.fmu"


def test_our_master_refuses_a_hostile_fmu(fmus, hostile_beam):
    from smartbeam.cosim.master import CoSimulation

    with pytest.raises(CosimError, match="member '/abs/evil' is an absolute path"):
        with CoSimulation(hostile_beam, fmus["AvcController"]) as cs:
            cs.run(0.01, H)


def test_the_fmu_readers_refuse_a_hostile_fmu(hostile_beam):
    from smartbeam.export.records import read_build_info, validate
    from smartbeam.studies.regress import classify_fmus

    for call in (read_build_info, lambda p: classify_fmus([p])):
        with pytest.raises(ValueError, match="member '/abs/evil' is an absolute path"):
            call(hostile_beam)
    assert any("member '/abs/evil' is an absolute path" in p for p in validate(hostile_beam))


def test_cli_regress_with_a_hostile_fmu_is_a_clear_error(fmus, hostile_beam, capsys):
    from smartbeam.cli import main

    rc = main(["regress", "--fmu-dir", str(fmus["SmartBeam"].parent), str(hostile_beam)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "smartbeam regress: error:" in err and "member '/abs/evil' is an absolute path" in err
    assert "Traceback" not in err


def test_cli_simulate_does_not_use_a_hostile_fmu_dir(hostile_beam, tmp_path, capsys):
    """The hostile pair is not used (and says why); a pair built for the case runs instead."""
    from smartbeam.cli import main

    rc = main(["simulate", "--fmu-dir", str(hostile_beam.parent), "--stop-time", "0.01",
               "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 0, err
    assert f"not using the FMUs in {hostile_beam.parent}" in err and "member '/abs/evil' is an absolute path" in err
    assert (hostile_beam.parent / "matched").is_dir()
