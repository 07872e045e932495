"""Algorithm modules never import rclpy (ARCHITECTURE.md, Core vs node).

The thin ROS layer is ``*_node.py`` (one node each) and ``ros_*.py`` (helpers
shared by nodes: QoS, parameter plumbing, the graph runner); nothing else may
import rclpy.
"""

import ast
from pathlib import Path

import pytest

from workspace import PACKAGES, SRC

ROS_MODULES = ("rclpy",)


def ros_imports(path: Path) -> list[str]:
    """Names of ROS client modules a Python file imports (anywhere in it, also inside functions)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module or ""]
        else:
            continue
        found += [n for n in names if n.split(".")[0] in ROS_MODULES]
    return found


def is_ros_layer(path: Path) -> bool:
    return path.name.endswith("_node.py") or path.name.startswith("ros_")


def core_modules() -> list[Path]:
    files = []
    for pkg in PACKAGES:
        files += [p for p in (SRC / pkg / pkg).rglob("*.py") if not is_ros_layer(p)]
    return sorted(files)


def test_there_are_core_modules_to_check():
    assert len(core_modules()) >= 10


@pytest.mark.parametrize("path", core_modules(), ids=lambda p: str(p.relative_to(SRC)))
def test_core_module_does_not_import_rclpy(path):
    assert ros_imports(path) == [], f"{path} imports {ros_imports(path)}; move ROS code into a *_node.py"


def test_checker_catches_hidden_imports(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import numpy\n\ndef f():\n    from rclpy.node import Node\n    import rclpy.qos\n")
    assert ros_imports(bad) == ["rclpy.node", "rclpy.qos"]
