"""The layer contracts hold for imports by name too.

`lint-imports` (pyproject's [tool.importlinter], run by `make lint`) checks the import statements;
a module string handed to `importlib.import_module` / `__import__` is invisible to it. This test
reads every module of each package and fails where such a call can reach a package the layering
forbids (docs/architecture.md: survey -> flightcore <- mavlink_bridge; sitl -> flightcore,
mavlink_bridge; benchmarks above all; survey and sitl independent).
"""

from __future__ import annotations

import ast
import pathlib
import re

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]

# package -> the top-level packages it may not reach, statically or by name
FORBIDDEN: dict[str, frozenset[str]] = {
    "flightcore": frozenset({"sitl", "survey", "mavlink_bridge", "benchmarks", "pymavlink", "mavsdk"}),
    "mavlink_bridge": frozenset({"sitl", "survey", "benchmarks"}),
    "sitl": frozenset({"survey", "benchmarks"}),
    "survey": frozenset({"sitl", "benchmarks"}),
}

# Known by-name imports across the layers in modules that are being moved above the packages
# (a benchmark of several packages belongs in benchmarks/). An entry whose file is gone fails
# test_allowlist_is_current, so the list cannot outlive the move.
# Modules allowed to load a forbidden package by name, each with its reason (none today: the
# benchmarks that loaded sitl and survey by name moved above them, to benchmarks/).
ALLOWED: dict[str, str] = {}

_DOTTED = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*$")
_LOADERS = {"import_module", "__import__"}


def _callee_name(node: ast.Call) -> str | None:
    f = node.func
    if isinstance(f, ast.Name):
        return f.id
    if isinstance(f, ast.Attribute):
        return f.attr
    return None


def dynamic_violations(source: str, forbidden: frozenset[str]) -> list[str]:
    """What in `source` can import a forbidden package by name: each as 'line N: why'.

    A literal argument is checked directly; a computed one (a table of module names, an
    f-string) makes every dotted-name string literal in the module a candidate, since any of
    them may reach the call.
    """
    tree = ast.parse(source)
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and _callee_name(n) in _LOADERS]
    out: list[str] = []
    computed = False
    for call in calls:
        if not call.args:
            continue
        arg = call.args[0]
        if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
            if arg.value.split(".")[0] in forbidden:
                out.append(f"line {call.lineno}: {_callee_name(call)}({arg.value!r})")
        else:
            computed = True
    if computed:
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Constant)
                and isinstance(node.value, str)
                and _DOTTED.match(node.value)
                and node.value.split(".")[0] in forbidden
            ):
                out.append(f"line {node.lineno}: module name {node.value!r} beside a computed import")
    return out


def _modules(package: str) -> list[pathlib.Path]:
    return sorted((REPO / package).rglob("*.py"))


@pytest.mark.parametrize("package", sorted(FORBIDDEN))
def test_no_dynamic_import_dodges_the_layers(package: str) -> None:
    found = {}
    for path in _modules(package):
        rel = path.relative_to(REPO).as_posix()
        if rel in ALLOWED:
            continue
        bad = dynamic_violations(path.read_text(encoding="utf-8"), FORBIDDEN[package])
        if bad:
            found[rel] = bad
    assert not found, f"{package} reaches {sorted(FORBIDDEN[package])} by name: {found}"


def test_allowlist_is_current() -> None:
    for rel, why in ALLOWED.items():
        path = REPO / rel
        assert path.exists(), f"{rel} is gone ({why}): drop it from ALLOWED"
        package = rel.split("/")[0]
        assert dynamic_violations(path.read_text(encoding="utf-8"), FORBIDDEN[package]), (
            f"{rel} no longer imports across the layers by name: drop it from ALLOWED"
        )


@pytest.mark.parametrize(
    ("source", "caught"),
    [
        ("import importlib\nimportlib.import_module('sitl.plant')\n", True),
        ("__import__('survey')\n", True),
        ("from importlib import import_module\nimport_module('mavlink_bridge.server')\n", True),
        # a table of names feeding a computed call: the name in the table is caught
        (
            "import importlib\nM = ('flightcore.fuzzy', 'sitl.bench')\nfor m in M: importlib.import_module(m)\n",
            True,
        ),
        # the same table with only allowed names, and a forbidden name with no loader in sight
        ("import importlib\nM = ('flightcore.fuzzy',)\nfor m in M: importlib.import_module(m)\n", False),
        ("CMD = ['python', '-m', 'sitl.cli']\n", False),
        ("import importlib\nimportlib.import_module('flightcore.control')\n", False),
    ],
)
def test_checker_catches_imports_by_name(source: str, caught: bool) -> None:
    forbidden = FORBIDDEN["flightcore"]
    assert bool(dynamic_violations(source, forbidden)) is caught
