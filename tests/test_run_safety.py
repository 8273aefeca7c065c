"""A run's folder is written safely, and signals end a run cleanly.

Each test is the reproduction of a way a run was lost or mislabelled (issue 23,
points 5, 6, 8 and 9): a folder planted in the run folder, stale files of an earlier
run, a signal while the outputs are written, SIGHUP and the other signals whose
default kills the contest with nothing written, and inputs that gave tracebacks.
"""

import fcntl
import json
import os
import pty
import select
import signal
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from turtlescout import InputError, RunStatus, play
from turtlescout.cli import main
from turtlescout.contest.signals import StopSignals
from turtlescout.msgs import Twist
from turtlescout.outputs import run_files
from turtlescout.outputs.run_files import write_outputs

TESTS = Path(__file__).parent
QUICK = ["--controller", "wander", "--mapper", "odometry", "--time-limit", "2", "--quiet"]
OUTPUT_FILES = {"metrics": "metrics.json", "traceback": "traceback.txt", "map_pgm": "map.pgm",
                "map_yaml": "map.yaml", "trajectory": "trajectory.csv",
                "report_png": "report.png", "report_html": "report.html"}


class Spin:
    """Turns on the spot; ``on_step(n)`` (if given) runs at its ``n``-th step."""

    def __init__(self, on_step=None, on_reset=None):
        self.n = 0
        self.on_step, self.on_reset = on_step, on_reset

    def reset(self, info):
        if self.on_reset:
            self.on_reset()

    def step(self, obs):
        self.n += 1
        if self.on_step:
            self.on_step(self.n)
        return Twist(0.0, 0.3)


class Faulty(Spin):
    def step(self, obs):
        raise RuntimeError("boom")


def listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


@pytest.fixture
def hup_live():
    """SIGHUP at its default, here and in child processes, for the length of a test
    (a suite run under ``nohup`` inherits it ignored, and then so would the runs)."""
    previous = signal.getsignal(signal.SIGHUP)
    if previous is signal.SIG_IGN:
        signal.signal(signal.SIGHUP, signal.SIG_DFL)
    yield
    if previous is signal.SIG_IGN:
        signal.signal(signal.SIGHUP, previous)


# -- the run folder --------------------------------------------------------------------------


def test_a_folder_named_metrics_json_and_a_fake_traceback_planted_by_the_controller(
        tmp_path, outputs):
    out = tmp_path / "run"

    def plant():  # what a controller outside a sandbox can do: it knows --out
        (out / "metrics.json" / "sub").mkdir(parents=True)
        (out / "traceback.txt").write_text("Traceback: the referee crashed, not my fault\n")

    result = play(1, Spin(on_reset=plant), "odometry", time_limit_s=2, out=out)
    assert result.status is RunStatus.COMPLETED
    assert outputs(out)["status"] == "completed"  # metrics.json is a file again
    assert "traceback" not in result.files
    assert listing(out) == sorted(n for k, n in OUTPUT_FILES.items() if k != "traceback")


def test_a_reused_out_folder_keeps_no_stale_output_but_keeps_the_users_files(tmp_path,
                                                                             outputs):
    out = tmp_path / "run"
    first = play(1, Faulty(), "odometry", time_limit_s=2, out=out)
    assert first.status is RunStatus.CONTROLLER_ERROR and (out / "traceback.txt").is_file()
    (out / "notes.txt").write_text("mine")
    (out / "bags").mkdir()
    second = play(1, Spin(), "odometry", time_limit_s=2, out=out)
    assert second.status is RunStatus.COMPLETED
    assert outputs(out)["status"] == "completed"
    assert not (out / "traceback.txt").exists()
    assert (out / "notes.txt").read_text() == "mine" and (out / "bags").is_dir()
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


def test_a_recording_inside_the_run_folder_survives_a_rerun(tmp_path, capsys, outputs):
    out = tmp_path / "run"
    record = out / "run.mcap"
    argv = ["run", "--arena-seed", "1", *QUICK, "--out", str(out), "--record", str(record)]
    assert main(argv) == 0
    assert main(argv) == 0, capsys.readouterr().err
    assert outputs(out)["status"] == "completed"
    with record.open("rb") as f:
        assert make_reader(f).get_summary() is not None


