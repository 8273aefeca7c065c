"""Hostile world files: alias bombs, huge numbers, duplicate keys and fuzzed files.

Every test here reproduces a finding: it failed (a 34.7 MB message, a MemoryError, a
20 GiB allocation, a silently dropped key, a ``ValueError`` or ``RecursionError``)
before the limits of :mod:`turtlescout.world.files` and :mod:`turtlescout.world.gazebo`.
A bad file must give one short ``InputError`` line starting with the file's name, and
the command line must print exactly that line and exit 2.
"""

from __future__ import annotations

import functools
import re
import tempfile
import warnings
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from turtlescout.cli import main
from turtlescout.errors import InputError
from turtlescout.world.files import (
    MAX_COORD,
    MAX_DEPTH,
    MAX_SIZE,
    load_world,
    save_world,
    world_to_dict,
)
from turtlescout.world.gazebo import load_gazebo_world
from turtlescout.world.generator import generate_arena
from turtlescout.world.model import Pose2D, World

MAX_MESSAGE = 300  # characters of any one-line error

GOOD = """\
format: turtlescout-world/1
name: small
start: {x: 0, y: 0, yaw_deg: 0}
obstacles:
  - {shape: box, x: 0, y: -2, size_x: 4, size_y: 0.15, yaw_deg: 0, height: 0.6}
  - {shape: cylinder, x: 1.5, y: 1.5, radius: 0.3, height: 0.6, name: bin}
"""


