"""Every Sphinx-style reference in planner's docstrings names something that exists.

A ``:mod:``, ``:func:``, ``:class:``, ``:meth:``, ``:attr:``, ``:data:`` or ``:exc:`` role in a
module, class or function docstring of ``planner/`` must resolve: a dotted name from
``planner.`` or ``viz.`` is imported and walked attribute by attribute (a dataclass field
counts as an attribute); a short name (``:func:`evaluate```, ``:meth:`Plan.write```) is looked
up in the documenting class, then its module, then, as Sphinx does, among the top-level names
of every planner module. A leading ``~`` or ``.`` is dropped. An old flat name that
still imports through :mod:`planner._compat` does not count: the docstring names the module.
Names that moved in a rename are caught here, not by a reader.
"""

import ast
import importlib
import pkgutil
import re

import pytest

import planner

ROLE = re.compile(r":(?:mod|func|class|meth|attr|data|exc|obj):`~?\.?([^`<>]+?)`")


def _modules():
    names = [planner.__name__]
    for info in pkgutil.walk_packages(planner.__path__, prefix="planner."):
        names.append(info.name)
    return sorted(n for n in names if not n.endswith("__main__"))


def _docstrings(module):
    """``(owner qualname or '', docstring)`` of the module and every class and function in it."""
    tree = ast.parse(open(module.__file__, encoding="utf-8").read())
    out = [("", ast.get_docstring(tree) or "")]

    def walk(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                name = f"{prefix}{child.name}"
                out.append((name if isinstance(child, ast.ClassDef) else prefix.rstrip("."),
                            ast.get_docstring(child) or ""))
                walk(child, f"{name}.")
    walk(tree, "")
    return out


def _walk(obj, parts):
    for part in parts:
        fields = getattr(obj, "__dataclass_fields__", {})
        if part in fields and not hasattr(obj, part):
            return fields[part]
        if not hasattr(obj, part) and part in getattr(obj, "__annotations__", {}):
            return obj.__annotations__[part]
        obj = getattr(obj, part)
    return obj


_EVERY = {}


def _every_module():
    if not _EVERY:
        for name in _modules():
            _EVERY[name] = importlib.import_module(name)
    return _EVERY.values()


def _resolves(target: str, module, owner: str) -> bool:
    target = target.strip().rstrip("()")
    if target.startswith(("planner.", "viz.")) or target in ("planner", "viz"):
        parts = target.split(".")
        for cut in range(len(parts), 0, -1):  # the longest importable prefix, then attributes
            try:
                base = importlib.import_module(".".join(parts[:cut]))
            except ImportError:
                continue
            if base.__name__ != ".".join(parts[:cut]):
                return False  # an old flat name, aliased by planner._compat: name the module
            try:
                _walk(base, parts[cut:])
                return True
            except AttributeError:
                return False
        return False
    scopes = [module]
    if owner:
        try:
            scopes.insert(0, _walk(module, owner.split(".")))
        except AttributeError:
            pass
    for scope in [*scopes, *_every_module()]:
        try:
            _walk(scope, target.split("."))
            return True
        except AttributeError:
            continue
    # a name of Python, numpy, scipy, pinocchio...: not ours to check
    return not _looks_local(target, module)


def _looks_local(target: str, module) -> bool:
    """A bare name that is not a builtin and not a module-qualified foreign name."""
    head = target.split(".")[0]
    return head not in {"numpy", "np", "scipy", "pinocchio", "pin", "numba", "coal", "hppfcl",
                        "concurrent", "multiprocessing", "os", "signal", "dataclasses",
                        "threading", "subprocess", "json", "pathlib", "typing", "tomllib",
                        "argparse", "logging", "sys", "collections", "functools", "io",
                        "itertools", "math", "time", "warnings", "abc", "contextlib",
                        "importlib", "Exception", "ValueError", "KeyboardInterrupt",
                        "TypeError", "OSError", "RuntimeError", "dict", "list", "tuple",
                        "float", "int", "str", "bool", "None", "threadpoolctl"}


@pytest.mark.parametrize("name", _modules())
def test_docstring_references_resolve(name):
    module = importlib.import_module(name)
    broken = []
    for owner, doc in _docstrings(module):
        for target in ROLE.findall(doc):
            if not _resolves(target, module, owner):
                broken.append(f"{owner or name}: {target}")
    assert not broken, f"{name}: references to nothing: {broken}"


def test_the_check_finds_names_that_do_not_exist():
    from planner.core import numdiff

    assert _resolves("planner.core.numdiff.LastPoint.jacobian", numdiff, "")
    assert _resolves("Jacobian.matrix", numdiff, "")  # a dataclass field
    assert _resolves("jacobian", numdiff, "LastPoint")  # a member of the documenting class
    assert not _resolves("planner.core.numdiff.no_such_function", numdiff, "")
    assert not _resolves("planner.gradients.central_differences", numdiff, "")  # an old name
    assert not _resolves("no_such_function", numdiff, "")
    assert ROLE.findall(":func:`~planner.core.numdiff.LastPoint` and :mod:`.numdiff`") == [
        "planner.core.numdiff.LastPoint", "numdiff"]