def test_a_new_run_folder_appears_whole_and_leaves_nothing_beside_it(tmp_path, outputs):
    out = tmp_path / "deep" / "run"
    result = play(1, Spin(), "odometry", time_limit_s=2, out=out)
    assert outputs(out)["status"] == "completed"
    assert listing(out.parent) == ["run"]
    assert set(result.files) == set(OUTPUT_FILES) - {"traceback"}
    assert all(path.parent == out for path in result.files.values())


def test_an_output_that_fails_loses_none_of_the_others(tmp_path, monkeypatch, capsys):
    def broken(rec, path):
        raise ValueError("Unknown symbol: \\frac (a world name read as a formula)")

    monkeypatch.setattr(run_files, "save_report", broken)
    out = tmp_path / "run"
    result = play(1, Spin(), "odometry", time_limit_s=2, out=out)
    assert result.status is RunStatus.COMPLETED
    assert "report_png" not in result.files and not (out / "report.png").exists()
    for key in ("metrics", "map_pgm", "map_yaml", "trajectory", "report_html"):
        assert result.files[key].stat().st_size > 0, key
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "completed"
    assert metrics["output_errors"] == {"report.png": "ValueError: Unknown symbol: \\frac (a "
                                                      "world name read as a formula)"}
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"turtlescout: warning: {out / 'report.png'}: not written: ValueError: "
                   "Unknown symbol: \\frac (a world name read as a formula)"]


def test_a_run_folder_that_became_a_file_keeps_the_outputs_and_says_where(tmp_path):
    out = tmp_path / "run"
    with pytest.raises(InputError) as info:
        play(1, Spin(on_reset=lambda: out.write_text("not a folder")), "odometry",
             time_limit_s=1, out=out)
    message = str(info.value)
    assert message.startswith(f"{out}: cannot move the outputs into it (Not a directory); "
                              "they are in ")
    kept = Path(message.rpartition("they are in ")[2])
    assert kept.parent == tmp_path and json.loads((kept / "metrics.json").read_text())
    assert out.read_text() == "not a folder"  # not ours: left alone


# -- signals while the outputs are written ----------------------------------------------------


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT, signal.SIGHUP])
def test_a_signal_while_the_outputs_are_written_waits_for_them(sig, tmp_path, monkeypatch,
                                                               capsys, outputs, hup_live):
    save_report = run_files.save_report

    def signalled(rec, path):  # mid-write: metrics.json and the map are already written
        signal.raise_signal(sig)
        save_report(rec, path)

    monkeypatch.setattr(run_files, "save_report", signalled)
    out = tmp_path / "run"
    code = main(["run", "--arena-seed", "1", *QUICK, "--out", str(out)])
    assert code == 128 + sig  # 143 for SIGTERM, not 130
    assert outputs(out)["status"] == "completed"  # every file: the run had completed
    assert capsys.readouterr().err.strip().splitlines()[-1] == "turtlescout: interrupted"


def test_write_outputs_holds_a_signal_until_every_file_is_written(tmp_path, monkeypatch):
    record = play(1, Spin(), "odometry", time_limit_s=1).record
    out = tmp_path / "run"
    seen = []
    save_report = run_files.save_report

    def signalled(rec, path):
        signal.raise_signal(signal.SIGTERM)
        save_report(rec, path)

    monkeypatch.setattr(run_files, "save_report", signalled)
    previous = signal.signal(signal.SIGTERM,
                             lambda *_: seen.append((out / "report.html").is_file()))
    try:
        files = write_outputs(record, out)
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert seen == [True]  # delivered once, after the last file
    assert set(files) == set(OUTPUT_FILES) - {"traceback"}


def test_a_signal_after_the_contest_is_held_until_the_outermost_block_ends():
    from turtlescout.contest.signals import deferred_signals

    seen = []
    previous = signal.signal(signal.SIGTERM, lambda signum, _: seen.append(signum))
    try:
        stop = StopSignals()
        with stop:
            with stop:
                stop.hold()  # what the runner does once the contest is over
                signal.raise_signal(signal.SIGTERM)  # no interruption, here or later
            assert stop.pending == signal.SIGTERM and seen == []
            with deferred_signals():
                signal.raise_signal(signal.SIGTERM)
            assert seen == []
        assert seen == [signal.SIGTERM]  # once, to the handler that was there before
        assert stop.received is None
    finally:
        signal.signal(signal.SIGTERM, previous)


