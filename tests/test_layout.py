"""The package's layout holds: every import points one way, no cycle, no private name across modules.

The layers, each importing only from those before it (``smartbeam/__init__.py`` documents them):
runtime -> design -> export -> cosim -> studies -> cli. The FMU slave templates (``fmu_src``) and the
runtime, which every FMU bundles, import only the standard library, numpy and pythonfmu. Imports sit at
the top of modules, except optional dependencies (imported where they are used, so that the package
works without them).
"""
from __future__ import annotations

import ast
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "smartbeam"
LAYERS = ("runtime", "design", "export", "cosim", "studies", "cli")
#: Third-party packages each layer may import (the standard library is always allowed).
THIRD_PARTY = {
    "runtime": {"numpy", "pythonfmu"},
    "design": {"numpy", "scipy", "control", "slycot"},
}
#: Imported inside functions on purpose: optional dependencies (the package imports without them).
OPTIONAL = {"dask", "distributed", "libcosimpy", "tomli", "pyarrow"}


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("")
        parts = ["smartbeam", *rel.parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    for path in sorted((ROOT / "fmu_src").glob("*.py")):  # installed as smartbeam.fmu_src
        name = "smartbeam.fmu_src" + ("" if path.stem == "__init__" else f".{path.stem}")
        out[name] = path
    return out


MODULES = _modules()


def _layer(module: str) -> int | None:
    parts = module.split(".")
    if len(parts) < 2:
        return None  # the package itself (its version and the configuration re-exports)
    if parts[1] == "fmu_src":
        return 0
    return LAYERS.index(parts[1]) if parts[1] in LAYERS else None


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    is_pkg = MODULES[module].name == "__init__.py"
    base = module.split(".")
    base = base[: len(base) - node.level + (1 if is_pkg else 0)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str):
    """``(line, imported module, names or None, top level?)`` of every import in ``module``."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    top = {id(n) for n in tree.body}
    for node in tree.body:  # imports inside a top-level try/if (conditional imports) count as top level
        if isinstance(node, (ast.Try, ast.If)):
            top |= {id(n) for n in ast.walk(node) if isinstance(n, (ast.Import, ast.ImportFrom))}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name, None, id(node) in top
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, node)
            names = [a.name for a in node.names]
            # "from package import module" imports that module
            subs = [n for n in names if f"{target}.{n}" in MODULES]
            for n in subs:
                yield node.lineno, f"{target}.{n}", None, id(node) in top
            rest = [n for n in names if n not in subs]
            if rest or not subs:
                yield node.lineno, target, rest, id(node) in top


def _own(name: str) -> str | None:
    """The smartbeam module ``name`` is (or lies in), else None."""
    while name:
        if name in MODULES:
            return name
        name = name.rpartition(".")[0]
    return None


def test_every_module_is_seen():
    # the walk finds the layers and the slave templates (a guard against a test that checks nothing)
    for layer in LAYERS:
        assert any(_layer(m) == LAYERS.index(layer) for m in MODULES), layer
    assert "smartbeam.fmu_src.smartbeam_beam_slave" in MODULES


def test_imports_point_to_earlier_layers_only():
    bad = []
    for module in MODULES:
        mine = _layer(module)
        for line, target, _, _ in _imports(module):
            own = _own(target)
            if own is None or mine is None:
                continue
            theirs = _layer(own)
            if theirs is not None and theirs > mine:
                bad.append(f"{MODULES[module].relative_to(ROOT)}:{line}: {module} ({LAYERS[mine]}) imports "
                           f"{own} ({LAYERS[theirs]})")
    assert not bad, "\n".join(bad)


def test_runtime_imports_only_numpy_and_pythonfmu():
    stdlib = set(sys.stdlib_module_names)
    bad = []
    for module in MODULES:
        layer = _layer(module)
        if layer is None or LAYERS[layer] not in THIRD_PARTY:
            continue
        allowed = THIRD_PARTY[LAYERS[layer]]
        for line, target, _, _ in _imports(module):
            top = target.split(".")[0]
            if top and top not in stdlib and top not in allowed and _own(target) is None:
                bad.append(f"{MODULES[module].relative_to(ROOT)}:{line}: {target}")
    assert not bad, "\n".join(bad)


def test_no_import_cycle():
    graph = {m: sorted({_own(t) for _, t, _, _ in _imports(m)} - {None, m}) for m in MODULES}
    # a package's __init__ importing its own modules is not a cycle with them
    state: dict[str, int] = {}
    cycles = []

    def visit(m, stack):
        state[m] = 1
        stack.append(m)
        for n in graph[m]:
            if m.startswith(n + ".") or n.startswith(m + "."):
                continue  # a package and its own modules
            if state.get(n) == 1:
                cycles.append(" -> ".join(stack[stack.index(n):] + [n]))
            elif n not in state:
                visit(n, stack)
        stack.pop()
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [])
    assert not cycles, "\n".join(cycles)


def test_no_private_name_used_across_modules():
    bad = []
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        aliases = {}  # local name -> smartbeam module it is bound to
        for line, target, names, _ in _imports(module):
            own = _own(target)
            if own is None or own == module:
                continue
            for n in names or []:
                if n.startswith("_") and not n.startswith("__"):
                    bad.append(f"{path.relative_to(ROOT)}:{line}: imports {n} from {own}")
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if _own(a.name):
                        aliases[a.asname or a.name] = a.name
            elif isinstance(node, ast.ImportFrom):
                target = _resolve(module, node)
                for a in node.names:
                    if f"{target}.{a.name}" in MODULES:
                        aliases[a.asname or a.name] = f"{target}.{a.name}"
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and node.attr.startswith("_") and not node.attr.startswith("__")):
                bad.append(f"{path.relative_to(ROOT)}:{node.lineno}: uses {aliases[node.value.id]}.{node.attr}")
    assert not bad, "\n".join(bad)


def _private_definitions(tree) -> set[str]:
    """Private names a module defines: functions, methods, class attributes and ``self._x`` attributes."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for target in (node.targets if isinstance(node, ast.Assign) else [node.target]):
                for n in ast.walk(target):
                    if isinstance(n, ast.Name):
                        out.add(n.id)
                    elif isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name) and n.value.id == "self":
                        out.add(n.attr)
    return {n for n in out if n.startswith("_") and not n.startswith("__")}


