"""The compile cache of the standalone FMUs (smartbeam.export.compilecache): a hit copies the library that
the first compile of the same inputs wrote, any changed input misses, a command naming files outside the
sources is not cached, a failed compile stores nothing, an unwritable cache only costs the compile.

References: none numeric; the libraries compared are the ones this file's builds write.
"""
from __future__ import annotations

import shutil
import subprocess
import zipfile
from pathlib import Path

import pytest

from smartbeam.export import compilecache
from smartbeam.export.compilecache import CACHE_ENV, compile_key
from smartbeam.export.pythonfmus import build_records
from smartbeam.export.standalone import build_standalone, compile_sources, find_compiler

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(find_compiler() is None, reason="no C compiler to build the standalone FMUs")]


def _binaries(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as z:
        return {n: z.read(n) for n in z.namelist() if n.startswith("binaries/")}


def _entries(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.is_file()] if folder.exists() else []


@pytest.fixture(scope="module")
def records():
    return build_records()


def test_a_hit_is_the_fresh_library_and_runs_no_compiler(records, tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv(CACHE_ENV, str(cache))
    fresh = build_standalone(tmp_path / "a", records, verbose=False, models=("TipForce",), standards=("2.0",))
    stored = _entries(cache)
    assert stored, "the fresh build stored nothing"

    def no_compiler(*args, **kwargs):
        raise AssertionError(f"a compiler ran on a cache hit: {args[0] if args else kwargs}")

    monkeypatch.setattr(subprocess, "Popen", no_compiler)
    again = build_standalone(tmp_path / "b", records, verbose=False, models=("TipForce",), standards=("2.0",))
    assert _binaries(again["TipForce"]) == _binaries(fresh["TipForce"])
    assert sorted(_entries(cache)) == sorted(stored)


def test_any_changed_input_misses(tmp_path, monkeypatch):
    src = tmp_path / "one" / "sources"
    src.mkdir(parents=True)
    (src / "a.c").write_text("int f(void) { return 1; }\n")
    (src / "a.h").write_text("#define X 1\n")
    out = tmp_path / "one" / "binaries" / "linux64" / "A.so"
    cc = find_compiler()

    def key(folder=src, flags=("-O2",), lib=out, compiler=cc):
        return compile_key([*compiler, *flags, f"-I{folder}", str(folder / "a.c"), "-o", str(lib), "-lm"],
                           folder, lib)

    base = key()
    # the same inputs in another temporary folder: the same key
    other = tmp_path / "two" / "sources"
    shutil.copytree(src, other)
    assert key(folder=other, lib=tmp_path / "two" / "binaries" / "linux64" / "A.so") == base
    # a flag, the library's name, the compiler, a header's content, a file more: each misses
    assert key(flags=("-O0",)) != base
    assert key(lib=out.with_name("B.so")) != base
    assert key(compiler=["clang-that-is-not-there"]) != base
    (other / "a.h").write_text("#define X 2\n")
    assert key(folder=other, lib=tmp_path / "two" / "A.so") != base
    (other / "a.h").write_text("#define X 1\n")
    (other / "b.h").write_text("\n")
    assert key(folder=other, lib=tmp_path / "two" / "A.so") != base
    # a compiler path variable
    monkeypatch.setenv("CPATH", str(tmp_path))
    assert key() != base
    monkeypatch.delenv("CPATH")
    assert key() == base
    # a file or folder outside the sources (its content is not in the key): not cached at all
    (tmp_path / "x.h").write_text("\n")
    assert key(flags=("-O2", "-include", str(tmp_path / "x.h"))) is None
    assert key(flags=("-O2", f"-L{tmp_path}")) is None
    assert compile_key([*cc, f"{src}/../x.h", "-o", str(out)], src, out) is None


def test_an_unwritable_cache_only_costs_the_compile(records, tmp_path, monkeypatch):
    """A cache folder that cannot be written (here: a file in its place) warns and builds as without it."""
    blocker = tmp_path / "cache"
    blocker.write_text("not a folder\n")
    monkeypatch.setenv(CACHE_ENV, str(blocker))
    with pytest.warns(RuntimeWarning, match="could not store a compiled library"):
        fmu = build_standalone(tmp_path / "a", records, verbose=False, windows=False, models=("TipForce",),
                               standards=("2.0",))["TipForce"]
    assert _binaries(fmu) and blocker.read_text() == "not a folder\n"


def test_a_failed_compile_stores_nothing(records, tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    monkeypatch.setenv(CACHE_ENV, str(cache))
    fmu = build_standalone(tmp_path / "a", records, verbose=False, models=("TipForce",),
                           standards=("2.0",))["TipForce"]
    before = _entries(cache)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path / "x")
    data = tmp_path / "x" / "sources" / "model_data.c"
    data.write_text(data.read_text() + "\nthis is not C;\n")
    with pytest.raises(RuntimeError, match="compiling TipForce's standalone FMU failed"):
        compile_sources(tmp_path / "x" / "sources", "TipForce", tmp_path / "lib" / "TipForce.so")
    assert sorted(_entries(cache)) == sorted(before)


def test_without_the_variable_nothing_is_cached(records, tmp_path, monkeypatch):
    monkeypatch.delenv(CACHE_ENV, raising=False)
    assert compilecache.cache_folder() is None
    monkeypatch.setenv(CACHE_ENV, "")
    assert compilecache.cache_folder() is None

    def no_cache(*args, **kwargs):
        raise AssertionError("the cache was used without the variable")

    monkeypatch.setattr(compilecache, "fetch", no_cache)
    monkeypatch.setattr(compilecache, "store", no_cache)
    fmu = build_standalone(tmp_path / "a", records, verbose=False, models=("TipForce",),
                           standards=("2.0",))["TipForce"]
    assert _binaries(fmu)