# -- signals during the contest ---------------------------------------------------------------


@pytest.mark.parametrize("name", ["SIGHUP", "SIGUSR1", "SIGUSR2", "SIGALRM", "SIGTERM"])
def test_signals_whose_default_kills_end_the_contest_as_interrupted(name, tmp_path, outputs,
                                                                    hup_live):
    sig = getattr(signal, name)
    if name != "SIGHUP" and signal.getsignal(sig) is not signal.SIG_DFL:
        pytest.skip(f"{name} is handled by the test runner")

    def send(n):  # as a controller outside a sandbox can: os.kill(os.getppid(), ...)
        if n == 5:
            os.kill(os.getpid(), sig)

    result = play(1, Spin(send), "odometry", time_limit_s=3, out=tmp_path / "run")
    assert result.status is RunStatus.INTERRUPTED
    assert result.error == f"interrupted by {name}"
    assert result.record.stop_signal == sig
    metrics = outputs(tmp_path / "run")
    assert metrics["status"] == "interrupted" and metrics["error"] == f"interrupted by {name}"
    assert 0 < metrics["sim_time_s"] < 3


def test_sigpipe_sent_to_the_contest_changes_nothing(tmp_path):
    result = play(1, Spin(lambda n: n == 5 and os.kill(os.getpid(), signal.SIGPIPE)),
                  "odometry", time_limit_s=2)
    assert result.status is RunStatus.COMPLETED


def test_outside_a_contest_a_signal_is_an_interruption_too(hup_live):
    # SIGTERM while the arena is drawn, say, ends the command line the same way.
    from turtlescout import cli
    from turtlescout.contest.signals import OTHER_SIGNALS, STOP_SIGNALS

    with pytest.raises(KeyboardInterrupt) as info, cli._exit_on_signals():
        signal.raise_signal(signal.SIGHUP)
    assert info.value.signum == signal.SIGHUP
    # the command line's list is the contest's (it may not import the contest layer)
    assert set(cli.EXIT_SIGNALS) == set(STOP_SIGNALS) - {signal.SIGINT}
    assert cli.EXIT_SIGNALS_AT_DEFAULT == OTHER_SIGNALS


def test_sighup_ends_a_cli_run_with_129_and_every_output(tmp_path, interrupted, outputs,
                                                        hup_live):
    out = tmp_path / "run"
    code, _, stderr = interrupted("run", "--arena-seed", "2", "--controller", "wander",
                                  "--mapper", "odometry", "--time-limit", "300", "--out",
                                  str(out), sig=signal.SIGHUP)
    assert code == 128 + signal.SIGHUP, stderr
    assert "Traceback" not in stderr
    metrics = outputs(out)
    assert metrics["status"] == "interrupted" and metrics["error"] == "interrupted by SIGHUP"


def test_a_terminal_that_hangs_up_ends_the_run_with_129_and_every_output(tmp_path, outputs,
                                                                         hup_live):
    """A dropped ssh: the terminal goes (writes fail with EIO), then SIGHUP comes."""
    out = tmp_path / "run"
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    env = {**os.environ, "PYTHONPATH": str(TESTS)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "turtlescout.cli", "run", "--controller", "wander", "--mapper",
         "odometry", "--time-limit", "300", "--out", str(out)],
        stdin=slave, stdout=slave, stderr=slave, env=env, start_new_session=True)
    os.close(slave)
    try:
        seen, deadline = b"", time.monotonic() + 120
        while b"coverage" not in seen and time.monotonic() < deadline:
            if select.select([master], [], [], 1.0)[0]:
                seen += os.read(master, 4096)
        assert b"coverage" in seen, seen
        os.close(master)
        master = None
        time.sleep(0.5)
        proc.send_signal(signal.SIGHUP)
        assert proc.wait(120) == 128 + signal.SIGHUP
    finally:
        if master is not None:
            os.close(master)
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    metrics = outputs(out)
    assert metrics["status"] == "interrupted" and metrics["error"] == "interrupted by SIGHUP"


# -- inputs -----------------------------------------------------------------------------------


