"""Every compiled kernel module lists its reference twins (the convention of core.compiled).

For each kernel module the docstring has a ``Reference twins:`` list; each item names the
entry that runs the kernel, the twin (a plain numpy function ``reference_<entry>``, not a
compiled one) and the test file that compares them, and that file calls the twin. The
kinematics kernel's twin is Pinocchio itself (``planner.model.kinematics.pinocchio_kinematics``,
the entry's signature), named but not ``reference_``.
"""

import importlib
import re
from pathlib import Path

import numba
import pytest

TESTS = Path(__file__).resolve().parent

#: Every module of compiled kernels.
KERNEL_MODULES = ("planner.collision.distance_kernels", "planner.collision.proxy_kernel",
                  "planner.dynamics.rollout_kernel", "planner.model.kinematics_kernel",
                  "planner.paths.paper_kernel", "planner.paths.peak_kernel")
#: Twins that are not ``reference_*`` numpy functions, with the reason.
OTHER_TWINS = {"planner.model.kinematics.pinocchio_kinematics": "Pinocchio is the reference"}

ROLE = re.compile(r":(?:func|meth):`~?([\w.]+)`")


def _items(module_name):
    doc = importlib.import_module(module_name).__doc__
    assert "Reference twins" in doc, f"{module_name} lists no reference twins"
    section = doc.split("Reference twins", 1)[1]
    items = re.split(r"\n- ", section)[1:]
    assert items, f"{module_name}: the Reference twins list is empty"
    return [" ".join(item.split()) for item in items]


def _resolve(dotted):
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        for part in parts[cut:]:
            obj = getattr(obj, part)
        return obj
    raise ImportError(dotted)


def test_every_kernel_module_is_listed():
    found = {f"planner.{p.parent.name}.{p.stem}" for p in (TESTS.parent / "planner").glob(
        "*/*_kernel*.py")}
    assert found == set(KERNEL_MODULES)


@pytest.mark.parametrize("module_name", KERNEL_MODULES)
def test_each_kernel_names_a_plain_twin_and_the_test_that_calls_it(module_name):
    for item in _items(module_name):
        twins = [name for name in ROLE.findall(item)
                 if name.rsplit(".", 1)[-1].startswith("reference_") or name in OTHER_TWINS]
        assert twins, f"{module_name}: no twin in {item!r}"
        tests = re.findall(r"``(tests/test_\w+\.py)``", item)
        assert tests, f"{module_name}: no test file in {item!r}"
        for name in twins:
            twin = _resolve(name)
            assert callable(twin) and not isinstance(twin, numba.core.dispatcher.Dispatcher), \
                f"{name} is not a plain Python function"
            for test in tests:
                text = (TESTS.parent / test).read_text()
                assert name.rsplit(".", 1)[-1] in text, f"{test} does not call {name}"
