"""Command-line traps (issue 24): ``--version`` and the LICENSE, a negative ``--start``
and ``--start`` for every world, ``replay RUN_DIR`` of a ``--record run.mcap`` run,
a file name given as a controller, and an unenclosed world said on the terminal."""

import json
import math
import os
import tomllib
from importlib import metadata
from pathlib import Path

import pytest

from turtlescout import cli
from turtlescout.cli import build_parser, main
from turtlescout.commands.run import run_world
from turtlescout.errors import InputError
from turtlescout.robot.specs import import_class
from turtlescout.world.files import save_world
from turtlescout.world.generator import generate_arena
from turtlescout.world.model import Pose2D, World

ROOT = Path(__file__).parent.parent
QUICK = ["--time-limit", "2", "--quiet", "--mapper", "odometry"]


def pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("turtlescout: error: "), err
    return lines[0].removeprefix("turtlescout: error: ")


# --- --version and LICENSE ------------------------------------------------------------


def test_version_prints_the_distribution_version(capsys):
    try:
        expected = metadata.version("turtlescout")
    except metadata.PackageNotFoundError:  # a source tree: see the next test
        expected = pyproject()["version"]
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out == f"turtlescout {expected}\n"


def test_version_from_a_source_tree_that_was_never_installed(capsys, monkeypatch):
    def not_installed(name):
        raise metadata.PackageNotFoundError(name)

    monkeypatch.setattr(metadata, "version", not_installed)
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out == f"turtlescout {pyproject()['version']}\n"


def test_version_ignores_another_projects_pyproject(tmp_path):
    other = tmp_path / "pyproject.toml"
    other.write_text('[project]\nname = "other"\nversion = "9.9.9"\n')
    assert cli._source_tree_version(other) is None
    assert cli._source_tree_version(tmp_path / "missing.toml") is None


def test_license_is_the_mit_license_pyproject_names():
    assert pyproject()["license"] == {"text": "MIT"}
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License\n\nCopyright (c) 2026 the turtlescout developers\n")
    assert "Permission is hereby granted, free of charge" in text
    assert 'THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND' in text


# --- --start: negative numbers, every kind of world --------------------------------------


@pytest.mark.parametrize("argv", [["--start", "-1.5,-2,90"], ["--start=-1.5,-2,90"],
                                  ["--start", "-.5,2,-45"]])
def test_a_negative_start_parses_as_written(argv):
    args = build_parser().parse_args(["run", *argv])
    x, y, yaw = (-0.5, 2.0, -45.0) if "-.5,2,-45" in argv[-1] else (-1.5, -2.0, 90.0)
    assert (args.start.x, args.start.y) == (x, y)
    assert args.start.yaw == pytest.approx(math.radians(yaw))


def test_a_negative_start_in_arena_show_and_ros_sim_too():
    parser = build_parser()
    assert parser.parse_args(["arena", "show", "a.yaml", "--out", "a.png", "--start",
                              "-1.5,-2,90"]).start.x == -1.5
    assert parser.parse_args(["ros", "sim", "--start", "-1.5,-2,90"]).start.y == -2.0


@pytest.fixture
def big_room(tmp_path, rooms):
    """An 8 x 8 m room (walls at +-4 m) starting at the origin, as a YAML world file."""
    path = tmp_path / "room.yaml"
    save_world(World(obstacles=tuple(rooms.walls(8, 8)), start=Pose2D(0, 0, 0), name="room"),
               path)
    return path


def first_true_pose(out: Path) -> list[float]:
    header, first = (out / "trajectory.csv").read_text().splitlines()[:2]
    row = dict(zip(header.split(","), map(float, first.split(",")), strict=True))
    return [row["true_x"], row["true_y"], row["true_yaw"]]


def test_start_works_for_a_yaml_world(big_room, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--world", str(big_room), "--start", "-1.5,-2,90", *QUICK,
                 "--out", str(out)]) == 0
    assert first_true_pose(out) == pytest.approx([-1.5, -2.0, math.pi / 2], abs=1e-3)
    assert capsys.readouterr().err == ""


