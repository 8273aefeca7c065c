"""docs/controller-reference.md is enough to write a controller: it documents every field
of every message, and the controller written from it plays a contest."""

import dataclasses
import inspect
import json
import re
import typing
from pathlib import Path

import pytest

from turtlescout import msgs
from turtlescout.cli import main
from turtlescout.geometry import Pose2D
from turtlescout.robot import capabilities
from turtlescout.robot.controllers.base import ControllerInfo

REFERENCE = Path(__file__).parents[1] / "docs" / "controller-reference.md"
MESSAGES = (msgs.Observation, msgs.LaserScan, msgs.BumperStates, msgs.BumperEvent,
            msgs.Odometry, msgs.OccupancyGrid, Pose2D, msgs.Twist)


def _section(title: str) -> str:
    """The text of the reference's section whose heading holds ``title``, up to the next."""
    text = REFERENCE.read_text()
    start = re.search(rf"\n## [^\n]*{re.escape(title)}", text).start()
    end = text.find("\n## ", start + 1)
    return text[start:] if end < 0 else text[start:end]


def _documented(text: str) -> set[str]:
    """Every name written in backticks, and each part of a dotted or called one."""
    names = set()
    for code in re.findall(r"`([^`]+)`", text):
        names.update(re.findall(r"[A-Za-z_]\w*", code))
    return names


def _public_members(cls) -> set[str]:
    """Fields, properties, methods and constants a user of ``cls`` may read."""
    members = {f.name for f in dataclasses.fields(cls)}
    for name, value in vars(cls).items():
        if name.startswith("_") or name in members:
            continue
        if (isinstance(value, property | staticmethod | classmethod | int | float)
                or inspect.isfunction(value)):
            members.add(name)
    return members


@pytest.mark.parametrize("cls", MESSAGES, ids=lambda c: c.__name__)
def test_every_member_of_every_message_is_documented(cls):
    section = _section(f"`{cls.__name__}`")
    missing = _public_members(cls) - _documented(section)
    assert not missing, f"{cls.__name__}: {sorted(missing)} not in its section of {REFERENCE.name}"


def test_the_map_metadata_view_is_documented():
    section = _documented(_section("`OccupancyGrid`"))
    for cls in (msgs.MapMetaData, msgs.Pose, msgs.Point, msgs.Quaternion):
        assert {f.name for f in dataclasses.fields(cls)} <= section, cls.__name__


def test_controller_info_and_the_capabilities_are_documented():
    section = _documented(_section("`ControllerInfo` and the optional capabilities"))
    info = ControllerInfo.for_contest()
    parts = (ControllerInfo, type(info.rules), type(info.robot), type(info.robot.base),
             type(info.robot.scan), type(info.robot.bumpers))
    missing = {f"{cls.__name__}.{name}" for cls in parts
               for name in _public_members(cls) - section if name != "check"}
    assert not missing
    protocols = {name for name, value in vars(capabilities).items()
                 if isinstance(value, type) and issubclass(value, typing.Protocol)
                 and value is not typing.Protocol}
    assert protocols and protocols <= section


def test_every_ros_name_that_differs_is_in_the_table():
    table = _section("From ROS: the names that differ")
    for cls in vars(msgs).values():
        for name in getattr(cls, "_ros_names", {}) if isinstance(cls, type) else ():
            if cls is msgs.Observation or name in ("width", "height"):
                continue  # not ROS's names: hints for a guess
            assert f".{name}" in table, f"{cls.__name__}.{name}"


def _example() -> str:
    text = REFERENCE.read_text()
    return re.search(r"```python\n(# my_explorer\.py\n.*?)```", text, re.S).group(1)


def test_the_example_reads_every_message():
    code = _example()
    for read in ("obs.scan.ranges", "obs.bumpers.events", "event.bumper", "event.state",
                 "obs.odom.linear_x", "obs.map", "grid.cell_of", "grid.data",
                 "OccupancyGrid.OCCUPIED", "obs.best_pose()", "info.control_period_s"):
        assert read in code, read


def test_a_controller_written_from_the_reference_plays(tmp_path, monkeypatch):
    """The reference's example, as a user's module:Class: in its own process, sent every
    message (the map by pickle) as a student's controller would be."""
    (tmp_path / "my_explorer.py").write_text(_example())
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "run"
    assert main(["run", "--controller", "my_explorer:Explorer", "--time-limit", "30",
                 "--arena-seed", "4", "--out", str(out), "--quiet"]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "completed", metrics.get("error")
    assert metrics["controller"] == "my_explorer:Explorer"
    assert metrics["path_length_m"] > 1.0
    assert metrics["coverage"] > 0.1
