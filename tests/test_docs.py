"""Every code snippet of README.md and docs/ runs, as a reader would run it.

Each fenced block is a test, run in its own temporary folder:

* ``python``: in a fresh process, as a user's script (forked from one that has only imported the
  libraries, which saves their import time per snippet: ``tests/fresh.py``);
* ``sh``: with bash (``set -eu``), this environment's scripts (``smartbeam``) first on the PATH (each
  command a fresh process: these are in the slow tier, ``-m slow``, with the ``integration`` blocks);
* ``toml``: read by the loader it is written for (a sweep grid or a ``--config`` file).

A block preceded by ``<!-- docs-test: integration -->`` builds FMUs or starts a cluster: it is in the
``integration`` tier. One preceded by ``<!-- docs-test: skip ... -->`` is not run (the README's two
commands, which CI runs itself). Blocks fenced as ``text`` are never run.
"""
from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import fresh
import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted(p for p in (ROOT / "docs").rglob("*.md")
                                     if not {"_build", "_generated", "_autosummary"} & set(p.parts))]
RUN = ("python", "sh", "toml")
DIRECTIVE = re.compile(r"<!--\s*docs-test:\s*(\w+)")
TIMEOUT = 600


@dataclass
class Block:
    page: Path
    line: int
    lang: str
    code: str
    mode: str  # "run", "integration" or "skip"

    @property
    def id(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks(page: Path) -> list[Block]:
    """The fenced code blocks of ``page`` (backtick fences, any length, as MyST and GitHub read them)."""
    out, lines, i, mode = [], page.read_text(encoding="utf-8").splitlines(), 0, "run"
    while i < len(lines):
        line = lines[i]
        m = re.match(r"^(\s*)(`{3,})\s*([\w+-]*)", line)
        if m is None:
            d = DIRECTIVE.search(line)
            if d:
                mode = d.group(1)
            elif line.strip():
                mode = "run"
            i += 1
            continue
        indent, fence, lang = m.groups()
        start, body = i + 1, []
        i += 1
        while i < len(lines) and not re.match(rf"^\s*{fence}\s*$", lines[i]):
            body.append(lines[i][len(indent):] if lines[i].startswith(indent) else lines[i])
            i += 1
        i += 1
        out.append(Block(page, start, lang.lower(), "\n".join(body) + "\n", mode))
        mode = "run"
    return out


ALL = [b for page in PAGES for b in blocks(page)]


def _params():
    for b in ALL:
        if b.lang not in RUN:
            continue
        marks = [pytest.mark.integration] if b.mode == "integration" else []
        if b.lang == "sh" or b.mode == "integration":  # the command line end to end (each command a fresh
            marks.append(pytest.mark.slow)             # process), FMU builds, clusters: the slow tier
        if b.mode == "skip":
            marks.append(pytest.mark.skip(reason="docs-test: skip (run elsewhere, e.g. by .ci/run)"))
        elif b.mode not in ("run", "integration"):
            raise ValueError(f"{b.id}: unknown docs-test directive {b.mode!r}")
        yield pytest.param(b, id=b.id, marks=marks)


def _env() -> dict:
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    env["MPLBACKEND"] = "Agg"
    env.pop("PYTHONPATH", None)  # the installed package, as a reader has it
    return env


@pytest.mark.parametrize("block", list(_params()))
def test_snippet_runs(block: Block, tmp_path):
    if block.lang == "sh":
        r = subprocess.run(["bash", "-euc", block.code], cwd=tmp_path, env=_env(), capture_output=True, text=True,
                           timeout=TIMEOUT)
    else:  # a fresh Python process (forked from one that has only made the imports: tests/fresh.py)
        code, argv = (block.code, []) if block.lang == "python" else (TOML_CHECK, [block.code])
        r = fresh.run("code", code, argv, cwd=tmp_path, env=_env(), timeout=TIMEOUT)
    assert r.returncode == 0, f"{block.id} ({block.lang}) failed, exit {r.returncode}:\n{block.code}\n" \
                              f"--- stdout\n{r.stdout[-3000:]}\n--- stderr\n{r.stderr[-3000:]}"


# A TOML block is a sweep grid when a table holds lists of values (or there are [[case]] tables), else a --config
# file.
TOML_CHECK = """
import sys
from pathlib import Path
try:
    import tomllib
except ImportError:
    import tomli as tomllib
text = sys.argv[1]
data = tomllib.loads(text)
Path("file.toml").write_text(text)
grid = "case" in data or any(isinstance(v, list) and not all(isinstance(x, dict) for x in v)  # ([[beam.patch]])
                             for t in data.values() if isinstance(t, dict) for v in t.values())
if grid:
    from smartbeam.studies.sweep import load_grid
    print(load_grid("file.toml"))
else:
    from smartbeam.studies.configfile import load_config_file
    print(load_config_file("file.toml"))
"""


def test_every_page_has_its_blocks_found():
    """The extractor finds the snippets the pages are known to have (it does not silently skip them)."""
    readme = [b for b in ALL if b.page.name == "README.md"]
    assert [b.lang for b in readme if b.mode == "skip"] == ["sh", "sh"]  # the two commands
    assert any(b.lang == "python" and b.mode == "run" for b in readme)
    assert any(b.lang == "python" and b.mode == "integration" for b in ALL)


def test_readme_two_commands_unchanged():
    """The README's two commands are the first thing after its introduction, word for word."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    first = text.split("\n## ", 2)[1]
    assert first.startswith("Two commands")
    assert "python3 -m venv .venv && .venv/bin/pip install -e . && .venv/bin/smartbeam report" in first
    assert 'python3 -m venv .venv && .venv/bin/pip install -e ".[test]" && .venv/bin/python -m pytest' in first


@pytest.mark.parametrize("page", [p for p in PAGES if p.name == "README.md"], ids=lambda p: p.name)
def test_readme_links_resolve(page):
    """Every relative link of the README names a file that exists (Sphinx checks the docs' own links)."""
    missing = []
    for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text(encoding="utf-8")):
        if "://" not in target and not (page.parent / target).exists():
            missing.append(target)
    assert not missing


def test_generated_tables_are_stamped():
    """Every measured table the docs include names the command, the machine and the commit it came from."""
    files = sorted((ROOT / "docs" / "_generated").glob("*.md"))
    assert files
    for f in files:
        text = f.read_text(encoding="utf-8")
        assert text.startswith("<!-- "), f.name
        assert "python benchmarks/" in text and "commit " in text and "Python 3." in text, f.name


def test_contract_names_every_fmu_variable():
    """The FMU contract page (with the model's parameter table it links to) names every variable of every FMU,
    as the interface description in code has them."""
    from smartbeam.runtime.interface import INTERFACES

    text = (ROOT / "docs" / "fmu" / "contract.md").read_text(encoding="utf-8") \
        + (ROOT / "docs" / "user" / "model.md").read_text(encoding="utf-8")
    missing = [f"{model}.{v.name}" for model, variables in INTERFACES.items() for v in variables
               if f"`{v.name}`" not in text]
    assert not missing
