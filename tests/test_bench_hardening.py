"""`turtlescout bench` hardening: one bench per folder; the governor and scan noise
are part of a job and of its resume key (default keys unchanged)."""

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from turtlescout.bench import jobs as jobs_mod
from turtlescout.bench.jobs import Job, cross_product, generated_arena, run_job
from turtlescout.bench.sweep import LOCK_FILE, sweep_lock
from turtlescout.cli import main
from turtlescout.errors import InputError

GATED_BOT = '''
import os
import time
from turtlescout.msgs import Twist


class Gated:
    """Waits (in its first step) until the file $GATE exists; its pid is in $GATE.pid."""

    def reset(self, info):
        pass

    def step(self, obs):
        if not os.path.exists(os.environ["GATE"]):
            with open(os.environ["GATE"] + ".pid", "w") as f:
                f.write(str(os.getpid()))
        while not os.path.exists(os.environ["GATE"]):
            time.sleep(0.05)
        return Twist(0.1, 0.3)
'''
# 3 jobs on one worker, each held at its first step until the gate file exists (outside
# the sandbox: the gate is a file of this test's, and the pid one this process can see).
GATED = ["--arena-seeds", "0-2", "--controllers", "gated_bot:Gated", "--time-limit", "3",
         "--workers", "1", "--sandbox", "off"]


