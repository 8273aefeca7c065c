"""The README's and docs/'s examples work as printed: the two commands, the controller,
the Python API and the Gymnasium environment; every ```python block runs, every
``turtlescout ...`` line of a ```bash block parses, and every local link leads somewhere.

A block that cannot run here says so on the line above it, with its reason:
``<!-- test: skip (needs ROS 1) -->``. A ```python block whose first line is
``# NAME.py`` is a file: it is written to ``NAME.py`` beside the page's other blocks,
so that they can import it.
"""

import json
import re
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from turtlescout.cli import build_parser, main

ROOT = Path(__file__).parents[1]
README = ROOT / "README.md"
PAGES = (README, *sorted((ROOT / "docs").glob("*.md")))

FENCE = re.compile(r"^```([\w-]*)\n(.*?)^```[ \t]*$", re.S | re.M)
SKIP = re.compile(r"<!--\s*test:\s*skip\s*(?:\((?P<why>[^)]*)\))?\s*-->")
FILE = re.compile(r"# ([A-Za-z_]\w*)\.py\n")
SHELL_OPERATORS = {"&&", "||", ";", "|", "&"}


@dataclass(frozen=True)
class Block:
    """One fenced code block of a page."""

    page: Path
    line: int  # of the opening fence, from 1
    lang: str
    code: str
    skip: str | None  # the reason given by a skip marker just above it

    @property
    def name(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"

    @property
    def module(self) -> str | None:
        """``NAME`` for a block that is the file ``NAME.py``."""
        m = FILE.match(self.code)
        return m.group(1) if m else None


def blocks(page: Path, lang: str | None = None) -> list[Block]:
    """The fenced blocks of ``page`` (only those in ``lang``, if given)."""
    text = page.read_text()
    found = []
    for m in FENCE.finditer(text):
        above = text[:m.start()].rstrip("\n").rsplit("\n", 1)[-1]
        marker = SKIP.search(above)
        skip = (marker.group("why") or "").strip() if marker else None
        block = Block(page, text.count("\n", 0, m.start()) + 1, m.group(1), m.group(2), skip)
        if lang is None or block.lang == lang:
            found.append(block)
    return found


def _readme_block(heading: str) -> Block:
    """The first ```python block under the README section ``heading``."""
    text = README.read_text()
    start = text.index(f"\n## {heading}")
    return next(b for b in blocks(README, "python")
                if text.count("\n", 0, start) < b.line - 1)


def _controller_block() -> Block:
    return next(b for b in blocks(README, "python") if b.module == "my_bot")


# -- the README's own examples, with what they must show -------------------------------------


def test_readme_opens_with_the_two_commands():
    first_block = blocks(README, "bash")[0].code.strip().splitlines()
    assert first_block == [
        "python3 -m pip install -e . && turtlescout run",
        "python3 -m pip install -e '.[test]' && python3 -m pytest",
    ]


def test_readme_controller_example_runs(tmp_path, monkeypatch):
    code = _controller_block().code
    assert len(code.strip().splitlines()) <= 20
    (tmp_path / "my_bot.py").write_text(code)
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "run"
    assert main(["run", "--controller", "my_bot:Bouncer", "--time-limit", "30",
                 "--arena-seed", "4", "--out", str(out), "--quiet"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "completed"
    assert metrics["path_length_m"] > 1.0


def test_readme_python_api_example_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    block = _readme_block("From Python")
    exec(compile(block.code, block.name, "exec"), {"__name__": "readme"})
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("completed ")
    assert [line.split()[:2] for line in lines[1:]] == [["0", "completed"], ["1", "completed"]]
    for seed in (0, 1):
        metrics = json.loads((tmp_path / f"runs/sweep/{seed}/metrics.json").read_text())
        assert metrics["status"] == "completed" and metrics["controller"] == "frontier"
        assert (tmp_path / f"runs/sweep/{seed}/report.html").is_file()


def test_readme_gymnasium_example_runs():
    namespace = {"__name__": "readme"}
    block = _readme_block("Reinforcement learning")
    exec(compile(block.code, block.name, "exec"), namespace)
    assert namespace["truncated"] is True and namespace["obs"]["scan"].shape == (640,)
    assert namespace["total"] > 0.0
    assert namespace["info"]["metrics"]["sim_time_s"] == 30.0


# -- every other block ------------------------------------------------------------------------

CHECKED_ABOVE = {_controller_block().name, _readme_block("From Python").name,
                 _readme_block("Reinforcement learning").name}
PYTHON_BLOCKS = [b for page in PAGES for b in blocks(page, "python")
                 if b.name not in CHECKED_ABOVE]
BASH_BLOCKS = [b for page in PAGES for b in blocks(page, "bash")]


@pytest.fixture
def page_files(tmp_path, monkeypatch):
    """``write(block)``: the files of ``block``'s page in ``tmp_path``, importable, with
    ``tmp_path`` the working folder; they are forgotten again afterwards."""
    names: list[str] = []

    def write(block: Block) -> None:
        for other in blocks(block.page, "python"):
            if other.module is not None:
                (tmp_path / f"{other.module}.py").write_text(other.code)
                names.append(other.module)
                sys.modules.pop(other.module, None)

    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    yield write
    for name in names:
        sys.modules.pop(name, None)


@pytest.mark.parametrize("block", PYTHON_BLOCKS, ids=lambda b: b.name)
def test_python_block_runs(block, page_files):
    if block.skip is not None:
        pytest.skip(block.skip)
    page_files(block)
    exec(compile(block.code, block.name, "exec"), {"__name__": block.module or "docs"})


def turtlescout_commands(code: str) -> list[list[str]]:
    """The arguments of every ``turtlescout ...`` command in a shell block."""
    commands = []
    for line in code.replace("\\\n", " ").splitlines():
        words: list[str] = []
        for word in [*shlex.split(line, comments=True), ";"]:
            if word not in SHELL_OPERATORS:
                words.append(word)
                continue
            if words and words[0] == "turtlescout":
                commands.append(words[1:])
            words = []
    return commands


@pytest.mark.parametrize("block", BASH_BLOCKS, ids=lambda b: b.name)
def test_turtlescout_commands_parse(block, capsys):
    """The real parser reads every command of the block (nothing is run): a renamed or
    removed flag or subcommand fails here."""
    if block.skip is not None:
        pytest.skip(block.skip)
    for args in turtlescout_commands(block.code):
        try:
            build_parser().parse_args(args)
        except SystemExit as exc:
            message = capsys.readouterr().err.strip()
            pytest.fail(f"{block.name}: turtlescout {shlex.join(args)}: exit {exc.code}: "
                        f"{message}")


def test_the_shell_blocks_hold_the_commands():
    """The command finder finds what the pages show (so the test above checks them)."""
    found = [args for b in BASH_BLOCKS for args in turtlescout_commands(b.code)]
    assert ["run"] in found
    assert ["ros", "sim", "--world", "src/mie443_contest1/worlds/world_1.world", "--",
            "rosrun", "mie443_contest1", "contest1"] in found
    assert len(found) >= 25
    assert turtlescout_commands("mkdir -p a && turtlescout ros kobuki-msgs a  # b\n"
                                "roscore & turtlescout run --live | tail -1") == [
        ["ros", "kobuki-msgs", "a"], ["run", "--live"]]


def test_skipped_blocks_are_few_and_say_why():
    skipped = [b for page in PAGES for b in blocks(page) if b.skip is not None]
    assert all(b.skip for b in skipped), [b.name for b in skipped if not b.skip]
    assert len(skipped) <= 3, [b.name for b in skipped]


# -- links ------------------------------------------------------------------------------------

LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def _slug(heading: str) -> str:
    """The anchor GitHub gives a heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = FENCE.sub("", page.read_text())
    anchors: set[str] = set()
    for heading in re.findall(r"^#+ (.+)$", text, re.M):
        slug, n = _slug(heading), 1
        while slug in anchors:
            slug, n = f"{_slug(heading)}-{n}", n + 1
        anchors.add(slug)
    return anchors


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_local_links_lead_somewhere(page):
    broken = []
    for target in LINK.findall(FENCE.sub("", page.read_text())):
        if re.match(r"[a-z]+:", target):  # https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        where = (page.parent / path).resolve() if path else page
        if not where.exists() or (anchor and where.suffix == ".md"
                                  and anchor not in _anchors(where)):
            broken.append(target)
    assert not broken


def test_every_page_is_linked_from_the_readme_or_a_linked_page():
    linked, todo = {README}, [README]
    while todo:
        page = todo.pop()
        for target in LINK.findall(FENCE.sub("", page.read_text())):
            where = (page.parent / target.partition("#")[0]).resolve()
            if where.suffix == ".md" and where.exists() and where not in linked:
                linked.add(where)
                todo.append(where)
    assert {p.resolve() for p in PAGES} - linked == set()