def test_start_works_for_a_generated_arena():
    own = generate_arena(0).start
    args = build_parser().parse_args(
        ["run", "--arena-seed", "0", f"--start={own.x},{own.y},45"])
    world = run_world(args)
    assert (world.start.x, world.start.y) == (own.x, own.y)
    assert world.start.yaw == pytest.approx(math.radians(45))
    assert world.obstacles == generate_arena(0).obstacles


def test_a_yaml_start_is_checked_as_the_files_own_is(big_room, tmp_path, capsys):
    argv = ["run", "--world", str(big_room), *QUICK, "--out", str(tmp_path / "run")]
    assert main([*argv, "--start=0,-3.9,0"]) == 2
    assert one_error_line(capsys) == (f"{big_room}: start (--start): robot at (0, -3.9) "
                                      f"overlaps obstacles[1]")
    assert main([*argv, "--start=0,-99999,0"]) == 2
    assert one_error_line(capsys) == "--start: y: must be between -50 and 50 m, got -99999"
    with pytest.raises(SystemExit) as exit_:  # a bad flag exits 2, as argparse does
        main([*argv, "--start", "-1,x,0"])
    assert exit_.value.code == 2
    assert capsys.readouterr().err == ("turtlescout run: error: argument --start: expected "
                                       "x,y,yaw_deg, got '-1,x,0'\n")
    assert main([*argv, "--model-path", str(tmp_path)]) == 2
    assert one_error_line(capsys) == (f"--model-path: only for a Gazebo world (.world or "
                                      f".sdf), not {big_room}")
    assert not (tmp_path / "run").exists()


def test_a_start_touching_by_a_millimetre_is_moved_clear_with_a_warning(big_room, capsys):
    # the south wall's inner face is at y = -4; the robot disk's radius is 0.178 m
    args = build_parser().parse_args(["run", "--world", str(big_room), "--start=0,-3.823,0"])
    world = run_world(args)
    assert world.start.y == pytest.approx(-3.822, abs=2e-4)
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"turtlescout: warning: {big_room}: start "
                                               f"(--start): robot at (0, -3.823) overlapped")