def billion_laughs(levels: int = 9) -> str:
    """Nine levels of nine aliases each: 9**9 strings once expanded."""
    lines = ['l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    for i in range(1, levels + 1):
        lines.append(f"l{i}: &l{i} [" + ", ".join([f"*l{i - 1}"] * 9) + "]")
    return "\n".join(lines) + "\n"


def load_error(path: Path | str) -> str:
    """The message ``load_world(path)`` fails with, checked to be one short line."""
    with pytest.raises(InputError) as info:
        load_world(path)
    message = str(info.value)
    assert len(message.splitlines()) == 1, message[:500]
    assert len(message) <= MAX_MESSAGE, message[:500]
    assert message.startswith(f"{path}: "), message
    assert info.value.exit_code == 2
    return message


def write(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, text: str | bytes,
          name: str = "arena.yaml") -> str:
    """Write ``name`` in a working directory of its own; return the name."""
    monkeypatch.chdir(tmp_path)
    path = tmp_path / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return name


def cli_error(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """Run the command line; it must exit 2 with one stderr line and no traceback."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert len(lines) == 1, err[:2000]
    assert "Traceback" not in err
    assert lines[0].startswith("turtlescout: error: ")
    return lines[0].removeprefix("turtlescout: error: ")


def cli_argvs(path: str, out: Path) -> list[list[str]]:
    return [
        ["run", "--world", path, "--time-limit", "5", "--quiet", "--out", str(out)],
        ["arena", "show", path, "--out", str(out / "arena.png")],
    ]


# --- 1. aliases and anchors (the billion laughs) ----------------------------------------

ALIAS_MESSAGE = "YAML anchors and aliases (&name, *name) are not allowed in world files"


ALIAS_CASES = [  # (text, where the refusal points)
    (billion_laughs() + GOOD.replace("format: turtlescout-world/1", "format: *l9"),
     "line 1, column 5"),
    (billion_laughs() + GOOD.replace("shape: box", "shape: *l9"), "line 1, column 5"),
    # the alias alone, with its anchor further down, is refused where it stands
    (GOOD.replace("shape: box", "shape: *l9") + billion_laughs(), "line 5, column 13"),
    (GOOD.replace("{x: 0, y: 0,", "{x: &zero 0, y: *zero,"), "line 3, column 12"),
    (GOOD.replace("start: {x: 0, y: 0, yaw_deg: 0}",
                  "base: &b {x: 0, y: 0}\nstart: {<<: *b, yaw_deg: 0}"), "line 3, column 7"),
]
ALIAS_IDS = ["bomb-in-format", "bomb-in-shape", "alias-first", "scalar-anchor", "merge-alias"]


class YamlWork:
    """Counts what the world loader does: the nodes it composes, the objects it builds."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch):
        from turtlescout.world import files

        self.composed = self.constructed = 0
        loader = files._WorldLoader
        compose, construct = loader.compose_node, loader.construct_document

        def counted_compose(this, parent, index):
            self.composed += 1
            return compose(this, parent, index)

        def counted_construct(this, node):
            self.constructed += 1
            return construct(this, node)

        monkeypatch.setattr(loader, "compose_node", counted_compose)
        monkeypatch.setattr(loader, "construct_document", counted_construct)


def nodes_up_to(text: str, line: int, column: int) -> int:
    """How many nodes of the YAML ``text`` start before ``line``:``column`` (1-based),
    its anchors and aliases followed as plain YAML would."""
    count = 0
    for event in yaml.parse(text, Loader=yaml.SafeLoader):
        mark = event.start_mark
        if (mark.line + 1, mark.column + 1) >= (line, column):
            break
        count += isinstance(event, yaml.NodeEvent)
    return count


@pytest.mark.parametrize(("text", "where"), ALIAS_CASES, ids=ALIAS_IDS)
def test_aliases_are_refused_before_anything_expands(tmp_path, monkeypatch, text, where):
    path = write(tmp_path, monkeypatch, text)
    work = YamlWork(monkeypatch)
    message = load_error(path)
    assert message == f"arena.yaml: {where}: {ALIAS_MESSAGE}"
    # Refused as it is met: nothing is built from the file, and no node after the
    # first anchor or alias is read (the bomb's 9**9 strings are never reached).
    assert work.constructed == 0
    line, column = (int(n) for n in re.findall(r"\d+", where))
    assert work.composed <= nodes_up_to(text, line, column) + 1


def test_alias_bomb_on_the_command_line(tmp_path, monkeypatch, capsys):
    bomb = billion_laughs() + GOOD.replace("shape: box", "shape: *l9")
    path = write(tmp_path, monkeypatch, bomb)
    for argv in cli_argvs(path, tmp_path / "out"):
        work = YamlWork(monkeypatch)
        assert cli_error(argv, capsys) == f"arena.yaml: line 1, column 5: {ALIAS_MESSAGE}"
        assert work.constructed == 0 and work.composed <= nodes_up_to(bomb, 1, 5) + 1
        assert not (tmp_path / "out").exists()  # refused before any contest or picture


W27, B27, K27 = "w" * 27, "b" * 27, "k" * 27  # what is left of each half of a long string


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("format: turtlescout-world/1", "format: " + "w" * 10_000,
         f"format: expected 'turtlescout-world/1', got '{W27}...{W27}w'"),
        ("shape: box", "shape: [" + ", ".join(["[a, b, c, d]"] * 2000) + "]",
         "obstacles[0].shape: unknown shape [['a', 'b', 'c', ...], ['a', 'b', 'c', ...], "
         "['a', 'b', '... (expected box or cylinder)"),
        # the named cylinder moved under the robot: the overlap names it
        ("x: 1.5, y: 1.5, radius: 0.3, height: 0.6, name: bin",
         "x: 0, y: 0, radius: 0.3, height: 0.6, name: '" + "b" * 10_000 + "'",
         f"start: robot at (0, 0) overlaps obstacles[1] '{B27}...{B27}b'"),
        ("obstacles:", "? '" + "k" * 10_000 + "'\n: 1\nobstacles:",  # an explicit long key
         f"'{K27}...{K27}k': unknown key"),
        ("yaw_deg: 0}", 'yaw_deg: 0, "two\\nlines": 1}', "start.'two\\nlines': unknown key"),
    ],
    ids=["long-format", "huge-shape", "long-name", "long-key", "newline-key"],
)
def test_quoted_values_are_cut_short(tmp_path, monkeypatch, old, new, message):
    assert old in GOOD
    got = load_error(write(tmp_path, monkeypatch, GOOD.replace(old, new, 1)))
    assert got == f"arena.yaml: {message}"


# --- 2. huge finite numbers --------------------------------------------------------------

