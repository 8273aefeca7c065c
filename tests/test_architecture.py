"""The house rules: one-way layers, no import circles, and a robot stack that sees only
messages (never the simulator, never ground truth)."""

import ast
import subprocess
import sys
from pathlib import Path

import turtlescout

PACKAGE = Path(turtlescout.__file__).parent
FORBIDDEN = ("turtlescout.sim", "turtlescout.world", "turtlescout.contest", "mujoco")

# Data every layer may read: errors, geometry, the robot descriptions and the rulebook.
BASE = ("errors", "geometry", "descriptions", "rulebook")
# What each layer may import from the package, besides itself. Data flows one way:
# world -> sim -> msgs -> robot -> contest -> outputs; the API, bench, the Gymnasium
# environment and the CLI call play().
ALLOWED = {
    "errors": (),
    "geometry": (),
    "descriptions": (),
    "rulebook": ("errors", "descriptions"),
    "msgs": BASE,
    # The OS-level sandbox for user code (bubblewrap, seccomp, limits): nothing else.
    "sandbox": ("errors",),
    "world": BASE,
    "sim": (*BASE, "world", "msgs"),
    "robot": (*BASE, "msgs", "sandbox"),
    "contest": (*BASE, "world", "sim", "msgs", "robot", "sandbox"),
    # The ROS bridge turns messages into ROS messages and back: like the robot stack, it
    # never sees the simulator or ground truth.
    "ros": (*BASE, "msgs", "robot", "sandbox"),
    "outputs": (*BASE, "world", "msgs", "contest", "ros"),
    "api": (*BASE, "world", "sim", "msgs", "robot", "contest", "outputs", "ros", "sandbox"),
    "bench": (*BASE, "world", "sim", "msgs", "robot", "contest", "outputs", "api", "sandbox"),
    "gym": (*BASE, "world", "sim", "msgs", "robot", "contest", "outputs", "api", "sandbox"),
    # Grading plays each run through the command line, in a process of its own.
    "grade": (*BASE, "world", "contest", "outputs", "ros", "bench", "sandbox"),
    "commands": (*BASE, "world", "sim", "msgs", "robot", "contest", "outputs", "api", "bench",
                 "grade", "ros", "sandbox"),
    "cli": ("errors", "commands"),
}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts).removesuffix(".__init__")


def _imports(path: Path, top_level_only: bool = False) -> set[str]:
    """Modules imported by a file (``from a import b`` gives ``a`` and ``a.b``): every
    import, in functions too, but those under ``if TYPE_CHECKING:`` (annotations only,
    never run); ``top_level_only`` keeps the module-level statements alone."""
    tree = ast.parse(path.read_text())
    typing_only = {id(n) for node in ast.walk(tree)
                   if isinstance(node, ast.If) and ast.unparse(node.test).endswith("TYPE_CHECKING")
                   for n in ast.walk(node)}
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    names = set()
    for node in nodes:
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


def _layer(module: str) -> str:
    return module.split(".")[1]


def _package_modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if p != PACKAGE / "__init__.py")


def test_every_module_imports_only_the_layers_below_it():
    offenders = []
    for path in _package_modules():
        layer = _layer(_module_name(path))
        assert layer in ALLOWED, f"{path.relative_to(PACKAGE)}: a new layer? add it to ALLOWED"
        for name in _imports(path):
            if name.startswith("turtlescout.") and name.count(".") >= 1:
                other = _layer(name)
                if other != layer and other not in ALLOWED[layer]:
                    offenders.append(f"{path.relative_to(PACKAGE)} ({layer}) imports {name}")
    assert not offenders, "\n".join(offenders)


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A path ``a -> ... -> a`` in ``graph`` (node -> successors), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done

    def visit(m: str, path: list[str]) -> list[str] | None:
        state[m] = 1
        for n in sorted(graph.get(m, ())):
            if state.get(n) == 1:
                return [*path, m, n]
            if n not in state and (cycle := visit(n, [*path, m])):
                return cycle
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (cycle := visit(m, [])):
            return cycle
    return None


def _import_graph(package: Path) -> dict[str, set[str]]:
    """Module -> the modules of ``package`` it imports, anywhere in it (a function-level
    import closes a circle as surely as a top-level one, only later)."""
    paths = sorted(p for p in package.rglob("*.py") if p != package / "__init__.py")
    modules = {".".join(p.relative_to(package.parent).with_suffix("").parts)
               .removesuffix(".__init__"): p for p in paths}
    return {m: {n for n in _imports(p) if n in modules and n != m} for m, p in modules.items()}


