"""`turtlescout bench`: sweeps, resuming, failures, summaries, Dask, bad input."""

import contextlib
import csv
import io
import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import wait_for_a_line

from turtlescout.bench.jobs import (
    cross_product,
    generated_arena,
    parse_seed_range,
    world_file_arenas,
)
from turtlescout.bench.results import ResultsWriter, read_results
from turtlescout.bench.summary import coverage_bands, markdown_table, summarize
from turtlescout.bench.sweep import pending_jobs
from turtlescout.cli import main
from turtlescout.errors import InputError
from turtlescout.robot.mapping.base import DEFAULT_MAPPER

TESTS = Path(__file__).parent
SMALL = ["--arena-seeds", "0-2", "--controllers", "wander,sample_controllers:Spins",
         "--time-limit", "60"]
VOLATILE = ("wall_time_s", "realtime_factor")
SLOW_BOTS = '''
import time
from turtlescout.msgs import Twist


class Slow:
    def reset(self, info):
        pass

    def step(self, obs):
        time.sleep(0.01)
        return Twist(0.1, 0.3)


class Hangs:
    def reset(self, info):
        pass

    def step(self, obs):
        while True:
            time.sleep(1.0)
'''


def bench(*argv: str) -> tuple[int, str]:
    """Run ``turtlescout bench ARGV`` in this process; return its exit code and stdout."""
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["bench", *argv, "--quiet"])
    return code, out.getvalue()


def lines_of(path: Path) -> list[str]:
    return path.read_text().splitlines(keepends=True)


def comparable(rows: list[dict]) -> dict[str, dict]:
    return {r["key"]: {k: v for k, v in r.items() if k not in VOLATILE} for r in rows}


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    """3 arenas x 2 controllers, 60 s, on 2 local workers; (folder, stdout)."""
    out = tmp_path_factory.mktemp("small") / "sweep"
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(TESTS))
        code, stdout = bench(*SMALL, "--workers", "2", "--out", str(out))
    assert code == 0
    return out, stdout


@pytest.fixture
def slow_bots(tmp_path, monkeypatch):
    """``slow_bot:Slow`` (10 ms per step) and ``slow_bot:Hangs``, importable in workers."""
    mods = tmp_path / "mods"
    mods.mkdir()
    (mods / "slow_bot.py").write_text(SLOW_BOTS)
    monkeypatch.syspath_prepend(str(mods))
    monkeypatch.syspath_prepend(str(TESTS))
    return mods