def test_arena_show_draws_a_yaml_world_at_start(big_room, tmp_path):
    png = tmp_path / "room.png"
    assert main(["arena", "show", str(big_room), "--start", "-1.5,-2,90", "--out",
                 str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# --- replay RUN_DIR of a --record run.mcap run -----------------------------------------


@pytest.fixture
def recorded(tmp_path, monkeypatch):
    """``turtlescout run --record run.mcap --out runs/r1``, as the README has it, in a
    working folder of its own: the recording lands there, not in the run folder."""
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--record", "run.mcap", *QUICK, "--out", "runs/r1"]) == 0
    assert Path("run.mcap").is_file() and not list(Path("runs/r1").glob("*.mcap"))
    return tmp_path


def test_replay_run_dir_finds_the_recording_beside_it(recorded, capsys, monkeypatch):
    capsys.readouterr()
    assert main(["replay", "runs/r1"]) == 0
    assert capsys.readouterr().out.startswith("run.mcap: ")
    monkeypatch.chdir(recorded / "runs")  # from elsewhere: the run folder's grandparent
    assert main(["replay", "r1"]) == 0
    assert capsys.readouterr().out.startswith(f"{recorded / 'run.mcap'}: ")


def test_replay_run_dir_takes_no_recording_of_another_run(recorded, capsys):
    # same settings, no --record: run.mcap is r1's, not r2's (written before r2 played)
    assert main(["run", *QUICK, "--out", "runs/r2"]) == 0
    metrics = Path("runs/r2/metrics.json")
    ended = metrics.stat().st_mtime
    os.utime("run.mcap", (ended - 1000, ended - 1000))
    # another seed, recorded: its metadata is not r2's
    assert main(["run", *QUICK, "--seed", "1", "--record", "other.mcap", "--out",
                 "runs/r3"]) == 0
    os.utime("other.mcap", (ended, ended))
    capsys.readouterr()
    assert main(["replay", "runs/r2"]) == 2
    assert one_error_line(capsys) == (
        "runs/r2: no .mcap recording of this run in runs/r2, . or runs (record one with: "
        "turtlescout run --record FILE.mcap; one elsewhere: turtlescout replay FILE.mcap)")
    assert json.loads(metrics.read_text())["seed"] == 0


def test_replay_run_dir_prefers_a_recording_inside_it(recorded, capsys):
    assert main(["run", *QUICK, "--record", "runs/r2/inside.mcap", "--out", "runs/r2"]) == 0
    capsys.readouterr()
    assert main(["replay", "runs/r2"]) == 0
    assert capsys.readouterr().out.startswith("runs/r2/inside.mcap: ")


def test_replay_run_dir_knows_a_recording_cut_short(recorded, capsys):
    # killed while recording: no summary, the metadata read up to the cut
    data = Path("run.mcap").read_bytes()
    Path("run.mcap").write_bytes(data[: len(data) * 2 // 3])
    ended = Path("runs/r1/metrics.json").stat().st_mtime
    os.utime("run.mcap", (ended, ended))
    capsys.readouterr()
    assert main(["replay", "runs/r1"]) == 0
    assert capsys.readouterr().out.startswith("run.mcap: ")


# --- a controller given as a file name, or not on the path -------------------------------


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("my_bot.py:Bouncer", "controller my_bot.py:Bouncer: give the module name, "
         "my_bot:Bouncer, and run from the folder holding my_bot.py or put that folder "
         "on PYTHONPATH"),
        ("bots/my_bot.py:Bouncer", "controller bots/my_bot.py:Bouncer: give the module "
         "name, my_bot:Bouncer, and run from bots/ or put that folder on PYTHONPATH"),
        ("nosuch_bot_xyz:Bouncer", "cannot import controller module 'nosuch_bot_xyz': No "
         "module named 'nosuch_bot_xyz' (run from the folder holding nosuch_bot_xyz.py or "
         "nosuch_bot_xyz/, or put that folder on PYTHONPATH)"),
        # a module that is found but imports a missing one: that one is what to install
        ("needs_dep:Bouncer", "cannot import controller module 'needs_dep': No module "
         "named 'nosuch_dependency_xyz'"),
    ],
)
def test_a_controller_spec_error_names_the_fix(spec, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    Path("my_bot.py").write_text("class Bouncer:\n    pass\n")
    Path("needs_dep.py").write_text("import nosuch_dependency_xyz\n")
    assert main(["run", "--controller", spec, *QUICK, "--out", "run"]) == 2
    assert one_error_line(capsys) == f"--controller: {message}"
    monkeypatch.syspath_prepend(str(tmp_path))  # as the controller's process has it
    with pytest.raises(InputError) as info:
        import_class(spec, "controller", {})
    assert str(info.value) == message


def test_a_mapper_given_as_a_file_name_says_so_once(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--mapper", "my_map.py:Mapper", "--time-limit", "2", "--quiet",
                 "--out", "run"]) == 2
    assert one_error_line(capsys) == (
        "--mapper: mapper my_map.py:Mapper: give the module name, my_map:Mapper, and run "
        "from the folder holding my_map.py or put that folder on PYTHONPATH")


# --- an unenclosed world is said on the terminal ----------------------------------------


def test_an_unenclosed_world_warns_on_stderr(tmp_path, rooms, capsys):
    world = tmp_path / "open.yaml"
    save_world(World(obstacles=(rooms.box(2, 0, 0.2, 2),), start=Pose2D(0, 0, 0),
                     name="open"), world)
    out = tmp_path / "run"
    assert main(["run", "--world", str(world), *QUICK, "--out", str(out)]) == 0
    assert json.loads((out / "metrics.json").read_text())["enclosed"] is False
    captured = capsys.readouterr()
    assert "not enclosed" not in captured.out
    assert captured.err.splitlines() == [
        f"turtlescout: warning: {world} is not enclosed: the free space around the start "
        f"is open to the outside, so the explorable area is clipped to 0.5 m around the "
        f"obstacles and the start (\"enclosed\": false in metrics.json)"]


def test_an_enclosed_world_does_not_warn(big_room, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--world", str(big_room), *QUICK, "--out", str(out)]) == 0
    assert json.loads((out / "metrics.json").read_text())["enclosed"] is True
    assert capsys.readouterr().err == ""
