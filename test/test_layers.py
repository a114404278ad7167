"""The layer rule and the file-size rule, read from the source (ast): every import of every module
of nurbs_interp_ros, function-level ones included, and every module named in a string (``python
-m``, ``importlib.import_module``).

Layers, lowest first; a module imports only its own layer or lower ones:

0. ``core``: the paper's steps, pure numpy, reads no file (and ``nurbs_interp_ros/__init__``);
1. ``files``: ``config`` (the params files) and ``plots`` (figures of core plans written as
   PNG): the package's file I/O below the robot; they import only core;
2. ``robot``: arm, IK, checks, MuJoCo, the drive (no ROS);
3. ``cli``: ``nurbs_plan``;
4. ``ros``: the nodes, their helpers and the transport;
5. ``bench``: ``nurbs_bench``.

Within ``ros``: the node modules (``planner_node``, ``sim_node``) are imported by nothing (the
tools start them as processes), and the transport (the stand-in for rclpy) imports nothing of the
package but itself and ``config``.

No module is longer than MAX_LINES. No file is exempt: the package has no generated tables in
Python (the generated XB7 URDF is XML).
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "nurbs_interp_ros"
MAX_LINES = 450
LAYERS = {"core": 0, "files": 1, "robot": 2, "cli": 3, "ros": 4, "bench": 5}
NODE_MODULES = ("nurbs_interp_ros.ros.planner_node", "nurbs_interp_ros.ros.sim_node")
TRANSPORT = "nurbs_interp_ros.ros.transport"
_MODULE_NAME = re.compile(r"^nurbs_interp_ros(\.\w+)+$")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer(module: str) -> str:
    """The layer of a module of the package (KeyError: a module that has none)."""
    parts = module.split(".")
    if len(parts) == 1 or parts[1] == "core":
        return "core"
    return {"config": "files", "plots": "files", "robot": "robot", "cli": "cli", "ros": "ros",
            "bench": "bench", "bench_retime": "bench", "bench_reaction": "bench"}[parts[1]]


def imports(source: str, module: str, is_package: bool = False) -> list[tuple[int, str]]:
    """(line, module) for every import in ``source`` (``from a import b`` gives ``a`` and
    ``a.b``: b may be a module) and every string constant that names a package module."""
    package = module if is_package else module.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            out.append((node.lineno, name))
            out += [(node.lineno, f"{name}.{a.name}") for a in node.names if a.name != "*"]
        elif isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) \
                and _MODULE_NAME.match(node.value):
            out.append((node.lineno, node.value))
    return out


def violations(source: str, module: str, is_package: bool = False) -> list[str]:
    """The rule breaks of one module (the messages name the line and the import)."""
    own = layer(module)
    found = []
    for line, name in imports(source, module, is_package):
        if not (name == "nurbs_interp_ros" or name.startswith("nurbs_interp_ros.")):
            continue
        target = layer(name)
        if LAYERS[target] > LAYERS[own]:
            found.append(f"{module}:{line}: {own} imports {name} ({target})")
        if any(name == m or name.startswith(m + ".") for m in NODE_MODULES):
            found.append(f"{module}:{line}: imports the node module {name}")
        if module.startswith(TRANSPORT) and not (name.startswith(TRANSPORT)
                                                 or layer(name) in ("core", "files")):
            found.append(f"{module}:{line}: the transport imports {name}")
    return found


def package_modules() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py"))


def test_the_checker_finds_upward_imports():
    """The checker itself, on made-up modules: it must be able to fail."""
    src = "import numpy\n\ndef f():\n    from ..ros.realtime import PERIOD\n    return PERIOD\n"
    assert violations(src, "nurbs_interp_ros.robot.x") == [
        "nurbs_interp_ros.robot.x:4: robot imports nurbs_interp_ros.ros.realtime (ros)",
        "nurbs_interp_ros.robot.x:4: robot imports nurbs_interp_ros.ros.realtime.PERIOD (ros)"]
    assert violations("from .. import plots\n", "nurbs_interp_ros.core.x") == [
        "nurbs_interp_ros.core.x:1: core imports nurbs_interp_ros.plots (files)"]
    assert violations("from .. import cli\n", "nurbs_interp_ros.robot", is_package=True) == [
        "nurbs_interp_ros.robot:1: robot imports nurbs_interp_ros.cli (cli)"]
    assert violations("from .planner_node import X\n", "nurbs_interp_ros.ros.tools") == [
        "nurbs_interp_ros.ros.tools:1: imports the node module nurbs_interp_ros.ros.planner_node",
        "nurbs_interp_ros.ros.tools:1: imports the node module "
        "nurbs_interp_ros.ros.planner_node.X"]
    assert violations("from ..jobs import JobQueue\n", "nurbs_interp_ros.ros.transport.x") == [
        "nurbs_interp_ros.ros.transport.x:1: the transport imports nurbs_interp_ros.ros.jobs",
        "nurbs_interp_ros.ros.transport.x:1: the transport imports "
        "nurbs_interp_ros.ros.jobs.JobQueue"]
    assert violations("subprocess.run(['-m', 'nurbs_interp_ros.bench'])\n",
                      "nurbs_interp_ros.cli") == [
        "nurbs_interp_ros.cli:1: cli imports nurbs_interp_ros.bench (bench)"]
    assert violations("from ..config import flatten\nfrom .model import M\n",
                      "nurbs_interp_ros.robot.x") == []


def test_no_module_imports_upward():
    found = []
    for path in package_modules():
        found += violations(path.read_text(encoding="utf-8"), module_name(path),
                            path.name == "__init__.py")
    assert not found, "\n".join(found)


def test_every_module_has_a_layer():
    for path in package_modules():
        assert layer(module_name(path)) in LAYERS


@pytest.mark.parametrize("path", package_modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_no_module_is_longer_than_450_lines(path):
    lines = len(path.read_text(encoding="utf-8").splitlines())
    assert lines <= MAX_LINES, f"{path.relative_to(ROOT)}: {lines} lines"


# ----------------------------------------------------------------- core and config (from test_config)
def _imports(path: Path) -> list[str]:
    return [name for _, name in imports(path.read_text(encoding="utf-8"), module_name(path),
                                        path.name == "__init__.py")]


def test_core_imports_only_core_and_reads_no_file():
    for path in sorted((PACKAGE / "core").glob("*.py")):
        for name in _imports(path):
            if name.startswith("nurbs_interp_ros"):
                assert name.startswith("nurbs_interp_ros.core"), f"{path.name} imports {name}"
            assert name.split(".")[0] not in ("yaml", "os", "pathlib", "io"), f"{path.name}: {name}"
        assert "open(" not in path.read_text(), path.name


def test_config_imports_only_core():
    for name in _imports(PACKAGE / "config.py"):
        if name.startswith("nurbs_interp_ros"):
            assert name.startswith("nurbs_interp_ros.core"), name


def test_plots_import_nothing_of_the_package_but_core():
    for name in _imports(PACKAGE / "plots.py"):
        if name.startswith("nurbs_interp_ros"):
            assert name.startswith("nurbs_interp_ros.core"), name