def test_small_sweep_writes_every_file_with_consistent_counts(small_sweep):
    out, stdout = small_sweep
    for name in ("results.jsonl", "summary.md", "summary.csv", "coverage.png"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "coverage.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = lines_of(out / "results.jsonl")
    rows = [json.loads(line) for line in lines]
    assert len(rows) == 6 and all(line.endswith("\n") for line in lines)
    expected = {j.key for j in cross_product(
        [generated_arena(s) for s in range(3)], ["wander", "sample_controllers:Spins"],
        [DEFAULT_MAPPER], ["gazebo"], [0], 60.0)}
    assert {r["key"] for r in rows} == expected
    assert all(r["status"] == "completed" and r["sim_time_s"] == pytest.approx(60.0)
               for r in rows)
    with (out / "summary.csv").open() as f:
        table = list(csv.DictReader(f))
    assert [t["controller"] for t in table] == ["sample_controllers:Spins", "wander"]
    for t in table:
        mine = [r for r in rows if r["controller"] == t["controller"]]
        assert (int(t["n"]), int(t["failed"])) == (3, 0)
        cov = sorted(r["coverage"] for r in mine)
        assert float(t["coverage_median"]) == pytest.approx(cov[1])
        assert float(t["coverage_min"]) == pytest.approx(cov[0])
    md = (out / "summary.md").read_text()
    assert "6 jobs, 6 completed, 0 failed" in md and "coverage.png" in md
    table_lines = [line for line in md.splitlines() if line.startswith("|")]
    assert len(table_lines) == 4  # header, rule, two controllers
    assert "\n".join(table_lines) in stdout  # the same table on the terminal


def test_rerun_skips_done_jobs_and_report_rebuilds_the_summary(small_sweep, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(small_sweep[0], out)
    before = lines_of(out / "results.jsonl")
    summary_md = (out / "summary.md").read_text()
    for name in ("summary.md", "summary.csv", "coverage.png"):
        (out / name).unlink()
    with pytest.MonkeyPatch.context() as mp:
        mp.syspath_prepend(str(TESTS))
        assert bench(*SMALL, "--workers", "2", "--out", str(out))[0] == 0
    assert lines_of(out / "results.jsonl") == before  # nothing redone
    assert (out / "summary.md").read_text() == summary_md
    (out / "summary.md").unlink()
    code, stdout = bench("--report", str(out))
    assert code == 0 and "6 jobs, 6 completed, 0 failed" in stdout
    assert (out / "summary.md").read_text() == summary_md
    assert (out / "coverage.png").stat().st_size > 0


def test_sigterm_midway_then_rerun_finishes_the_rest(tmp_path, slow_bots):
    out = tmp_path / "sweep"
    argv = ["--arena-seeds", "0-2", "--seeds", "0-1", "--controllers", "slow_bot:Slow",
            "--time-limit", "10", "--workers", "2", "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(slow_bots), str(TESTS)])}
    proc = subprocess.Popen([sys.executable, "-m", "turtlescout.cli", "bench", *argv, "--quiet"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    results = out / "results.jsonl"
    wait_for_a_line(results)
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143, stderr
    assert "Traceback" not in stderr and "run the same command again" in stderr
    first = lines_of(results)
    assert 1 <= len(first) < 6
    assert all(line.endswith("\n") and json.loads(line)["status"] == "completed"
               for line in first)

    assert bench(*argv)[0] == 0
    final = lines_of(results)
    assert final[:len(first)] == first  # finished jobs were not redone
    keys = [json.loads(line)["key"] for line in final]
    assert len(keys) == 6 == len(set(keys))


def test_failing_and_hung_controllers_are_recorded_and_the_others_complete(tmp_path, slow_bots):
    out = tmp_path / "sweep"
    code, stdout = bench("--arena-seeds", "4", "--time-limit", "20", "--workers", "2",
                         "--controllers", "sample_controllers:RaisesAfterTwoSeconds,"
                         "slow_bot:Hangs,wander", "--job-timeout", "15", "--keep-runs",
                         "--out", str(out))
    assert code == 0
    rows = {r["controller"]: r for r in read_results(out / "results.jsonl").rows}
    assert rows["wander"]["status"] == "completed"
    raised = rows["sample_controllers:RaisesAfterTwoSeconds"]
    assert raised["status"] == "controller-error" and "boom" in raised["error"]
    assert "RuntimeError" in raised["traceback"]
    assert 1.0 < raised["sim_time_s"] < 3.0  # scored up to the fault
    hung = rows["slow_bot:Hangs"]
    assert hung["status"] == "timeout" and "15 s" in hung["error"]
    assert "3 jobs, 1 completed, 2 failed" in stdout
    md = (out / "summary.md").read_text()
    assert "## Failures" in md and "controller-error: step() raised RuntimeError: boom" in md
    runs = {p.name.split("__")[1]: p for p in (out / "runs").iterdir()}  # --keep-runs
    assert set(runs) == {"controller=wander",
                         "controller=sample_controllers_RaisesAfterTwoSeconds"}
    assert (runs["controller=wander"] / "metrics.json").is_file()
    assert "boom" in (runs["controller=sample_controllers_RaisesAfterTwoSeconds"]
                      / "traceback.txt").read_text()
    # --retry-failed would run exactly the two failed jobs again
    jobs = cross_product([generated_arena(4)], list(rows), [DEFAULT_MAPPER], ["gazebo"], [0],
                         20.0)
    assert pending_jobs(jobs, out) == []
    assert {j.controller for j in pending_jobs(jobs, out, retry_failed=True)} == {
        "sample_controllers:RaisesAfterTwoSeconds", "slow_bot:Hangs"}


def test_dask_local_cluster_gives_the_same_results_as_local_processes(small_sweep, tmp_path,
                                                                       monkeypatch):
    distributed = pytest.importorskip("distributed")
    monkeypatch.syspath_prepend(str(TESTS))  # module:Class controllers on the Dask workers
    out = tmp_path / "dask"
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        code, _ = bench(*SMALL, "--scheduler", cluster.scheduler_address, "--out", str(out))
    assert code == 0
    local = comparable(read_results(small_sweep[0] / "results.jsonl").rows)
    dask = comparable(read_results(out / "results.jsonl").rows)
    assert len(dask) == 6 and dask == local
    assert (out / "summary.csv").read_text().count("\n") == 3


def test_results_file_drops_a_truncated_line_and_keeps_the_last_row_per_key(tmp_path):
    path = tmp_path / "results.jsonl"
    with ResultsWriter(path) as w:
        w.append({"key": "a", "status": "timeout"})
        w.append({"key": "b", "status": "completed"})
    with path.open("a") as f:
        f.write('{"key": "c", "stat')  # the machine died mid-write
    got = read_results(path)
    assert [r["key"] for r in got.rows] == ["a", "b"] and got.unreadable_lines == 1
    with ResultsWriter(path) as w:  # reopening cuts the partial line off
        w.append({"key": "a", "status": "completed"})
    lines = lines_of(path)
    assert len(lines) == 3 and all(json.loads(line) for line in lines)
    got = read_results(path)
    assert [(r["key"], r["status"]) for r in got.rows] == [("a", "completed"), ("b", "completed")]
    assert got.unreadable_lines == 0


def test_jobs_are_picklable_descriptions_with_distinct_keys(tmp_path):
    from turtlescout.world.files import save_world
    from turtlescout.world.generator import generate_arena

    worlds = tmp_path / "worlds"
    worlds.mkdir()
    for seed in (5, 6):
        save_world(generate_arena(seed), worlds / f"w{seed}.yaml")
    (worlds / "notes.txt").write_text("not a world")
    arenas = [generated_arena(1), *world_file_arenas([str(worlds)])]
    assert [a.label for a in arenas] == ["arena-seed 1", str(worlds / "w5.yaml"),
                                         str(worlds / "w6.yaml")]
    jobs = cross_product(arenas, ["wander", "m:C"], ["odometry"], ["gazebo", "high"], [0, 1],
                         60.0)
    assert len(jobs) == 3 * 2 * 2 * 2 == len({j.key for j in jobs})
    clone = pickle.loads(pickle.dumps(jobs[-1]))
    assert clone == jobs[-1] and clone.key == jobs[-1].key
    assert clone.arena.build().obstacles == generate_arena(6).obstacles
    assert jobs[0].arena.build().obstacles == generate_arena(1).obstacles
    # an edited world file is a different arena
    save_world(generate_arena(7), worlds / "w6.yaml")
    assert world_file_arenas([str(worlds / "w6.yaml")])[0].key != arenas[2].key


def test_seed_ranges():
    assert parse_seed_range("3", "--seeds") == [3]
    assert parse_seed_range("0-2,5,1", "--seeds") == [0, 1, 2, 5]
    for bad in ("x", "1-", "-1", "2-1", ""):
        with pytest.raises(InputError, match="--seeds: expected N or N-M"):
            parse_seed_range(bad, "--seeds")


def test_summary_splits_swept_settings_and_unreached_times():
    def row(noise, cov, t90, status="completed"):
        curve = [[0, 0.0], [10, cov / 2], [20, cov]]
        return {"key": f"{noise}{cov}{status}", "controller": "wander", "mapper": "odometry",
                "odometry_noise": noise, "time_limit_s": 20.0, "status": status,
                "coverage": cov, "t90_s": t90, "t95_s": None, "t99_s": None,
                "coverage_curve": curve, "speed_violation_s": 1.0, "visible_collisions": 2,
                "invisible_bumps": 0, "wall_time_s": 0.5, "map_accuracy": 0.9}

    rows = [row("gazebo", 0.95, 15.0), row("gazebo", 0.91, 18.0), row("gazebo", 0.5, None),
            row("high", 0.4, None), {"key": "t", "controller": "wander", "mapper": "odometry",
                                     "odometry_noise": "high", "time_limit_s": 20.0,
                                     "status": "timeout", "error": "too slow"}]
    summary = summarize(rows)
    assert summary.group_columns == ("controller", "odometry_noise")
    gazebo, high = summary.table
    assert (gazebo["n"], gazebo["failed"], high["n"], high["failed"]) == (3, 0, 2, 1)
    assert gazebo["t90_median_s"] == 18.0 and high["t90_median_s"] == float("inf")
    assert gazebo["coverage_min"] == 0.5 and high["coverage_median"] == 0.4
    assert "| wander     | gazebo" in markdown_table(summary)
    assert "—" in markdown_table(summary)
    grid, bands = coverage_bands(rows)
    assert grid[-1] == 20.0 and set(bands) == {"wander · gazebo", "wander · high"}
    assert bands["wander · gazebo"][1, -1] == pytest.approx(0.91)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--arena-seeds", "x"], "--arena-seeds: expected N or N-M, got 'x'"),
        (["--arena-seeds", "0", "--seeds", "3-1"], "--seeds: expected N or N-M with N <= M"),
        (["--worlds", "missing.yaml"], "--worlds: missing.yaml: no such file or folder"),
        (["--arena-seeds", "0", "--controllers", "wander,nosuch"],
         "--controllers: unknown controller 'nosuch'"),
        (["--arena-seeds", "0", "--controllers", "nosuch_module_xyz:Foo"],
         "cannot import controller module"),
        (["--arena-seeds", "0", "--mapper", "nosuch"], "--mapper: unknown mapper 'nosuch'"),
        (["--arena-seeds", "0", "--odometry-noise", "gazebo,wobbly"],
         "--odometry-noise: unknown odometry noise profile 'wobbly'"),
        (["--controllers", "wander"], "give at least one arena"),
        (["--arena-seeds", "0", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1"],
         "--workers: not used with --scheduler"),
    ],
)
def test_bad_input_exits_2_with_one_line_before_any_work(argv, message, tmp_path, monkeypatch,
                                                          capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["bench", *argv, "--out", "sweep"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not Path("sweep").exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--arena-seeds", "0"], "--out: required"),
        (["--report", "nowhere"], "nowhere/results.jsonl: file not found"),
    ],
)
def test_bench_needs_a_folder(argv, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["bench", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
