"""Ground truth stays in the hardware layer: no robot code above it touches the snapshot.

Walks every .py file of robot_agent/ outside robot_agent/hardware/ with ``ast`` and fails
on an import of (or a reference to) the scene snapshot or other ground-truth messages, and
on any identifier or attribute named like ``snapshot``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import robot_agent

ROOT = Path(robot_agent.__file__).parent
HARDWARE = ROOT / "hardware"
GROUND_TRUTH_TYPES = {"SceneSnapshot", "SceneRobot", "GroundTruth", "RobotTruth", "WorldState"}


def _violations(tree: ast.AST) -> list[str]:
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            found += [f"imports {alias.name}" for alias in node.names
                      if alias.name in GROUND_TRUTH_TYPES]
        elif isinstance(node, ast.Name) and (node.id in GROUND_TRUTH_TYPES
                                             or "snapshot" in node.id.lower()):
            found.append(f"name {node.id}")
        elif isinstance(node, ast.Attribute) and (node.attr in GROUND_TRUTH_TYPES
                                                  or "snapshot" in node.attr.lower()):
            found.append(f"attribute .{node.attr}")
        elif isinstance(node, ast.arg) and "snapshot" in node.arg.lower():
            found.append(f"argument {node.arg}")
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)) and (
                "snapshot" in node.name.lower()):
            found.append(f"definition {node.name}")
    return found


def _files_above_hardware() -> list[Path]:
    return [path for path in sorted(ROOT.rglob("*.py")) if HARDWARE not in path.parents]


def test_files_are_found():
    files = _files_above_hardware()
    assert ROOT / "stack.py" in files
    assert any("modules" in path.parts for path in files)
    assert not any(HARDWARE in path.parents for path in files)


def test_no_module_above_the_hardware_layer_touches_the_snapshot():
    problems = []
    for path in _files_above_hardware():
        tree = ast.parse(path.read_text(), filename=str(path))
        problems += [f"{path.relative_to(ROOT.parent)}:{v}" for v in _violations(tree)]
    assert problems == []


def test_the_check_catches_violations():
    sample = ast.parse(
        "from match_runtime.messages import SceneSnapshot\n"
        "def f(frame):\n    return frame.snapshot.own_pose_field\n")
    assert sorted(_violations(sample)) == ["attribute .snapshot", "imports SceneSnapshot"]
    assert _violations(ast.parse("import match_runtime.messages as m\nx = m.SceneSnapshot")) == [
        "attribute .SceneSnapshot"]
