"""Hostile controllers and signals: a referee no controller can fool, and nothing lost.

Each test is written as the reproduction it guards against, and checks the status,
the exit code, the one-line message and that every output exists and parses.
"""

import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from turtlescout import RunStatus, play
from turtlescout.cli import main
from turtlescout.msgs import Twist
from turtlescout.robot.controllers.base import ControllerInfo
from turtlescout.robot.controllers.isolated import ControllerFailed, IsolatedController
from turtlescout.world.model import Obstacle, Pose2D, World

TESTS = Path(__file__).parent


def run_cli(argv, capsys) -> tuple[int, list[str]]:
    code = main(argv)
    return code, capsys.readouterr().err.strip().splitlines()


# -- 1. a controller can cheat -------------------------------------------------------------


def test_a_user_controller_cannot_reach_the_simulator(tmp_path, capsys, sample_controllers,
                                                      outputs):
    out = tmp_path / "run"
    code, err = run_cli(["run", "--controller", "sample_controllers:Teleport", "--arena-seed",
                         "2", "--time-limit", "15", "--mapper", "odometry", "--quiet",
                         "--out", str(out)], capsys)
    assert code == 0 and err == []
    metrics = outputs(out)
    assert metrics["status"] == "completed"
    traj = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    steps = np.hypot(np.diff(traj[:, 1]), np.diff(traj[:, 2]))
    assert steps.max() < 0.05  # it found no simulator to write in its own process


def test_the_referee_catches_a_teleport_on_its_own(tmp_path, outputs):
    from sample_controllers import Teleport  # in this process, as trusted code would run

    result = play(2, Teleport(), "odometry", time_limit_s=15, out=tmp_path)
    assert result.status is RunStatus.TAMPERED
    assert "jumped 1.0" in result.error and "at t = 1.0" in result.error
    assert outputs(tmp_path)["status"] == "tampered"


def test_tampering_through_a_wall_is_caught():
    class Ghost:
        """Switches contacts off and moves the robot 1.5 cm a step through a wall: slow
        enough to pass as speed, but the body ends up inside the wall."""

        def reset(self, info):
            import gc

            self.sims = []
            self.gc = gc

        def step(self, obs):
            if not self.sims:
                self.sims = [o for o in self.gc.get_objects()
                             if type(o).__name__ == "Simulator"]
            for sim in self.sims:
                sim.model.geom_contype[:] = 0
                sim.model.geom_conaffinity[:] = 0
                sim.data.qpos[0] += 0.015
            return Twist()

    wall = Obstacle("box", 0.5, 0.0, 0.5, size_x=0.3, size_y=2.0)
    result = play(World((wall,), Pose2D(-0.5, 0.0, 0.0)), Ghost(), "odometry",
                  time_limit_s=8)
    assert result.status is RunStatus.TAMPERED and "inside an obstacle" in result.error


def test_honest_fast_driving_is_not_tampering():
    class Reckless:
        def reset(self, info):
            pass

        def step(self, obs):
            return Twist(50.0, 30.0 if int(obs.time) % 4 == 0 else -30.0)

    result = play(3, Reckless(), "odometry", governor="off", time_limit_s=40)
    assert result.status is RunStatus.COMPLETED
    assert result.metrics["speed_violation_s"] > 0 and result.metrics["visible_collisions"] > 0


def test_what_a_controller_is_given_is_read_only_and_recorded_unchanged(tmp_path,
                                                                       sample_controllers):
    from sample_controllers import WritesScan

    bot = WritesScan()
    record = tmp_path / "run.mcap"
    code = main(["run", "--controller", "sample_controllers:WritesScan", "--arena-seed", "2",
                 "--time-limit", "5", "--mapper", "odometry", "--quiet", "--out",
                 str(tmp_path / "cli"), "--record", str(record)])
    assert code == 0
    with record.open("rb") as f:
        scans = [m for _, ch, m in make_reader(f).iter_messages(topics=["/scan"])]
    assert scans and not any(b"\x00\x00\x00\x00\x00\x00\xe0?" * 600 in m.data for m in scans)
    result = play(2, bot, "odometry", time_limit_s=3)  # in-process: the array refuses
    assert bot.wrote == 0 and result.status is RunStatus.COMPLETED


# -- 2. exits and signals ------------------------------------------------------------------


@pytest.mark.parametrize(("name", "message"), [
    ("Exits", "step() called sys.exit(3)"),
    ("OwnCtrlC", "step() raised KeyboardInterrupt"),
    ("StrTwist", "step() returned a Twist with non-numeric fields"),
    ("ArrayTwist", "step() returned a Twist with non-numeric fields"),
])
def test_a_controller_that_exits_or_misbehaves_is_a_controller_error(
        name, message, tmp_path, capsys, sample_controllers, outputs):
    out = tmp_path / "run"
    code, err = run_cli(["run", "--controller", f"sample_controllers:{name}", "--arena-seed",
                         "1", "--time-limit", "6", "--mapper", "odometry", "--quiet",
                         "--out", str(out)], capsys)
    assert code == 2 and len(err) == 1 and message in err[0], err
    metrics = outputs(out)
    assert metrics["status"] == "controller-error" and message in metrics["error"]
    assert (out / "traceback.txt").is_file()


@pytest.mark.parametrize("name", ["Exits", "OwnCtrlC", "StrTwist"])
def test_in_process_controllers_get_the_same_verdicts(name):
    import sample_controllers

    result = play(1, getattr(sample_controllers, name)(), "odometry", time_limit_s=4)
    assert result.status is RunStatus.CONTROLLER_ERROR


