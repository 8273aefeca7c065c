"""The robot stack sees only messages: never the simulator, never ground truth."""

import ast
import subprocess
import sys
from pathlib import Path

import turtlescout

PACKAGE = Path(turtlescout.__file__).parent
FORBIDDEN = ("turtlescout.sim", "turtlescout.world", "turtlescout.contest", "mujoco")


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def _robot_modules() -> list[Path]:
    return [*sorted((PACKAGE / "robot").rglob("*.py")), PACKAGE / "msgs.py"]


def test_robot_stack_source_never_imports_simulator_or_ground_truth():
    offenders = {
        f"{path.relative_to(PACKAGE)} imports {name}"
        for path in _robot_modules()
        for name in _imports(path)
        if name.startswith(FORBIDDEN)
    }
    assert not offenders


def test_robot_stack_loads_without_simulator_or_world():
    modules = [
        "turtlescout." + ".".join(p.relative_to(PACKAGE).with_suffix("").parts)
        for p in _robot_modules()
    ]
    modules = [m.removesuffix(".__init__") for m in modules]
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "from turtlescout.robot.controllers import CONTROLLERS, load_controller\n"
        "for name in CONTROLLERS: load_controller(name)\n"
        "from turtlescout.robot.mapping import MAPPERS, make_mapper\n"
        "for name in MAPPERS: make_mapper(name)\n"
        f"bad = [m for m in sys.modules if m.startswith({FORBIDDEN!r})]\n"
        "print(bad); sys.exit(1 if bad else 0)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_guard_would_catch_a_forbidden_import(tmp_path):
    bad = tmp_path / "cheat.py"
    bad.write_text("from turtlescout.sim.simulator import Simulator\nimport mujoco\n")
    assert {n for n in _imports(bad) if n.startswith(FORBIDDEN)} == {
        "turtlescout.sim.simulator",
        "mujoco",
    }