BETWEEN = f"must be between {-MAX_COORD:g} and {MAX_COORD:g} m"
AT_MOST = f"must be at most {MAX_SIZE:g} m"


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("x: 0, y: -2", "x: 1.0e+300, y: -2", f"obstacles[0].x: {BETWEEN}, got 1e+300"),
        ("x: 0, y: -2", "x: 0, y: -1.0e+300", f"obstacles[0].y: {BETWEEN}, got -1e+300"),
        ("x: 1.5, y: 1.5", "x: 50.5, y: 1.5", f"obstacles[1].x: {BETWEEN}, got 50.5"),
        ("size_x: 4", "size_x: 1.0e+6", f"obstacles[0].size_x: {AT_MOST}, got 1e+06"),
        ("size_y: 0.15", "size_y: 100000", f"obstacles[0].size_y: {AT_MOST}, got 100000"),
        ("radius: 0.3", "radius: 1.0e+300", f"obstacles[1].radius: {AT_MOST}, got 1e+300"),
        ("0, height: 0.6}", "0, height: 50.01}", f"obstacles[0].height: {AT_MOST}, got 50.01"),
        ("{x: 0, y: 0,", "{x: 1.0e+300, y: 0,", f"start.x: {BETWEEN}, got 1e+300"),
        ("{x: 0, y: 0,", "{x: 0, y: -1000,", f"start.y: {BETWEEN}, got -1000"),
        ("{x: 0, y: 0,", "{x: " + "9" * 400 + ", y: 0,", "start.x: must be finite"),
        # YAML 1.1 (PyYAML) reads 1e6 as a string: say so rather than just "not a number"
        ("size_x: 4", "size_x: 1e6", "obstacles[0].size_x: must be a number, got the string "
         "'1e6' (YAML 1.1 wants a dot and a signed exponent: 1.0e+6)"),
    ],
)
def test_huge_numbers_are_refused(tmp_path, monkeypatch, old, new, message):
    assert old in GOOD
    text = GOOD.replace(old, new, 1)
    assert load_error(write(tmp_path, monkeypatch, text)) == f"arena.yaml: {message}"


def test_the_limits_themselves_are_allowed(tmp_path, monkeypatch):
    text = (GOOD.replace("x: 1.5, y: 1.5, radius: 0.3, height: 0.6",
                         f"x: {-MAX_COORD}, y: {MAX_COORD}, radius: 0.3, height: {MAX_SIZE}")
            .replace("size_x: 4,", f"size_x: {MAX_SIZE},"))
    world = load_world(write(tmp_path, monkeypatch, text))
    assert world.obstacles[1].x == -MAX_COORD and world.obstacles[1].height == MAX_SIZE
    assert world.obstacles[0].size_x == MAX_SIZE


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("x: 0, y: -2", "x: 1.0e+300, y: -2", f"obstacles[0].x: {BETWEEN}, got 1e+300"),
        ("size_x: 4", "size_x: 1.0e+6", f"obstacles[0].size_x: {AT_MOST}, got 1e+06"),
        ("{x: 0, y: 0,", "{x: 1000, y: 0,", f"start.x: {BETWEEN}, got 1000"),
    ],
)
def test_huge_numbers_on_the_command_line(tmp_path, monkeypatch, capsys, old, new, message):
    path = write(tmp_path, monkeypatch, GOOD.replace(old, new, 1))
    for argv in cli_argvs(path, tmp_path / "out"):
        assert cli_error(argv, capsys) == f"arena.yaml: {message}"


# --- 2b. the same limits for Gazebo worlds ---------------------------------------------------


def sdf(*models: str) -> str:
    return ('<?xml version="1.0" ?>\n<sdf version="1.6">\n  <world name="default">\n'
            + "\n".join(models) + "\n  </world>\n</sdf>\n")


def sdf_model(name: str, geometry: str, pose: str = "0 0 0.3 0 0 0") -> str:
    return (f"    <model name='{name}'>\n"
            f"      <static>1</static>\n"
            f"      <pose>{pose}</pose>\n"
            f"      <link name='link'>\n"
            f"        <collision name='collision'>\n"
            f"          <geometry>\n"
            f"            {geometry}\n"
            f"          </geometry>\n"
            f"        </collision>\n"
            f"      </link>\n"
            f"    </model>")


BIN = sdf_model("bin", "<cylinder><radius>0.3</radius><length>0.6</length></cylinder>",
                "2 2 0.3 0 0 0")
ROBOT_AT_1000 = "    <model name='mobile_base'>\n      <pose>1000 0 0 0 0 0</pose>\n    </model>"
STATE_SCALE = ("    <state world_name='default'><model name='crate'><scale>1e300 1e300 1</scale>"
               "</model></state>")