def bench(*argv: str) -> tuple[int, str]:
    """Run ``turtlescout bench ARGV`` in this process; return its exit code and stdout."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["bench", *argv, "--quiet"])
    return code, out.getvalue()


def rows_of(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


@pytest.fixture
def gate(tmp_path, monkeypatch):
    """``gated_bot:Gated`` importable here and in children; ``.open()`` lets it drive,
    ``.waiting()`` is the pid of a worker waiting at the gate (once one is)."""
    mods = tmp_path / "mods"
    mods.mkdir()
    (mods / "gated_bot.py").write_text(GATED_BOT)
    path = tmp_path / "gate"
    monkeypatch.syspath_prepend(str(mods))
    monkeypatch.setenv("GATE", str(path))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(mods), *filter(None, [os.environ.get("PYTHONPATH")])])}

    def waiting() -> int:
        pid_file = Path(f"{path}.pid")
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            text = pid_file.read_text() if pid_file.exists() else ""
            if text.isdigit():
                return int(text)
            time.sleep(0.05)
        raise AssertionError("no worker reached the gate")

    return SimpleNamespace(open=path.touch, env=env, waiting=waiting)


def start_bench(argv: list[str], env: dict) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "turtlescout.cli", "bench", *argv, "--quiet"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_lock(out: Path, proc: subprocess.Popen) -> None:
    """Until ``proc`` holds ``out`` (its pid is in the lock file)."""
    deadline = time.monotonic() + 60
    lock = out / LOCK_FILE
    while time.monotonic() < deadline and proc.poll() is None:
        if lock.exists() and lock.read_text().strip() == str(proc.pid):
            return
        time.sleep(0.05)
    raise AssertionError(f"bench pid {proc.pid} never took {lock} (exit {proc.poll()})")


def alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie does not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError):
        return False


def reap(pid: int, timeout: float = 60.0) -> None:
    """Wait for ``pid`` (a worker of a killed bench) to end; kill it past ``timeout``."""
    deadline = time.monotonic() + timeout
    while alive(pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    if alive(pid):
        os.kill(pid, signal.SIGKILL)


# -- 1. one bench per --out folder --------------------------------------------------------


def test_a_second_bench_into_the_same_folder_exits_2_naming_the_first(tmp_path, gate):
    out = tmp_path / "sweep"
    argv = [*GATED, "--out", str(out)]
    first = start_bench(argv, gate.env)
    try:
        wait_for_lock(out, first)
        second = start_bench(argv, gate.env)
        _, err = second.communicate(timeout=120)
        assert second.returncode == 2, err
        assert err.splitlines() == [
            f"turtlescout: error: --out: {out}: in use by another bench (pid {first.pid})"]
        gate.open()
        _, err = first.communicate(timeout=120)
        assert first.returncode == 0, err
    finally:
        gate.open()
        if first.poll() is None:
            first.kill()
            first.wait()
    rows = rows_of(out / "results.jsonl")
    assert len(rows) == 3 == len({r["key"] for r in rows})  # not 6: each job played once
    # finished: the lock file stays but blocks nothing; the next bench has nothing to do
    assert (out / LOCK_FILE).read_text() == ""
    assert bench(*argv)[0] == 0
    assert rows_of(out / "results.jsonl") == rows


def test_a_killed_bench_leaves_no_lock_behind(tmp_path, gate):
    out = tmp_path / "sweep"
    argv = [*GATED, "--out", str(out)]
    proc = start_bench(argv, gate.env)
    worker = None
    try:
        wait_for_lock(out, proc)
        worker = gate.waiting()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        assert (out / LOCK_FILE).read_text().strip() == str(proc.pid)  # stale pid, no lock
        # Its worker lives on (stuck at the gate) and must not hold the folder either.
        assert alive(worker)
        with sweep_lock(out):
            pass
        gate.open()
        code, stdout = bench(*argv)
        assert code == 0 and "3 jobs, 3 completed, 0 failed" in stdout
    finally:
        gate.open()
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        if worker is not None:
            reap(worker)  # it finishes its job, then finds no one to tell
    rows = rows_of(out / "results.jsonl")
    assert len(rows) == 3 == len({r["key"] for r in rows})


def test_the_lock_is_reentrant_in_a_thread_and_exclusive_across_opens(tmp_path):
    import threading

    out = tmp_path / "sweep"
    with sweep_lock(out), sweep_lock(out):  # bench holds it around run_sweep's own
        assert (out / LOCK_FILE).read_text() == f"{os.getpid()}\n"
        errors = []

        def other():
            try:
                with sweep_lock(out):
                    pass
            except InputError as exc:
                errors.append(str(exc))

        thread = threading.Thread(target=other)
        thread.start()
        thread.join()
        assert errors == [f"{out}: in use by another bench (pid {os.getpid()})"]
    with sweep_lock(out):  # released
        pass


# -- 2. the governor and the scan noise in the job and its key ------------------------------


def test_default_keys_are_exactly_the_old_ones_and_other_settings_are_named():
    arena = generated_arena(3)
    old = ("arena-seed=3 controller=wander mapper=odometry odometry-noise=gazebo seed=1 "
           "time-limit=60")
    assert Job(arena, "wander", "odometry", "gazebo", 1, 60.0).key == old
    assert Job(arena, "wander", "odometry", "gazebo", 1, 60.0, "strict", 0.0).key == old
    assert Job(arena, "wander", "odometry", "gazebo", 1, 60.0, governor="scan").key == (
        old + " governor=scan")
    assert Job(arena, "wander", "odometry", "gazebo", 1, 60.0, scan_noise_std=0.02).key == (
        old + " scan-noise=0.02")
    both = Job(arena, "wander", "odometry", "gazebo", 1, 60.0, "off", 0.5)
    assert both.key == old + " governor=off scan-noise=0.5"
    assert both.fields()["governor"] == "off" and both.fields()["scan_noise_std"] == 0.5
    jobs = cross_product([arena], ["wander"], ["odometry"], ["gazebo"], [0, 1], 60.0,
                         governors=["strict", "scan", "off"], scan_noise_std=0.01)
    assert len(jobs) == 6 == len({j.key for j in jobs})
    assert {(j.governor, j.scan_noise_std) for j in jobs} == {
        ("strict", 0.01), ("scan", 0.01), ("off", 0.01)}


def test_run_job_passes_the_governor_and_scan_noise_to_play(monkeypatch):
    seen = {}

    def fake_play(world, controller, mapper, **kwargs):
        seen.update(kwargs)
        return SimpleNamespace(metrics={"status": "completed", "governor": kwargs["governor"]},
                               record=SimpleNamespace(traceback=None))

    monkeypatch.setattr("turtlescout.api.play", fake_play)
    job = Job(generated_arena(0), "wander", governor="off", scan_noise_std=0.03)
    row = run_job(job)
    assert (seen["governor"], seen["scan_noise_std"]) == ("off", 0.03)
    assert row["key"] == job.key and row["governor"] == "off" and row["scan_noise_std"] == 0.03
    assert jobs_mod.DEFAULT_GOVERNOR == "strict"


def test_a_resumed_sweep_with_another_governor_or_scan_noise_plays_again(tmp_path, capsys):
    out = tmp_path / "sweep"
    base = ["--arena-seeds", "0", "--controllers", "wander", "--mapper", "odometry",
            "--time-limit", "3", "--workers", "1", "--out", str(out)]
    assert bench(*base)[0] == 0
    (first,) = rows_of(out / "results.jsonl")
    assert first["key"] == ("arena-seed=0 controller=wander mapper=odometry "
                            "odometry-noise=gazebo seed=0 time-limit=3")
    assert (first["governor"], first["scan_noise_std"]) == ("strict", 0.0)

    capsys.readouterr()
    code, stdout = bench(*base, "--governor", "scan")
    assert code == 0 and "1 already in" not in capsys.readouterr().err
    rows = rows_of(out / "results.jsonl")
    assert len(rows) == 2 and rows[1]["key"] == first["key"] + " governor=scan"
    assert rows[1]["governor"] == "scan"  # played with it (the contest's own metric)
    assert "| governor" in stdout  # the summary splits by governor

    assert bench(*base, "--scan-noise", "0.02")[0] == 0
    rows = rows_of(out / "results.jsonl")
    assert len(rows) == 3 and rows[2]["key"] == first["key"] + " scan-noise=0.02"

    capsys.readouterr()
    assert bench(*base, "--governor", "strict,scan")[0] == 0  # both recorded: nothing to run
    assert "2 already in" in capsys.readouterr().err
    assert len(rows_of(out / "results.jsonl")) == 3


def test_a_results_file_from_before_the_governor_setting_still_resumes(tmp_path, capsys):
    out = tmp_path / "old"
    out.mkdir()
    key = ("arena-seed=0 controller=wander mapper=odometry odometry-noise=gazebo seed=0 "
           "time-limit=3")
    old = {"key": key, "arena": "arena-seed 0", "family": "classic", "controller": "wander",
           "mapper": "odometry", "odometry_noise": "gazebo", "seed": 0, "time_limit_s": 3.0,
           "status": "completed", "coverage": 0.2, "coverage_curve": [[0, 0.0], [3, 0.2]]}
    (out / "results.jsonl").write_text(json.dumps(old) + "\n")
    code, stdout = bench("--arena-seeds", "0", "--controllers", "wander", "--mapper",
                         "odometry", "--time-limit", "3", "--out", str(out))
    assert code == 0
    assert "1 job, 1 already in" in capsys.readouterr().err
    assert rows_of(out / "results.jsonl") == [old]
    assert "| governor" not in stdout


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--governor", "fast"],
         "--governor: unknown governor mode 'fast' (expected strict, scan, off)"),
        (["--governor", "strict,fast"], "--governor: unknown governor mode 'fast'"),
        (["--governor", ","], "--governor: expected one or more comma-separated names"),
        (["--scan-noise", "-0.1"], "--scan-noise: must be a number >= 0"),
        (["--scan-noise", "nan"], "--scan-noise: must be a number >= 0"),
        (["--scan-noise", "inf"], "--scan-noise: must be a number >= 0"),
    ],
)
def test_bad_governor_or_scan_noise_exits_2_with_one_line(argv, message, tmp_path, monkeypatch,
                                                           capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["bench", "--arena-seeds", "0", *argv, "--out", "sweep"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("turtlescout: error: ") and message in err[0], err
    assert not Path("sweep").exists()


# -- 5. a sweep too large, long keys, bad worlds, dead and stopped workers (issue 23) -------


@pytest.mark.parametrize(("argv", "message"), [
    (["--arena-seeds", "0-100000000", "--seeds", "0-1000"],
     "--arena-seeds: 100,000,001 seeds, more than the 100,000 jobs of one sweep: split it"),
    (["--arena-seeds", "0-999", "--seeds", "0-999"],
     "the sweep has 1,000,000 jobs, more than the 100,000 of one sweep: split it"),
    (["--arena-seeds", "0-50000,0-60000", "--seeds", "0-1"],
     "the sweep has 120,002 jobs, more than the 100,000 of one sweep"),
    (["--arena-seeds", "0", "--seeds", "0-99999999999999999999999"],
     "--seeds: seeds have at most 18 digits, got '0-99999999999999999999999'"),
])
def test_a_sweep_too_large_is_one_line_not_a_memory_error(argv, message, tmp_path, monkeypatch,
                                                          capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["bench", *argv, "--controllers", "wander", "--out", "sweep"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not Path("sweep").exists()


def test_overlapping_seed_ranges_count_once():
    assert jobs_mod.parse_seed_range("3-5,0-4,9", "--seeds") == [3, 4, 5, 0, 1, 2, 9]
    assert len(jobs_mod.parse_seed_range("0-99999,50000-99999", "--seeds")) == 100_000


def test_keep_runs_folders_stay_apart_however_long_the_keys():
    long = "a_very_long_package_name." * 12
    jobs = [Job(generated_arena(0), f"{long}controllers:Explorer{n}") for n in range(3)]
    names = [jobs_mod.run_folder_name(job) for job in jobs]
    assert len(set(names)) == 3  # they were cut to the same 200 characters
    assert all(len(name.encode()) < 255 for name in names)  # a file name's limit
    alike = [Job(generated_arena(0), c) for c in ("pkg.mod:A", "pkg_mod:A")]
    assert len({jobs_mod.run_folder_name(job) for job in alike}) == 2


BAD_WORLD = "format: turtlescout-world/1\nstart: {x: 0}\nobstacles: []\n"


def test_one_bad_world_in_a_folder_is_that_jobs_error_and_the_others_play(tmp_path, capsys):
    from turtlescout.world.files import save_world
    from turtlescout.world.generator import generate_arena

    worlds = tmp_path / "worlds"
    worlds.mkdir()
    save_world(generate_arena(3), worlds / "a.yaml")
    (worlds / "b.yaml").write_text(BAD_WORLD)
    save_world(generate_arena(4), worlds / "c.yaml")
    out = tmp_path / "sweep"
    code, stdout = bench("--worlds", str(worlds), "--controllers", "wander", "--mapper",
                         "odometry", "--time-limit", "2", "--workers", "1", "--out", str(out))
    assert code == 0
    assert "3 jobs, 2 completed, 1 failed" in stdout
    err = capsys.readouterr().err
    assert (f"turtlescout: warning: --worlds: {worlds / 'b.yaml'}: start.y: missing (its jobs "
            "are recorded as bad-world)") in err
    rows = {Path(r["arena"]).name: r for r in rows_of(out / "results.jsonl")}
    assert rows["a.yaml"]["status"] == rows["c.yaml"]["status"] == "completed"
    assert rows["b.yaml"]["status"] == "bad-world"
    assert rows["b.yaml"]["error"] == f"{worlds / 'b.yaml'}: start.y: missing"
    assert rows["b.yaml"]["key"].startswith("world=b.yaml@")
    summary = (out / "summary.md").read_text()
    assert f"bad-world: {worlds / 'b.yaml'}: start.y: missing" in summary
    # fixed, its key changes with its text: it is played (its old row stays, as for any
    # world file edited between two sweeps)
    (worlds / "b.yaml").write_text((worlds / "a.yaml").read_text())
    code, stdout = bench("--worlds", str(worlds), "--controllers", "wander", "--mapper",
                         "odometry", "--time-limit", "2", "--workers", "1", "--out", str(out))
    assert code == 0 and "4 jobs, 3 completed, 1 failed" in stdout  # a new key, played


def test_a_folder_of_only_bad_worlds_is_still_a_one_line_error(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    Path("worlds").mkdir()
    Path("worlds/b.yaml").write_text(BAD_WORLD)
    assert main(["bench", "--worlds", "worlds", "--out", "sweep"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["turtlescout: error: --worlds: worlds/b.yaml: start.y: missing"]
    assert not Path("sweep").exists()


def _two_jobs_and_a_blow(tmp_path, blow, delay_s: float = 1.0, **kwargs):
    """Run a short job then a long one on one worker; ``blow(worker_pid)`` hits the worker
    ``delay_s`` into the long one. The rows, by seed."""
    import multiprocessing
    import threading

    from turtlescout.bench.local import run_local

    quick = Job(generated_arena(0), "wander", "odometry", time_limit_s=1.0, seed=0)
    slow = Job(generated_arena(0), "wander", "odometry", time_limit_s=600.0, seed=1)
    rows = {}

    def on_result(row):
        rows[row["seed"]] = row
        if row["seed"] == 0:  # the worker takes the long job at once
            (worker,) = [p for p in multiprocessing.active_children()
                         if p.name == "turtlescout-bench-worker"]
            threading.Timer(delay_s, blow, [worker.pid]).start()

    assert run_local([quick, slow], 1, on_result, **kwargs)
    return rows


def test_a_worker_killed_during_its_job_is_reported_with_the_signal(tmp_path):
    from turtlescout.bench.summary import write_summary

    rows = _two_jobs_and_a_blow(tmp_path, lambda pid: os.kill(pid, signal.SIGKILL))
    assert rows[0]["status"] == "completed"
    assert rows[1]["status"] == "worker-died"
    assert rows[1]["error"] == "the worker process was killed by SIGKILL"
    write_summary(list(rows.values()), tmp_path)
    assert ("worker-died: the worker process was killed by SIGKILL"
            in (tmp_path / "summary.md").read_text())


def test_a_stopped_worker_is_caught_by_the_job_timeout(tmp_path):
    rows = _two_jobs_and_a_blow(tmp_path, lambda pid: os.kill(pid, signal.SIGSTOP),
                                job_timeout_s=5.0)
    assert rows[1]["status"] == "timeout"
    assert rows[1]["error"] == ("exceeded the job timeout of 5 s wall time (its worker was "
                                "stopped by a signal, SIGSTOP or the like)")


def test_a_stopped_worker_is_caught_without_a_job_timeout(tmp_path, monkeypatch):
    from turtlescout.bench import local

    monkeypatch.setattr(local, "STOPPED_LIMIT_S", 2.0)
    rows = _two_jobs_and_a_blow(tmp_path, lambda pid: os.kill(pid, signal.SIGSTOP))
    assert rows[1]["status"] == "worker-died"
    assert rows[1]["error"] == ("the worker process was stopped by a signal (SIGSTOP or the "
                                "like) for 2 s; it was killed")


def test_death_reasons_name_the_signal():
    from turtlescout.bench.local import death_reason

    assert death_reason(-9) == "the worker process was killed by SIGKILL"
    assert death_reason(-11) == "the worker process was killed by SIGSEGV"
    assert death_reason(1) == "the worker process exited with code 1"


def test_a_bench_stopped_by_sighup_exits_129_and_keeps_what_it_recorded(tmp_path):
    out = tmp_path / "sweep"
    hup = signal.getsignal(signal.SIGHUP)  # under nohup: ignored, and in the bench too
    if hup is signal.SIG_IGN:
        signal.signal(signal.SIGHUP, signal.SIG_DFL)
    try:
        proc = start_bench(["--arena-seeds", "0-3", "--controllers", "wander", "--mapper",
                            "odometry", "--time-limit", "600", "--workers", "1", "--out",
                            str(out)], dict(os.environ))
    finally:
        signal.signal(signal.SIGHUP, hup)
    try:
        wait_for_lock(out, proc)
        time.sleep(1.0)
        proc.send_signal(signal.SIGHUP)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 128 + signal.SIGHUP, err
    assert "Traceback" not in err and "run the same command again to finish" in err


def test_a_controller_name_that_looks_like_a_formula_is_drawn_as_written(tmp_path):
    from turtlescout.bench.summary import save_coverage_plot

    rows = [{"key": f"k{i}", "status": "completed", "controller": name, "mapper": "odometry",
             "coverage": 0.5, "coverage_curve": [[0.0, 0.0], [1.0, 0.5]]}
            for i, name in enumerate(["a$^$b:Bot", "wander"])]
    save_coverage_plot(rows, tmp_path / "coverage.png")
    assert (tmp_path / "coverage.png").stat().st_size > 0
