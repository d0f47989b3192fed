"""The house's one-way floors (docs/architecture.md), read from the code's own imports with `ast`:
an import may only point down; writers import core only; no mbuild import hides in a function
(except in cli.py, for start-up time); only the engine adapters and the applications load an engine
(and the checks that compare engines, and the one .osim reader, which reads through OpenSim's API)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "mbuild"

# floor of each top-level room; a module may import its own room and any room on a lower floor
FLOORS = {"core": 1, "inputs": 2, "backends": 2, "engines": 2, "stages": 3, "validate": 4, "report": 5,
          "analysis": 6, "apps": 7, "cli": 8}
# rooms on one floor that must not import each other
SIDEWAYS_BANNED = {("inputs", "backends"), ("inputs", "engines"), ("backends", "inputs"), ("backends", "engines"),
                   ("engines", "inputs"), ("engines", "backends")}
ENGINES = {"mujoco", "opensim", "pybullet"}
ENGINE_USERS = {"engines", "apps", "validate"}  # and inputs/osim.py: the reader through OpenSim's API
ENGINE_FILES = {"inputs/osim.py"}


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        room = rel.parts[0].removesuffix(".py")
        if room == "__init__":
            continue
        yield path, rel, room


def _imports(tree):
    """(node, imported module, inside a function) for every import."""
    parents = {}
    for node in ast.walk(tree):
        for child in ast.iter_child_nodes(node):
            parents[child] = node

    def in_function(node):
        while node in parents:
            node = parents[node]
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                return True
        return False

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield node, a.name, in_function(node)
        elif isinstance(node, ast.ImportFrom) and node.module:
            assert node.level == 0, "imports inside mbuild are absolute"
            yield node, node.module, in_function(node)
            for a in node.names:  # `from mbuild.stages import wrapfit` imports mbuild.stages.wrapfit
                if (PACKAGE.parent / (node.module.replace(".", "/") + f"/{a.name}.py")).is_file():
                    yield node, f"{node.module}.{a.name}", in_function(node)


def _room_of(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "mbuild" or len(parts) < 2:
        return None
    return parts[1]


def test_every_room_has_a_floor():
    assert {room for _, _, room in _modules()} <= set(FLOORS)


@pytest.mark.parametrize("path,rel,room", list(_modules()), ids=lambda x: str(x) if isinstance(x, Path) else None)
def test_imports_point_down(path, rel, room):
    tree = ast.parse(path.read_text())
    bad = []
    for node, module, in_function in _imports(tree):
        target = _room_of(module)
        if target is None:
            top = module.split(".")[0]
            if top in ENGINES and room not in ENGINE_USERS and rel.as_posix() not in ENGINE_FILES:
                bad.append(f"line {node.lineno}: loads the engine {top} (only engines/ and the apps do)")
            continue
        if in_function and room != "cli":
            bad.append(f"line {node.lineno}: imports {module} inside a function")
        if target == room:
            continue
        if target not in FLOORS:
            bad.append(f"line {node.lineno}: imports {module}, in no room")
        elif FLOORS[target] > FLOORS[room]:
            bad.append(f"line {node.lineno}: imports {module} ({target}, floor {FLOORS[target]}) from floor {FLOORS[room]}")
        elif (room, target) in SIDEWAYS_BANNED or (FLOORS[target] == FLOORS[room] and target != room):
            bad.append(f"line {node.lineno}: imports {module} sideways ({room} -> {target})")
    assert not bad, f"{rel}:\n  " + "\n  ".join(bad)


def test_writers_import_core_only():
    """A writer never runs a stage or an engine: backends/ imports core/ and its own modules (the XML
    helpers, a writer's parts such as the .osim writer's forces)."""
    bad = []
    for path, rel, room in _modules():
        if room != "backends":
            continue
        for node, module, _ in _imports(ast.parse(path.read_text())):
            target = _room_of(module)
            if target not in (None, "core", "backends"):
                bad.append(f"{rel}:{node.lineno} imports {module}")
    assert not bad, "\n".join(bad)


def test_reading_a_recipe_runs_no_stage():
    src = (PACKAGE / "inputs" / "recipe.py").read_text()
    assert "mbuild.stages" not in src


def test_the_check_catches_an_upward_import(tmp_path):
    """The test above can fail: an import from core up into stages is caught."""
    tree = ast.parse("from mbuild.stages import pipeline\n")
    found = [(module, _room_of(module)) for _, module, _ in _imports(tree)]
    assert ("mbuild.stages", "stages") in found
    assert FLOORS["stages"] > FLOORS["core"]