@pytest.mark.parametrize(
    ("models", "message"),
    [
        ((sdf_model("wall", "<box><size>1e6 0.2 0.6</size></box>"),),
         f"line 10: <box>: model 'wall': size_x: {AT_MOST}, got 1e+06"),
        ((BIN, sdf_model("wall", "<box><size>1 0.2 0.6</size></box>", "1e300 0 0.3 0 0 0")),
         f"line 21: <box>: model 'wall': x: {BETWEEN}, got 1e+300"),
        ((sdf_model("ball", "<sphere><radius>1e300</radius></sphere>"),),
         f"line 10: <sphere>: model 'ball': radius: {AT_MOST}, got 1e+300"),
        ((sdf_model("pole", "<cylinder><radius>0.1</radius><length>1000</length></cylinder>",
                    "1 1 0 0 0 0"),),
         f"line 10: <cylinder>: model 'pole': height: {AT_MOST}, got 500"),
        # scaled by <state> past what a float holds: inf, said in one line, no numpy warning
        ((BIN, sdf_model("crate", "<box><size>1e300 1e300 0.6</size></box>"), STATE_SCALE),
         f"line 21: <box>: model 'crate': size_x: {AT_MOST}, got inf"),
        ((BIN, ROBOT_AT_1000),
         f"line 15: <model>: robot 'mobile_base': start.x: {BETWEEN}, got 1000"),
    ],
    ids=["box-size", "pose-x", "sphere-radius", "height", "state-scale-overflow", "robot"],
)
def test_gazebo_worlds_keep_the_same_limits(tmp_path, monkeypatch, models, message):
    path = write(tmp_path, monkeypatch, sdf(*models), "w.world")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's overflow warnings would be more lines
        assert load_error(path) == f"w.world: {message}"


def test_gazebo_given_start_keeps_the_limits(tmp_path, monkeypatch):
    path = write(tmp_path, monkeypatch, sdf(BIN), "w.world")
    with pytest.raises(InputError) as info:
        load_gazebo_world(path, start=Pose2D(0.0, 1000.0, 0.0), warn=lambda _: None)
    assert str(info.value) == f"w.world: start.y (given): {BETWEEN}, got 1000"


def test_gazebo_limits_on_the_command_line(tmp_path, monkeypatch, capsys):
    path = write(tmp_path, monkeypatch,
                 sdf(sdf_model("wall", "<box><size>1e6 0.2 0.6</size></box>")), "w.world")
    for argv in cli_argvs(path, tmp_path / "out"):
        assert cli_error(argv, capsys) == f"w.world: line 10: <box>: model 'wall': size_x: " \
                                          f"{AT_MOST}, got 1e+06"


# --- 3. duplicate keys ------------------------------------------------------------------


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("{x: 0, y: 0, yaw_deg: 0}", "{x: 0, y: 0, x: 5}",
         "line 3, column 21: duplicate key 'x' (first on line 3)"),
        ("obstacles:", "obstacles:\n  - {shape: cylinder, x: 3, y: 3, radius: 0.2, height: 0.6}\n"
                       "obstacles:",
         "line 6, column 1: duplicate key 'obstacles' (first on line 4)"),
        ("name: small", "name: small\nname: other", "line 3, column 1: duplicate key 'name' "
                                                    "(first on line 2)"),
        ("radius: 0.3,", "radius: 0.3, radius: 0.4,",
         "line 6, column 52: duplicate key 'radius' (first on line 6)"),
        # 1 and 1.0 are the same key once read
        ("yaw_deg: 0}", "yaw_deg: 0, 1: a, 1.0: b}",
         "line 3, column 39: duplicate key 1.0 (first on line 3)"),
    ],
    ids=["start-x", "two-obstacle-lists", "top-level", "obstacle-field", "equal-values"],
)
def test_duplicate_keys_are_refused(tmp_path, monkeypatch, capsys, old, new, message):
    assert old in GOOD
    path = write(tmp_path, monkeypatch, GOOD.replace(old, new, 1))
    assert load_error(path) == f"arena.yaml: {message}"
    assert cli_error(cli_argvs(path, tmp_path / "out")[1], capsys) == f"arena.yaml: {message}"


# --- what the fuzzing below found in PyYAML: errors that were not YAMLErrors -------------


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("2001-13-45", "line 6, column 47: invalid YAML: cannot read '2001-13-45' as timestamp"),
        ("!!bool maybe", "line 6, column 47: invalid YAML: cannot read 'maybe' as bool"),
        ("!!int x", "line 6, column 47: invalid YAML: cannot read 'x' as int"),
        ("!!timestamp x", "line 6, column 47: invalid YAML: cannot read 'x' as timestamp"),
        ("9" * 5000, "line 6, column 47: invalid YAML: cannot read "
                     "'999999999999999999999999999...9999999999999999999999999999' as int"),
        # levels count the scalars: radius is on level 4, so the 13th "[" is refused, and
        # in the mappings the key of the 12th
        ("[" * 5000 + "]" * 5000, f"line 6, column {47 + MAX_DEPTH - 3}: nested more than "
                                  f"{MAX_DEPTH} levels deep"),
        ("{a: " * 5000 + "}" * 5000, f"line 6, column {47 + 4 * (MAX_DEPTH - 4) + 1}: nested more "
                                     f"than {MAX_DEPTH} levels deep"),
        ("!<" + "t" * 5000 + "> 1", None),
    ],
    ids=["bad-date", "bool-tag", "int-tag", "timestamp-tag", "5000-digits", "deep-list",
         "deep-map", "long-tag"],
)
def test_unreadable_scalars_and_deep_nesting(tmp_path, monkeypatch, value, message):
    text = GOOD.replace("radius: 0.3", f"radius: {value}")
    got = load_error(write(tmp_path, monkeypatch, text))
    if message is not None:
        assert got == f"arena.yaml: {message}"


