"""The public API's docstrings document its signatures (numpydoc sections), in the spirit of
python-control's docstrings_test.py.

For every public callable of the smartbeam modules -- the names in a module's ``__all__``, or its public
(no underscore) names defined there where it has none or is in the runtime, design, export or cosim layer;
of a class, its public methods defined in it --
the docstring, parsed with :mod:`numpydoc.docscrape`, must

* document every parameter of the signature under Parameters (a class: its constructor's, under
  Parameters or Attributes; a group ``a, b : float`` documents both; ``*args``/``**kwargs`` as ``*args``
  or ``args``; a parameter named with a leading underscore is private and need not be),
* document no parameter the signature does not have (unless it takes ``**kwargs``, which may pass them on),
* have a Returns (or Yields) section if it is annotated to return something other than None, or has a
  ``return`` of a value, or yields.
"""
from __future__ import annotations

import ast
import importlib
import inspect
import pkgutil
import textwrap
import warnings

import pytest
from numpydoc.docscrape import ClassDoc, FunctionDoc

import smartbeam

# Modules whose docstrings are not checked yet (a module and its submodules): none now. Kept, empty, so a
# module can be exempted again while it is reworked (test_allow_list_names_modules_that_exist checks it).
ALLOW_LIST: tuple[str, ...] = ()

SKIP_PACKAGES = ("smartbeam.fmu_src",)  # the slave templates, copied into each FMU


def _allowed(modname: str, names: tuple[str, ...]) -> bool:
    return any(modname == n or modname.startswith(n + ".") for n in names)


def _modules() -> list[str]:
    names = ["smartbeam"]
    for info in pkgutil.walk_packages(smartbeam.__path__, "smartbeam."):
        if not _allowed(info.name, SKIP_PACKAGES):
            names.append(info.name)
    return sorted(names)


# in these packages every public name counts, in __all__ or not; elsewhere a module's __all__ if it has one
ALL_PUBLIC = ("smartbeam.runtime", "smartbeam.design", "smartbeam.export", "smartbeam.cosim")


def _public(module) -> list[tuple[str, object]]:
    """The module's public callables defined in it (re-exports are checked where they are defined)."""
    names = getattr(module, "__all__", None)
    if names is None or _allowed(module.__name__, ALL_PUBLIC):
        names = [n for n in vars(module) if not n.startswith("_")]
    out = []
    for name in names:
        obj = getattr(module, name, None)
        if (inspect.isfunction(obj) or inspect.isclass(obj)) and getattr(obj, "__module__", None) == module.__name__:
            out.append((name, obj))
    return out


def _methods(cls) -> list[tuple[str, object]]:
    out = []
    for name, attr in vars(cls).items():
        if name.startswith("_"):
            continue
        if isinstance(attr, (staticmethod, classmethod)):
            attr = attr.__func__
        if inspect.isfunction(attr):
            out.append((name, attr))
    return out


def _callables() -> list[tuple[str, str, object]]:
    items = []
    for modname in _modules():
        module = importlib.import_module(modname)
        for name, obj in _public(module):
            items.append((modname, name, obj))
            if inspect.isclass(obj):
                items.extend((modname, f"{name}.{m}", f) for m, f in _methods(obj))
    return items


def _documented(section) -> set[str]:
    names = set()
    for p in section:
        for n in p.name.split(","):
            n = n.strip().lstrip("*")
            if n:
                names.add(n)
    return names


def _own_init(cls):
    """The constructor whose parameters the class documents, or None (one inherited from outside smartbeam)."""
    for klass in cls.__mro__:
        if "__init__" in vars(klass):
            if (klass.__module__ or "").split(".")[0] != "smartbeam":
                return None
            return klass.__init__
    return None


def _returns_value(func) -> bool:
    """Whether ``func``'s own body returns a value or yields (nested functions and classes not counted)."""
    func = inspect.unwrap(func)
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(func)))
    except (OSError, TypeError, SyntaxError):
        return False
    node = tree.body[0]
    stack = list(ast.iter_child_nodes(node))
    while stack:
        n = stack.pop()
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Lambda)):
            continue
        if isinstance(n, (ast.Yield, ast.YieldFrom)):
            return True
        if isinstance(n, ast.Return) and n.value is not None and not (
                isinstance(n.value, ast.Constant) and n.value.value is None):
            return True
        stack.extend(ast.iter_child_nodes(n))
    return False


def _problems(qualname: str, obj) -> list[str]:
    # a class's own docstring (inspect.getdoc would give its base's); a method may inherit the one of the
    # method it overrides
    if not (obj.__doc__ if inspect.isclass(obj) else inspect.getdoc(obj)):
        return [f"{qualname}: no docstring"]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpydoc warns of unknown sections and malformed ones
        try:
            # show_class_members=False: only the sections written count (not the properties as Attributes)
            doc = ClassDoc(obj, config={"show_class_members": False}) if inspect.isclass(obj) else FunctionDoc(obj)
        except Exception as exc:  # noqa: BLE001 - reported as the problem
            return [f"{qualname}: numpydoc cannot parse the docstring ({exc})"]
    if inspect.isclass(obj):
        init = _own_init(obj)
        if init is None:
            return []
        func = init
        documented = _documented(doc["Parameters"]) | _documented(doc["Attributes"])
    else:
        func = obj
        documented = _documented(doc["Parameters"])
    sig = inspect.signature(func)
    # an underscore parameter is private (a default bound for speed, such as ``_clear=dict.clear``)
    params = [p for p in sig.parameters.values() if p.name not in ("self", "cls") and not p.name.startswith("_")]
    problems = []
    for p in params:
        if p.name not in documented:
            problems.append(f"{qualname}: parameter {p.name!r} is not documented")
    var_kw = any(p.kind is p.VAR_KEYWORD for p in params)
    if not var_kw:
        for name in sorted(documented - {p.name for p in params}):
            if not inspect.isclass(obj) or name in _documented(doc["Parameters"]):
                problems.append(f"{qualname}: documents {name!r}, which is not a parameter")
    if not inspect.isclass(obj):
        ret = sig.return_annotation
        annotated = ret is not sig.empty and ret not in (None, "None")
        if (annotated or _returns_value(obj)) and not (doc["Returns"] or doc["Yields"]):
            problems.append(f"{qualname}: returns a value but has no Returns section")
    return problems


CALLABLES = _callables()
CHECKED = [c for c in CALLABLES if not _allowed(c[0], ALLOW_LIST)]


def test_the_walk_finds_the_api():
    modules = {m for m, _, _ in CALLABLES}
    assert {"smartbeam.runtime.laws", "smartbeam.design.laws", "smartbeam.cosim.master"} <= modules
    assert len(CHECKED) > 100


def test_allow_list_names_modules_that_exist():
    modules = _modules()
    for name in ALLOW_LIST:
        assert any(_allowed(m, (name,)) for m in modules), f"{name} on the allow-list is no module: remove it"


@pytest.mark.parametrize("modname", sorted({m for m, _, _ in CHECKED}))
def test_public_docstrings_document_the_signature(modname):
    problems = []
    for m, qualname, obj in CHECKED:
        if m == modname:
            problems.extend(_problems(f"{m}.{qualname}", obj))
    assert not problems, "\n".join(problems)
