"""The layer rules, read from the source: who may import whom."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "tamp"


def imported_modules(path: Path) -> set[str]:
    """Every module a file imports, at the top or inside a function, relative ones resolved."""
    package = ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts[:-1])
    return imports_in(path.read_text(), package)


def imports_in(source: str, package: str) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parts, base] if base else parts)
            out.add(base)
    return out


def modules_of(folder: str) -> list[Path]:
    return sorted((PACKAGE / folder).rglob("*.py"))


def test_the_import_reader_sees_lazy_and_relative_imports() -> None:
    source = ("import math\n"
              "def f():\n    from tamp.motion.timing import hold\n"
              "def g():\n    from ..motion import grasps\n    from . import world\n")
    assert imports_in(source, "tamp.sim") == {"math", "tamp.motion.timing", "tamp.motion",
                                              "tamp.sim"}


@pytest.mark.parametrize("path", modules_of("sim"), ids=lambda p: p.name)
def test_no_simulator_module_imports_the_motion_layer_or_the_executor(path: Path) -> None:
    bad = {m for m in imported_modules(path)
           if m.startswith(("tamp.motion", "tamp.executor", "tamp.bench", "tamp.cli"))}
    assert not bad, f"{path.name} imports {sorted(bad)}"


@pytest.mark.parametrize("path", modules_of("core"), ids=lambda p: p.name)
def test_the_value_types_are_a_leaf_package(path: Path) -> None:
    project = {m for m in imported_modules(path) if m.startswith("tamp")}
    assert all(m.startswith("tamp.core") for m in project), f"{path.name} imports {project}"
    third_party = {m.split(".")[0] for m in imported_modules(path)} - {"tamp", "numpy"}
    assert third_party <= {"__future__", "math", "dataclasses", "enum", "typing",
                           "collections"}, third_party


@pytest.mark.parametrize("path", modules_of("task"), ids=lambda p: p.name)
def test_the_task_layer_is_pure_geometry(path: Path) -> None:
    bad = {m for m in imported_modules(path)
           if m.split(".")[0] in ("pybullet", "ompl", "fcl", "trimesh")
           or m.startswith(("tamp.sim", "tamp.motion", "tamp.executor"))}
    assert not bad, f"{path.name} imports {sorted(bad)}"


def test_the_task_layer_does_not_import_the_robots_layer() -> None:
    users = {p.name for p in modules_of("task")
             if any(m.startswith("tamp.robots") for m in imported_modules(p))}
    assert not users, f"{sorted(users)} import tamp.robots: the robot's numbers come as values"


def test_no_two_task_modules_import_each_other_even_lazily() -> None:
    graph = {f"tamp.task.{p.stem}": {m for m in imported_modules(p)
                                      if m.startswith("tamp.task.")}
             for p in modules_of("task")}

    def reaches(start: str, goal: str, seen: set[str]) -> bool:
        for m in graph.get(start, ()):
            if m == goal or (m not in seen and reaches(m, goal, seen | {m})):
                return True
        return False

    circles = sorted(m for m in graph if reaches(m, m, {m}))
    assert not circles, f"import circles through {circles}"


@pytest.mark.parametrize("name", ["policy.py", "push_policy.py", "hand.py", "actions.py"])
def test_the_executors_choices_are_made_without_the_simulator(name: str) -> None:
    bad = {m for m in imported_modules(PACKAGE / "executor" / name)
           if m.split(".")[0] in ("pybullet", "ompl") or m.startswith("tamp.sim")}
    assert not bad, f"{name} imports {sorted(bad)}"


def test_ompl_is_imported_by_the_adapter_alone() -> None:
    users = {p.relative_to(PACKAGE).as_posix() for p in PACKAGE.rglob("*.py")
             if any(m.split(".")[0] == "ompl" for m in imported_modules(p))}
    assert users == {"motion/ompl_adapter.py"}