# --- 4. fuzzing: mutated world files ----------------------------------------------------


@functools.cache
def base_texts() -> tuple[str, ...]:
    """Valid world files: GOOD, saved generated arenas and a block-style dump."""
    texts = [GOOD]
    with tempfile.TemporaryDirectory() as tmp:
        for seed, family in ((0, "classic"), (3, "corridors")):
            world = generate_arena(seed, family)
            path = Path(tmp) / f"arena-{seed}.yaml"
            save_world(world, path)
            texts.append(path.read_text(encoding="utf-8"))
        texts.append(yaml.safe_dump(world_to_dict(generate_arena(5)), sort_keys=False))
    return tuple(texts)


SPECIAL_SCALARS = [
    "~", "null", "true", "no", "''", '""', "0", "-0", "0x1F", "0o17", "1_000", "0b101",
    "1.0e+300", "-1.0e+300", "1.0e+6", "1e300", "1e6", "50", "50.000001", "-50.000001",
    "1.0e-320", ".nan", ".NaN", ".inf", "-.inf", "nan", "inf", "9" * 400, "9" * 5000,
    "2001-12-14", "2001-13-45", "2001-12-14t21:59:43.10-05:00", "12:30:45",
    "!!int x", "!!float x", "!!bool maybe", "!!timestamp x", "!!binary ###", "!!str 1",
    "!!python/object/apply:os.system [ls]", "!!set {a}", "!!omap [1]", "!<tag:x> 1",
    "[]", "{}", "[[[[1]]]]", "[1, [2, [3, [4]]]]", "{a: {b: {c: 1}}}", "[" * 60 + "]" * 60,
    "&a 1", "*a", "&a [*a]", "<<: {x: 1}", "? [a, b]", "|\n  x", ">", "'unterminated",
    '"\\xZZ"', "\t", "- a", "box", "cylinder", "triangle", "x" * 5000, "\u2028", "\x85",
]


def yaml_scalar(value: object) -> str:
    return yaml.safe_dump(value, default_flow_style=True, width=10**9).split("\n")[0]


SCALARS = st.one_of(
    st.sampled_from(SPECIAL_SCALARS),
    st.floats().map(yaml_scalar),
    st.integers(min_value=-(10**400), max_value=10**400).map(str),
    st.text(max_size=30),
    st.text(max_size=30).map(yaml_scalar),
    st.recursive(st.integers(-100, 100) | st.floats(-100, 100) | st.text(max_size=5),
                 lambda inner: st.lists(inner, max_size=4), max_leaves=12).map(yaml_scalar),
)

VALUE = re.compile(r"(?<=: )[^,{}\[\]\n]+")
PAIR = re.compile(r"\w+: [^,{}\[\]\n]+")