def test_no_import_circle_between_modules():
    cycle = find_cycle(_import_graph(PACKAGE))
    assert cycle is None, " -> ".join(cycle)


def test_the_circle_guard_sees_a_function_level_circle(tmp_path):
    pkg = tmp_path / "pkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from pkg.b import B\n")
    (pkg / "b.py").write_text("def later():\n    from pkg.a import A\n")
    (pkg / "c.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
                              "    from pkg.a import A\n")
    graph = _import_graph(pkg)
    assert graph["pkg.c"] == set()  # annotations only: no edge
    assert find_cycle(graph) == ["pkg.a", "pkg.b", "pkg.a"]


def test_run_records_import_nothing_else_of_the_package_but_the_capabilities():
    code = (
        "import sys, turtlescout.contest.records\n"
        "print(sorted(m for m in sys.modules if m.startswith('turtlescout')))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert eval(out) == ["turtlescout", "turtlescout.contest", "turtlescout.contest.records",
                         "turtlescout.robot", "turtlescout.robot.capabilities"]


def _robot_modules() -> list[Path]:
    return [*sorted((PACKAGE / "robot").rglob("*.py")), PACKAGE / "msgs.py"]


def test_robot_stack_imports_only_messages_descriptions_errors_and_geometry():
    allowed = ("turtlescout.robot", "turtlescout.msgs", "turtlescout.errors",
               "turtlescout.geometry", "turtlescout.sandbox", "turtlescout.descriptions",
               "turtlescout.rulebook")
    offenders = {
        f"{path.relative_to(PACKAGE)} imports {name}"
        for path in _robot_modules()
        for name in _imports(path)
        if (name.startswith("turtlescout.") and not name.startswith(allowed))
        or name.startswith("mujoco")
    }
    assert not offenders


def test_robot_stack_loads_without_simulator_or_world():
    modules = [_module_name(p) for p in _robot_modules()]
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "from turtlescout.robot.controllers import CONTROLLERS, load_controller\n"
        "for name in CONTROLLERS: load_controller(name)\n"
        "from turtlescout.robot.mapping import MAPPERS, make_mapper\n"
        "from turtlescout.descriptions import TURTLEBOT2\n"
        "for name in MAPPERS: make_mapper(name, robot=TURTLEBOT2)\n"
        f"bad = [m for m in sys.modules if m.startswith({FORBIDDEN!r})]\n"
        "print(bad); sys.exit(1 if bad else 0)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_the_guards_would_catch_a_forbidden_import_and_a_circle(tmp_path):
    bad = tmp_path / "cheat.py"
    bad.write_text("from turtlescout.sim.simulator import Simulator\nimport mujoco\n")
    assert {n for n in _imports(bad) if n.startswith(FORBIDDEN)} >= {
        "turtlescout.sim.simulator",
        "mujoco",
    }
    assert "turtlescout.sim.simulator.Simulator" in _imports(bad, top_level_only=True)
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b", "c"}, "b": {"c"}, "c": set()}) is None


CAPABILITIES = ("label", "status", "state", "explored_at_s", "close", "wait_started",
                "profile", "trajectory")


def _getattr_capabilities(path: Path, root: Path = PACKAGE) -> list[str]:
    """``getattr(x, "name", ...)`` calls in ``path`` whose name is a capability's."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                and node.func.id in ("getattr", "hasattr") and len(node.args) >= 2
                and isinstance(node.args[1], ast.Constant)
                and node.args[1].value in CAPABILITIES):
            found.append(f"{path.relative_to(root)}:{node.lineno} "
                         f"{node.func.id}(..., {node.args[1].value!r})")
    return found


def test_optional_capabilities_are_asked_with_isinstance_never_getattr(tmp_path):
    offenders = [hit for path in _package_modules() for hit in _getattr_capabilities(path)]
    assert not offenders, "use turtlescout.robot.capabilities:\n" + "\n".join(offenders)
    probe = tmp_path / "probe.py"  # and the guard sees one
    probe.write_text('def f(c):\n    return getattr(c, "explored_at_s", None)\n')
    assert _getattr_capabilities(probe, tmp_path) == ["probe.py:2 getattr(..., 'explored_at_s')"]
