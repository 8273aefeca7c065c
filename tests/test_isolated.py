"""The isolated controller: its packed observations keep every field, it plays as it
would in-process, and the CLI starts its process once."""

import dataclasses

import numpy as np
import pytest

from turtlescout.geometry import Pose2D
from turtlescout.msgs import (
    Bumper,
    BumperEvent,
    BumperState,
    BumperStates,
    LaserScan,
    Observation,
    Odometry,
)
from turtlescout.robot.controllers import wire


@pytest.mark.parametrize("cls", list(wire.FIELDS))
def test_every_field_of_every_message_is_packed(cls):
    assert wire.FIELDS[cls] == tuple(f.name for f in dataclasses.fields(cls))


def full_observation() -> Observation:
    ranges = np.array([0.5, np.nan, 3.25, 9.0, -0.0])
    scan = LaserScan(1.5, -0.52, 0.51, 0.26, 0.45, 10.0, ranges, "kinect_é")
    events = (BumperEvent(1.4, Bumper.LEFT, BumperState.PRESSED),
              BumperEvent(1.45, Bumper.RIGHT, BumperState.RELEASED))
    odom = Odometry(1.5, 0.25, -1.0, 3.1, 0.2, -0.7, "odom2", "base_link",
                    tuple(float(i) / 7 for i in range(36)))
    return Observation(1.5, scan, BumperStates(True, False, True, events), odom, None,
                       Pose2D(0.3, -0.9, -3.0))


def test_an_observation_comes_back_field_for_field():
    obs = full_observation()
    back = wire.unpack(wire.pack(obs))
    assert (back.time, back.bumpers, back.odom, back.pose, back.map) == (
        obs.time, obs.bumpers, obs.odom, obs.pose, None)
    assert isinstance(back.bumpers.events[0].bumper, Bumper)
    scan = dataclasses.replace(back.scan, ranges=None)
    assert scan == dataclasses.replace(obs.scan, ranges=None)
    np.testing.assert_array_equal(back.scan.ranges, obs.scan.ranges)
    assert np.signbit(back.scan.ranges[-1])
    with pytest.raises(ValueError, match="read-only"):
        back.scan.ranges[0] = 1.0


def test_what_may_be_missing_stays_missing():
    obs = Observation(0.0, None, BumperStates(), Odometry(0.0, 1.0, 2.0, 0.5))
    assert wire.unpack(wire.pack(obs)) == obs


def test_the_frontier_explorer_plays_the_same_in_its_own_process():
    from turtlescout import play

    def metrics(spec):
        result = play(0, spec, time_limit_s=40, odometry_noise="realistic")
        return {k: v for k, v in result.metrics.items()
                if k not in ("wall_time_s", "realtime_factor", "controller")}

    inside = metrics("frontier")
    assert inside["bumps"], "the run should meet a bumper event on the way"
    assert metrics("turtlescout.robot.controllers.frontier:Frontier") == inside


def test_the_cli_starts_a_user_controller_process_once(tmp_path, monkeypatch, outputs):
    from turtlescout.cli import main
    from turtlescout.robot.controllers import isolated

    started = []
    real_init = isolated.IsolatedController.__init__

    def counting_init(self, *args, **kwargs):
        started.append(args[0])
        real_init(self, *args, **kwargs)

    monkeypatch.setattr(isolated.IsolatedController, "__init__", counting_init)
    spec = "turtlescout.robot.controllers.wander:Wander"
    out = tmp_path / "run"
    assert main(["run", "--controller", spec, "--arena-seed", "1", "--time-limit", "5",
                 "--mapper", "odometry", "--quiet", "--out", str(out)]) == 0
    assert started == [spec]
    assert outputs(out)["controller"] == spec


def test_every_step_gives_read_only_scan_and_map_in_either_process(sample_controllers):
    from sample_controllers import ChecksReadOnly

    from turtlescout import RunStatus, play

    for controller in (ChecksReadOnly(), "sample_controllers:ChecksReadOnly"):
        result = play(1, controller, time_limit_s=8)
        assert result.status is RunStatus.COMPLETED, result.error


@pytest.mark.parametrize("sandbox", ["auto", "off"])
def test_a_controller_cannot_print_on_the_contests_stdout(tmp_path, sandbox):
    import json
    import subprocess
    import sys

    (tmp_path / "printer.py").write_text(
        "from turtlescout.msgs import Twist\n"
        "class Printer:\n"
        "    def reset(self, info):\n"
        "        print('{\"coverage\": 1.0}', flush=True)\n"
        "    def step(self, obs):\n"
        "        print('{\"coverage\": 1.0}', flush=True)\n"
        "        return Twist(0.0, 0.0)\n")
    done = subprocess.run(
        [sys.executable, "-m", "turtlescout.cli", "run", "--controller", "printer:Printer",
         "--time-limit", "1", "--mapper", "odometry", "--quiet", "--json", "--sandbox",
         sandbox, "--out", str(tmp_path / "run")],
        cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    last = json.loads(done.stdout.strip().splitlines()[-1])
    assert last["controller"] == "printer:Printer" and last["coverage"] < 1.0
    assert '{"coverage": 1.0}' not in done.stdout
    assert '{"coverage": 1.0}' in done.stderr  # a student's prints still show