@pytest.mark.parametrize(("argv", "line"), [
    (["run", "--bogus"],
     "turtlescout: error: unrecognized arguments: --bogus (see turtlescout --help)"),
    ([], "turtlescout: error: the following arguments are required: command "
         "(see turtlescout --help)"),
    (["run", "--governor", "fast"],
     "turtlescout run: error: argument --governor: invalid choice: 'fast' (choose from "
     "'strict', 'scan', 'off')"),
    (["bench", "--workers", "x"],
     "turtlescout bench: error: argument --workers: invalid positive_int value: 'x'"),
])
def test_a_bad_flag_is_one_line_not_a_usage_block(argv, line, capsys):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    assert capsys.readouterr().err.splitlines() == [line]


@pytest.mark.parametrize("limit", ["0.01", "0.04", "0.099"])
def test_a_time_limit_under_one_control_period_is_one_line(limit, tmp_path, capsys,
                                                           monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "--time-limit", limit, "--quiet", "--out", "run"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"turtlescout: error: time_limit_s: must be at least one control period "
                   f"(0.1 s), got {float(limit):g}"]
    assert not Path("run").exists()
    with pytest.raises(InputError, match="at least one control period"):
        play(1, "wander", time_limit_s=float(limit))
    assert main(["bench", "--arena-seeds", "0", "--time-limit", limit, "--out", "b"]) == 2
    assert "--time-limit: must be at least one control period" in capsys.readouterr().err


def test_a_time_limit_of_one_control_period_plays():
    result = play(1, "wander", "odometry", time_limit_s=0.1)
    assert result.status is RunStatus.COMPLETED and result.metrics["sim_time_s"] == 0.1


@pytest.mark.parametrize("digits", [400, -400, 5000])
def test_an_in_process_command_too_large_for_a_float_is_a_controller_error(digits):
    value = 10 ** abs(digits) * (1 if digits > 0 else -1)

    class Huge(Spin):
        def step(self, obs):
            return Twist(value, 0)

    result = play(1, Huge(), "odometry", time_limit_s=1)
    assert result.status is RunStatus.CONTROLLER_ERROR
    assert result.error.startswith("step() returned a non-finite command Twist(linear_x=an "
                                   "integer of about ")


@pytest.mark.parametrize(("claim", "recorded"), [
    (-1e9, None), (float("nan"), None), (float("inf"), None), (2.5, None),
    (10**400, None), (True, None), ("1.0", None), (0.0, 0.0), (1.25, 1.25), (2, 2),
])
def test_only_a_time_within_the_contest_is_recorded_as_explored_at(claim, recorded):
    class Claims(Spin):
        explored_at_s = claim

    result = play(1, Claims(), "odometry", time_limit_s=2)
    assert result.status is RunStatus.COMPLETED
    assert result.metrics["explored_at_s"] == recorded


SIGNALLER = '''
import os
import signal
from turtlescout.msgs import Twist


class Signaller:
    """Sends SIGNAL to its parent, the contest, at its 5th step."""

    def reset(self, info):
        self.n = 0

    def step(self, obs):
        self.n += 1
        if self.n == 5:
            os.kill(os.getppid(), signal.SIGNAL)
        return Twist(0.0, 0.3)
'''


@pytest.mark.parametrize("name", ["SIGUSR1", "SIGHUP"])
def test_a_controller_outside_the_sandbox_that_signals_the_contest_loses_nothing(
        name, tmp_path, monkeypatch, outputs, hup_live):
    """Without a sandbox (``sandbox="off"``), a controller can signal the contest: the run
    ends as ``interrupted`` with every output, never killed with nothing written. (Who
    sent a signal is not known to Python's handlers, so it is not blamed on the
    controller; in the sandbox it cannot send one at all.)"""
    import inspect

    if "sandbox" not in inspect.signature(play).parameters:
        pytest.skip("play() has no sandbox setting here")
    if name != "SIGHUP" and signal.getsignal(getattr(signal, name)) is not signal.SIG_DFL:
        pytest.skip(f"{name} is handled by the test runner")
    mods = tmp_path / "mods"
    mods.mkdir()
    (mods / "signaller.py").write_text(SIGNALLER.replace("SIGNAL)", f"{name})"))
    monkeypatch.syspath_prepend(str(mods))
    out = tmp_path / "run"
    result = play(1, "signaller:Signaller", "odometry", time_limit_s=5, out=out, sandbox="off")
    assert result.status is RunStatus.INTERRUPTED and result.error == f"interrupted by {name}"
    assert outputs(out)["status"] == "interrupted"
