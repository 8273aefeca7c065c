"""The slow list of tests/conftest.py names tests that exist, so that a renamed test does
not quietly slip into the fast subset (``python3 -m pytest -m "not slow"``)."""

import ast
from pathlib import Path

TESTS = Path(__file__).parent


def _test_functions(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    return {node.name for node in ast.walk(tree)
            if isinstance(node, ast.FunctionDef) and node.name.startswith("test_")}


def _conftest(pytestconfig):
    return next(p for p in pytestconfig.pluginmanager.get_plugins()
                if getattr(p, "__file__", None) == str(TESTS / "conftest.py"))


def test_every_slow_test_exists(pytestconfig):
    slow_tests = _conftest(pytestconfig).SLOW_TESTS
    missing = {f"{file}::{name}" for file, names in slow_tests.items()
               for name in set(names) - _test_functions(TESTS / file)}
    assert not missing


def test_every_slow_file_exists(pytestconfig):
    assert all((TESTS / name).exists() for name in _conftest(pytestconfig).SLOW_FILES)


def test_slow_is_a_registered_marker(pytestconfig):
    assert any(m.startswith("slow:") for m in pytestconfig.getini("markers"))