@st.composite
def mutated_file(draw: st.DrawFn) -> bytes:
    """A valid world file after one to four random edits (as bytes: some are not text)."""
    text = draw(st.sampled_from(base_texts()))
    raw: bytes | None = None
    for _ in range(draw(st.integers(1, 4))):
        edit = draw(st.sampled_from([
            "value", "value", "value", "delete-pair", "duplicate-pair", "delete-line",
            "duplicate-line", "truncate", "insert-text", "insert-bytes", "alias", "nest",
        ]))
        lines = text.splitlines(keepends=True)
        values = list(VALUE.finditer(text))
        pairs = list(PAIR.finditer(text))
        if edit == "value" and values:
            m = draw(st.sampled_from(values))
            text = text[: m.start()] + draw(SCALARS) + text[m.end():]
        elif edit == "delete-pair" and pairs:
            m = draw(st.sampled_from(pairs))
            text = text[: m.start()] + text[m.end():]
        elif edit == "duplicate-pair" and pairs:
            m = draw(st.sampled_from(pairs))
            other = draw(SCALARS) if draw(st.booleans()) else m.group().split(": ", 1)[1]
            key = m.group().split(": ", 1)[0]
            text = text[: m.end()] + f", {key}: {other}" + text[m.end():]
        elif edit == "delete-line" and lines:
            i = draw(st.integers(0, len(lines) - 1))
            text = "".join(lines[:i] + lines[i + 1:])
        elif edit == "duplicate-line" and lines:
            i = draw(st.integers(0, len(lines) - 1))
            text = "".join(lines[: i + 1] + lines[i:])
        elif edit == "truncate":
            text = text[: draw(st.integers(0, len(text)))]
        elif edit == "insert-text":
            at = draw(st.integers(0, len(text)))
            text = text[:at] + draw(st.text(max_size=20)) + text[at:]
        elif edit == "alias":
            if values and draw(st.booleans()):
                m = draw(st.sampled_from(values))
                text = text[: m.start()] + draw(st.sampled_from(["*a", "&a 1", "*l9"])) + (
                    text[m.end():])
            else:
                text = billion_laughs(draw(st.integers(1, 9))) + text
        elif edit == "nest" and values:
            m = draw(st.sampled_from(values))
            depth = draw(st.integers(1, 3 * MAX_DEPTH))
            text = text[: m.start()] + "[" * depth + m.group() + "]" * depth + text[m.end():]
        elif edit == "insert-bytes":
            data = text.encode("utf-8")
            at = draw(st.integers(0, len(data)))
            raw = data[:at] + draw(st.binary(min_size=1, max_size=8)) + data[at:]
            text = raw.decode("utf-8", errors="replace")
    return raw if raw is not None and raw.decode("utf-8", "replace") == text else (
        text.encode("utf-8"))


def check_load(path: Path) -> World | None:
    """``load_world(path)``: a World within the limits, or one short line naming the file."""
    try:
        world = load_world(path)
    except InputError as exc:
        message = str(exc)
        assert len(message.splitlines()) == 1 and "\n" not in message, message[:500]
        assert len(message) <= MAX_MESSAGE, message[:500]
        assert message.startswith(f"{path}: "), message[:500]
        return None
    assert isinstance(world, World)
    assert abs(world.start.x) <= MAX_COORD and abs(world.start.y) <= MAX_COORD
    for ob in world.obstacles:
        assert abs(ob.x) <= MAX_COORD and abs(ob.y) <= MAX_COORD
        sizes = (ob.radius,) if ob.shape == "cylinder" else (ob.size_x, ob.size_y)
        assert all(0.0 < v <= MAX_SIZE for v in (*sizes, ob.height)), ob
    return world


FUZZ = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


@FUZZ
@given(data=mutated_file())
def test_fuzzed_world_files_load_or_fail_in_one_line(tmp_path, data):
    path = tmp_path / "fuzzed.yaml"
    path.write_bytes(data)
    check_load(path)


def test_saved_arenas_load_back(tmp_path):
    for seed in range(3):
        path = tmp_path / f"saved-{seed}.yaml"
        save_world(generate_arena(seed), path)
        assert check_load(path) is not None


def test_a_harmless_edit_still_runs(tmp_path, monkeypatch, capsys):
    # a big yaw is fine (only lengths are limited); the run ends normally
    text = GOOD.replace("yaw_deg: 0}", "yaw_deg: 1.0e+5}").replace("x: 1.5,", "x: 1.75,")
    path = write(tmp_path, monkeypatch, text)
    argv = ["run", "--world", path, "--time-limit", "2", "--quiet", "--out", str(tmp_path / "o")]
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert "error" not in err and "Traceback" not in err


@settings(max_examples=8, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=mutated_file())
def test_fuzzed_world_files_on_the_command_line(tmp_path, capsys, data):
    path = tmp_path / "fuzzed.yaml"
    path.write_bytes(data)
    loadable = check_load(path) is not None
    out = tmp_path / "out"
    argv = ["run", "--world", str(path), "--time-limit", "2", "--quiet", "--out", str(out)]
    code = main(argv)
    err = capsys.readouterr().err
    assert "Traceback" not in err
    if loadable:
        assert code == 0, err
    else:
        assert code == 2
        lines = err.splitlines()
        assert len(lines) == 1, err[:2000]
        assert lines[0].startswith(f"turtlescout: error: {path}: ")