def test_a_controller_that_never_answers_times_out(sample_controllers):
    bot = IsolatedController("sample_controllers:Sleeps", step_timeout_s=1.0)
    bot.reset(ControllerInfo.for_contest())
    from turtlescout.msgs import BumperStates, Observation, Odometry

    with pytest.raises(ControllerFailed, match=r"step\(\) took longer than 1 s"):
        bot.step(Observation(0.0, None, BumperStates(), Odometry(0.0, 0.0, 0.0, 0.0)))
    bot.close()


def test_sigterm_is_an_interruption_with_every_output_and_a_closed_mcap(tmp_path, outputs,
                                                                        interrupted):
    out, record = tmp_path / "run", tmp_path / "run" / "run.mcap"  # --record inside --out
    code, _, stderr = interrupted("run", "--arena-seed", "2", "--out", str(out), "--record",
                                  str(record), sig=signal.SIGTERM, settle_s=1.0)
    assert code == 128 + signal.SIGTERM, stderr
    assert "Traceback" not in stderr
    metrics = outputs(out)
    assert metrics["status"] == "interrupted" and metrics["error"] == "interrupted by SIGTERM"
    assert 0.0 < metrics["sim_time_s"] < 900.0
    with record.open("rb") as f:
        reader = make_reader(f)
        assert reader.get_summary() is not None  # closed properly
        assert sum(1 for _ in reader.iter_messages(topics=["/scan"])) > 10


# -- 3. the mapper never takes a scan -------------------------------------------------------


@pytest.mark.parametrize("scan_noise", [0.0, 1e300])
def test_a_mapper_that_never_takes_a_scan_still_gives_every_output(scan_noise, tmp_path, outputs):
    empty = World((Obstacle("cylinder", 9.0, 9.0, 0.5, radius=0.1),), Pose2D(0.0, 0.0, 0.0))
    result = play(empty, "wander", scan_noise_std=scan_noise, time_limit_s=5, out=tmp_path)
    assert result.status is RunStatus.COMPLETED
    assert outputs(tmp_path)["status"] == "completed"


# -- 4. outputs are checked before the contest ---------------------------------------------


@pytest.mark.parametrize("kind", ["file", "read-only", "pseudo"])
def test_a_bad_out_folder_is_refused_before_the_contest(kind, tmp_path, capsys):
    if kind == "file":
        out = tmp_path / "taken"
        out.write_text("mine")
        message = f"--out: {out}: exists and is not a folder"
    elif kind == "read-only":
        if os.geteuid() == 0:
            pytest.skip("root can write in a read-only folder")
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        out = locked / "run"
        message = f"--out: {out}: cannot create it"
    else:
        out = Path("/proc/self/turtlescout-run")
        message = f"--out: {out}: cannot"
    started = time.monotonic()
    code, err = run_cli(["run", "--arena-seed", "1", "--out", str(out), "--quiet"], capsys)
    assert code == 2 and len(err) == 1 and message in err[0], err
    assert time.monotonic() - started < 30  # refused up front, not after 900 s of contest


# -- 8. bumps after the time limit -----------------------------------------------------------


def test_bumps_after_the_time_limit_do_not_count():
    from dataclasses import replace

    from turtlescout.contest.referee import Referee
    from turtlescout.descriptions import TURTLEBOT2
    from turtlescout.rulebook import DEFAULT_CONTEST
    from turtlescout.sim.simulator import Contact, TruthState

    wall = Obstacle("box", 1.0, 0.0, 0.5, size_x=0.2, size_y=2.0)
    referee = Referee(World((wall,), Pose2D(0, 0, 0)),
                      replace(DEFAULT_CONTEST.rules, time_limit_s=1.0), TURTLEBOT2)
    touch = (Contact(0, 0.9, 0.0, 0.05),)
    referee.observe([TruthState(t, 0.7, 0.0, 0.0, 0.0, 0.0, touch if t in (0.5, 1.5) else ())
                     for t in np.arange(0.0, 2.0, 0.05).round(2)])
    assert [b.time for b in referee.bumps] == [0.5]
    assert referee.summary()["visible_collisions"] == 1


@pytest.mark.parametrize("keep_runs", [False, True])
def test_bench_agrees_on_a_run_whose_mapper_never_took_a_scan(keep_runs, tmp_path, outputs):
    from turtlescout.bench.jobs import Job, run_job, world_file_arenas
    from turtlescout.world.files import save_world

    path = tmp_path / "open.yaml"
    save_world(World((Obstacle("cylinder", 9.0, 9.0, 0.5, radius=0.1),), Pose2D(0, 0, 0),
                     name="open"), path)
    (arena,) = world_file_arenas([str(path)])
    row = run_job(Job(arena, "wander", time_limit_s=5.0),
                  str(tmp_path / "runs") if keep_runs else None)
    assert row["status"] == "completed", row.get("error")
    if keep_runs:
        (folder,) = (tmp_path / "runs").iterdir()
        assert outputs(folder)["status"] == "completed"


def test_stop_signals_stay_handled_until_the_outputs_are_written():
    from turtlescout.contest.signals import StopSignals

    before = signal.getsignal(signal.SIGTERM)
    stop = StopSignals()
    with stop:
        with stop:  # run_contest re-enters the one play() holds
            pass
        assert signal.getsignal(signal.SIGTERM) == stop._handle  # still ours while writing
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGTERM)
        signal.raise_signal(signal.SIGTERM)  # a second one is ignored: writing goes on
        assert stop.received == signal.SIGTERM
    assert signal.getsignal(signal.SIGTERM) == before