def test_no_private_attribute_of_another_modules_objects():
    # ``obj._x`` where ``_x`` is private to a class of another module (``comp._regimes()``, ``law._u``)
    trees = {m: ast.parse(p.read_text(encoding="utf-8")) for m, p in MODULES.items()}
    defined = {m: _private_definitions(tree) for m, tree in trees.items()}
    bad = []
    for module, tree in trees.items():
        elsewhere = set().union(*(d for m, d in defined.items() if m != module)) - defined[module]
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and node.attr in elsewhere
                    and not (isinstance(node.value, ast.Name) and node.value.id in ("self", "cls"))):
                bad.append(f"{MODULES[module].relative_to(ROOT)}:{node.lineno}: .{node.attr}")
    assert not bad, "\n".join(bad)


def test_imports_at_the_top_of_modules():
    bad = []
    for module, path in MODULES.items():
        for line, target, _, top in _imports(module):
            if not top and target.split(".")[0] not in OPTIONAL:
                bad.append(f"{path.relative_to(ROOT)}:{line}: import of {target} inside a function")
    assert not bad, f"{len(bad)} imports inside functions:\n" + "\n".join(bad)


@pytest.mark.parametrize("layer", LAYERS[:-1])
def test_layers_are_packages(layer):
    assert (PACKAGE / layer / "__init__.py").is_file(), layer
    assert os.path.isfile(PACKAGE / "cli.py")
