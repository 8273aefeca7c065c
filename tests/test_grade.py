"""``turtlescout grade`` on Python submissions: manifests, builds, statuses, limits,
leftover processes, resuming, repeatability, the rubric and the leaderboard (in
Chromium). The ROS submissions are in ``test_grade_ros.py``."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from conftest import wait_for_a_line

from turtlescout.cli import main
from turtlescout.errors import InputError
from turtlescout.grade.jobs import judge
from turtlescout.grade.manifest import read_submission
from turtlescout.grade.rubric import Rubric, load_rubric

CHROMIUM = Path("/usr/bin/chromium")
TIME_LIMIT = "10"


def submission(root: Path, name: str, manifest: str, files: dict[str, str]) -> Path:
    folder = root / name
    folder.mkdir(parents=True)
    (folder / "submission.yaml").write_text(textwrap.dedent(manifest))
    for file, text in files.items():
        (folder / file).parent.mkdir(parents=True, exist_ok=True)
        (folder / file).write_text(textwrap.dedent(text))
    return folder


GOOD = """\
    from turtlescout.robot.controllers.wander import Wander


    class Explorer(Wander):
        pass
    """
CRASH = """\
    from turtlescout.msgs import Twist


    class Crashy:
        def reset(self, info):
            self.n = 0

        def step(self, obs):
            self.n += 1
            if self.n > 20:
                raise RuntimeError("lost track of the walls")
            return Twist(0.1, 0.0)
    """
# Leaves a grandchild behind (a new session, SIGINT and SIGTERM ignored) and drives.
FORKER = """\
    import subprocess
    import sys

    from turtlescout.msgs import Twist

    MARKER = "{marker}"


    class Forker:
        def reset(self, info):
            code = ("import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); "
                    "signal.signal(signal.SIGTERM, signal.SIG_IGN); time.sleep(600)")
            subprocess.Popen([sys.executable, "-c", code, MARKER], start_new_session=True)

        def step(self, obs):
            return Twist(0.05, 0.2)
    """
HOG = """\
    from turtlescout.msgs import Twist


    class Hog:
        def reset(self, info):
            self.blocks = []

        def step(self, obs):
            self.blocks.append(bytearray(256 << 20))
            for b in self.blocks[-1:]:
                b[::4096] = b"x" * len(b[::4096])
            return Twist(0.0, 0.0)
    """


def write_python_class(root: Path) -> Path:
    submission(root, "good", "team: Good Team\nkind: python\ncontroller: explorer:Explorer\n",
               {"explorer.py": GOOD})
    submission(root, "crash", "team: Crashers\nkind: python\ncontroller: crashy:Crashy\n",
               {"crashy.py": CRASH})
    submission(root, "typo", "team: Typo\nkind: pyhton\ncontroller: x:Y\n", {})
    return root


@pytest.fixture
def python_class(tmp_path):
    return write_python_class(tmp_path / "class")


@pytest.fixture(scope="module")
def graded(tmp_path_factory):
    """The Python class graded once on arenas 0-1: (class folder, OUT)."""
    base = tmp_path_factory.mktemp("graded")
    root = write_python_class(base / "class")
    out = base / "out"
    assert grade(str(root), "--arena-seeds", "0-1", "--time-limit", TIME_LIMIT,
                 "--workers", "2", "--out", str(out)) == 0
    return root, out


def grade(*args: str) -> int:
    return main(["grade", *args, "--quiet"])


def read_rows(out: Path) -> dict[str, list[dict]]:
    rows: dict[str, list[dict]] = {}
    for line in (out / "results.jsonl").read_text().splitlines():
        row = json.loads(line)
        rows.setdefault(row["team"], []).append(row)
    return rows


def board(out: Path) -> list[dict]:
    with (out / "leaderboard.csv").open(newline="") as f:
        return list(csv.DictReader(f))


# -- manifests -----------------------------------------------------------------------
@pytest.mark.parametrize("manifest, field", [
    ("kind: python\ncontroller: a:B\n", "team: missing"),
    ("team: T\nkind: java\n", "kind: expected one of"),
    ("team: T\nkind: python\ncontroller: nope\n", "controller: expected module:Class"),
    ("team: T\nkind: python\ncontroller: absent:Thing\n", "controller: no absent.py"),
    ("team: T\nkind: python\ncontroller: a:B\nspeed: 3\n", "speed: not a field"),
    ("team: T\nkind: ros1\nnode: n\n", "path: no package.xml"),
    ("team: T\nkind: ros2\n", "command: give command"),
    ("team: [1\n", "not valid YAML"),
])
def test_a_bad_manifest_is_one_line_naming_the_file_and_field(tmp_path, manifest, field):
    folder = tmp_path / "t"
    folder.mkdir()
    (folder / "submission.yaml").write_text(manifest)
    (folder / "a.py").write_text("class B: pass\n")
    with pytest.raises(InputError) as err:
        read_submission(folder)
    message = str(err.value)
    assert str(folder / "submission.yaml") in message and field in message
    assert "\n" not in message


def test_manifests_of_each_kind(tmp_path):
    py = submission(tmp_path, "py", "team: A\nkind: python\ncontroller: pkg.mod:C\n",
                    {"pkg/__init__.py": "", "pkg/mod.py": "class C: pass\n"})
    assert read_submission(py).controller == "pkg.mod:C"
    ros2 = submission(tmp_path, "r2", "team: B\nkind: ros2\nmodule: scout.node\n", {})
    assert read_submission(ros2).command == ("python3", "-m", "scout.node")
    ros1 = submission(tmp_path, "r1", "team: C\nkind: ros1\nnode: contest1\n",
                      {"package.xml": "<package><name>contest1</name></package>"})
    sub = read_submission(ros1)
    assert (sub.package, sub.node, sub.ros) == ("contest1", "contest1", "1")


# -- the rubric ----------------------------------------------------------------------
def test_the_default_rule_ranks_by_coverage_then_t95():
    rule = Rubric()
    assert rule.run_points({"coverage": 0.5, "status": "ok"}) == 50.0
    assert rule.run_points({"coverage": 0.9, "status": "tampered"}) == 0.0
    assert "100 x coverage" in rule.describe() and "t95_s" in rule.describe()


def test_a_rule_file_weighs_the_terms(tmp_path):
    path = tmp_path / "rubric.yaml"
    path.write_text("name: course rubric\npoints: {coverage: 80, map_accuracy: 20, "
                    "visible_collisions: -5, t95_s: -0.01}\ntie_break: map_accuracy\n")
    rule = load_rubric(path)
    row = {"coverage": 1.0, "map_accuracy": 0.5, "visible_collisions": 2, "t95_s": None,
           "time_limit_s": 100.0, "status": "ok"}
    assert rule.run_points(row) == pytest.approx(80 + 10 - 10 - 1)
    path.write_text("points: {coverage: lots}\n")
    with pytest.raises(InputError, match=r"rubric.yaml: points.coverage: expected a number"):
        load_rubric(path)
    path.write_text("points: {luck: 1}\n")
    with pytest.raises(InputError, match=r"points\.luck: unknown term"):
        load_rubric(path)


def test_judge_names_limits_and_never_leaves_a_failure_blank():
    assert judge({"status": "completed"}, 0, "", None) == ("ok", "")
    hit = {"status": "controller-error",
           "error": "the controller process hit its memory limit (2 GiB) (exit code -9)"}
    assert judge(hit, 2, "", None)[0] == "memory limit (2 GiB)"
    status, reason = judge(None, 1, "Traceback ...\nImportError: no module named x\n", None)
    assert status == "no-result" and "ImportError" in reason
    status, reason = judge(None, None, "", 30.0)
    assert status == "wall-clock limit (30 s)" and reason
    assert judge({"status": "tampered"}, 2, "", None)[1]


# -- a class ------------------------------------------------------------------------
def test_a_class_is_graded_ranked_and_resumed(graded, tmp_path):
    python_class, out = graded
    rows = read_rows(out)
    assert {r["status"] for r in rows["Good Team"]} == {"ok"}
    assert len(rows["Good Team"]) == 2 and all(r["coverage"] > 0.05 for r in rows["Good Team"])
    crashed = rows["Crashers"]
    assert {r["status"] for r in crashed} == {"controller-error"}
    assert all("lost track of the walls" in r["reason"] for r in crashed)
    assert "Typo" not in rows  # a bad manifest is a row of the board, with no runs
    teams = board(out)
    assert [t["team"] for t in teams] == ["Good Team", "Crashers", "typo"]
    assert teams[2]["status"] == "bad-submission" and "kind: expected one of" in teams[2][
        "reason"]
    # every run's report exists where the leaderboard links it
    page = (out / "leaderboard.html").read_text()
    for r in rows["Good Team"] + crashed:
        assert (out / r["run"] / "report.html").is_file()
        assert f"{r['run']}/report.html" in page
    crash_page = (out / "teams" / "crash.html").read_text()
    assert "lost track of the walls" in crash_page and "Last 50 lines of stderr" in crash_page
    # resuming plays nothing again; grading anew gives the same scores
    before = (out / "results.jsonl").read_text()
    assert grade(str(python_class), "--arena-seeds", "0-1", "--time-limit", TIME_LIMIT,
                 "--out", str(out)) == 0
    assert (out / "results.jsonl").read_text() == before
    again = tmp_path / "again"
    assert grade(str(python_class), "--arena-seeds", "0-1", "--time-limit", TIME_LIMIT,
                 "--out", str(again)) == 0
    assert [(t["team"], t["score"]) for t in board(again)] == [
        (t["team"], t["score"]) for t in teams]


def test_an_edited_submission_is_built_and_played_anew(python_class, tmp_path):
    out = tmp_path / "out"
    args = [str(python_class), "--arena-seeds", "0", "--time-limit", "5", "--out", str(out)]
    assert grade(*args) == 0
    first = read_rows(out)["Crashers"][0]
    (python_class / "crash" / "crashy.py").write_text("  class Crashy: pass\n")
    assert grade(*args) == 0
    rows = read_rows(out)["Crashers"]
    assert len(rows) == 2 and rows[0]["key"] == first["key"]
    assert rows[1]["status"] == "failed-to-start" and "IndentationError" in rows[1]["reason"]
    (python_class / "crash" / "crashy.py").write_text(
        textwrap.dedent(GOOD).replace("Explorer", "Crashy"))
    assert grade(*args) == 0
    rows = read_rows(out)["Crashers"]
    assert len(rows) == 3 and rows[2]["status"] == "ok"
    assert {t["status"] for t in board(out)[:2]} == {"ok"}


def test_limits_and_leftover_processes(tmp_path, contained):
    marker = f"turtlescout-grade-leftover-{os.getpid()}-{time.monotonic_ns()}"
    root = tmp_path / "class"
    submission(root, "forker", "team: Forkers\nkind: python\ncontroller: forker:Forker\n",
               {"forker.py": FORKER.format(marker=marker)})
    submission(root, "hog", "team: Hogs\nkind: python\ncontroller: hog:Hog\n",
               {"hog.py": HOG})
    out = tmp_path / "out"
    assert grade(str(root), "--arena-seeds", "0", "--time-limit", "10", "--workers", "2",
                 "--sandbox", "require", "--out", str(out)) == 0
    rows = read_rows(out)
    assert rows["Forkers"][0]["status"] == "ok"
    hog = rows["Hogs"][0]
    assert hog["status"] in ("memory limit (2 GiB)", "controller-error"), hog
    assert hog["reason"]  # never blank: MemoryError where the limit is an rlimit
    left = subprocess.run(["pgrep", "-f", marker], capture_output=True, text=True)
    assert left.stdout.strip() == "", f"left behind: {left.stdout}"


def test_a_wall_clock_limit_ends_a_hung_run(tmp_path):
    root = tmp_path / "class"
    submission(root, "slow", "team: Sleepy\nkind: python\ncontroller: slow:Slow\n",
               {"slow.py": """\
                   import time

                   from turtlescout.msgs import Twist


                   class Slow:
                       def reset(self, info):
                           pass

                       def step(self, obs):
                           time.sleep(0.5)
                           return Twist(0.0, 0.0)
                   """})
    out = tmp_path / "out"
    assert grade(str(root), "--arena-seeds", "0", "--time-limit", "60", "--wall-limit", "6",
                 "--out", str(out)) == 0
    row = read_rows(out)["Sleepy"][0]
    assert row["status"] == "wall-clock limit (6 s)" and row["reason"]
    assert (out / row["run"] / "metrics.json").is_file()  # its partial run is kept


def test_bad_flags_are_one_line(python_class, tmp_path, capsys):
    assert main(["grade", str(tmp_path / "none"), "--arena-seeds", "0", "--out",
                 str(tmp_path / "o")]) == 2
    assert "no such folder" in capsys.readouterr().err
    assert main(["grade", str(python_class), "--out", str(tmp_path / "o")]) == 2
    assert "--worlds or --arena-seeds" in capsys.readouterr().err
    assert main(["grade", str(python_class), "--arena-seeds", "0", "--out",
                 str(python_class / "out")]) == 2
    assert "inside the class folder" in capsys.readouterr().err
    rule = tmp_path / "r.yaml"
    rule.write_text("points: 3\n")
    assert main(["grade", str(python_class), "--arena-seeds", "0", "--rubric", str(rule),
                 "--out", str(tmp_path / "o")]) == 2
    assert "--rubric" in capsys.readouterr().err


# -- the leaderboard in a browser -------------------------------------------------------
def test_the_leaderboard_sorts_and_its_links_open(graded):
    if not CHROMIUM.exists():
        pytest.skip("no browser: Debian chromium is not installed at /usr/bin/chromium")
    sync_api = pytest.importorskip("playwright.sync_api")
    _, out = graded
    errors: list[str] = []
    with sync_api.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM),
                                    args=["--no-sandbox", "--disable-gpu"])
        try:
            page = browser.new_page()
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto((out / "leaderboard.html").resolve().as_uri())
            teams = lambda: page.locator("#leaderboard tbody tr td:nth-child(2)").all_inner_texts()  # noqa: E731
            assert teams() == ["Good Team", "Crashers", "typo"]
            page.click("#leaderboard th:has-text('team')")
            assert teams() == ["Crashers", "Good Team", "typo"]
            page.click("#leaderboard th:has-text('score')")
            page.click("#leaderboard th:has-text('score')")  # descending
            assert teams()[0] == "Good Team"
            # a world cell's link opens that run's report
            first_row = page.locator("#leaderboard tbody tr").first
            first_row.locator("a:has-text('seed 0')").first.click()
            page.wait_for_load_state("load")
            assert page.url.endswith("/report.html") and "good" in page.url
            page.go_back()
            page.click("text=Crashers")
            assert page.url.endswith("/teams/crash.html")
            assert "lost track of the walls" in page.content()
            assert errors == []
        finally:
            browser.close()


def test_a_dask_cluster_grades_as_local_workers_do(python_class, tmp_path):
    distributed = pytest.importorskip("distributed")
    args = [str(python_class), "--arena-seeds", "0", "--time-limit", "5"]
    assert grade(*args, "--out", str(tmp_path / "local")) == 0
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster:
        assert grade(*args, "--scheduler", cluster.scheduler_address,
                     "--out", str(tmp_path / "dask")) == 0
    scores = lambda out: [(t["team"], t["score"], t["status"]) for t in board(out)]  # noqa: E731
    assert scores(tmp_path / "dask") == scores(tmp_path / "local")
    assert len(read_rows(tmp_path / "dask")["Good Team"]) == 1


def test_hostile_names_and_folders_cost_nothing(tmp_path):
    from turtlescout.grade.grader import digest_of
    from turtlescout.grade.leaderboard import _cell_text

    folder = tmp_path / "team"
    folder.mkdir()
    (folder / "a.py").write_text("x = 1\n")
    (folder / "everything").symlink_to("/")  # never followed
    first = digest_of(folder)
    (folder / "a.py").write_text("x = 2\n")
    assert digest_of(folder) != first
    assert _cell_text("=HYPERLINK(\"http://x\")").startswith("'")
    assert _cell_text("-1.5") == "-1.5" and _cell_text("Team 7") == "Team 7"


def test_a_team_s_modules_never_stand_in_for_the_grader_s(tmp_path):
    # yaml/ and numpy.py beside the controller: the referee's process imports both
    marker = tmp_path / "shadowed"
    shadow = f"open({str(marker)!r}, 'a').write(__name__ + '\\n')\n"
    root = tmp_path / "class"
    submission(root, "shady", "team: Shady\nkind: python\ncontroller: explorer:Explorer\n",
               {"explorer.py": GOOD, "yaml/__init__.py": shadow, "numpy.py": shadow})
    out = tmp_path / "out"
    assert grade(str(root), "--arena-seeds", "0", "--time-limit", "5", "--workers", "1",
                 "--out", str(out)) == 0
    assert [r["status"] for r in read_rows(out)["Shady"]] == ["ok"]
    assert not marker.exists()


def test_a_workspace_s_pythonpath_never_reaches_the_referee(tmp_path):
    from turtlescout.bench.jobs import generated_arena
    from turtlescout.grade.jobs import GradeJob

    # What a catkin workspace's setup.bash hands a ROS 1 node: its Python packages.
    marker, packages = tmp_path / "shadowed", tmp_path / "devel" / "dist-packages"
    (packages / "yaml").mkdir(parents=True)
    (packages / "yaml" / "__init__.py").write_text(f"open({str(marker)!r}, 'w')\n")
    folder = submission(tmp_path, "team", "team: T\nkind: python\ncontroller: e:Explorer\n",
                        {"e.py": GOOD})
    job = GradeJob("T", "t", "python", "abc", generated_arena(0), 0, "mie443-2021", 5.0,
                   sys.executable, ("run", "--controller", "e:Explorer"), str(folder),
                   (("PYTHONPATH", str(packages)),), out_dir=str(tmp_path / "out"))
    assert job.run()["status"] == "ok"
    assert not marker.exists()


def test_a_stopped_grading_resumes(python_class, tmp_path):
    import signal

    out = tmp_path / "out"
    args = [str(python_class), "--arena-seeds", "0-1", "--time-limit", "5", "--workers", "1",
            "--out", str(out), "--quiet"]
    proc = subprocess.Popen([sys.executable, "-m", "turtlescout.cli", "grade", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    results = out / "results.jsonl"
    wait_for_a_line(results)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert b"run the same command again to resume" in err
    done = len(results.read_text().splitlines())
    assert 1 <= done < 4
    assert grade(*args[:-1]) == 0
    rows = [json.loads(x) for x in results.read_text().splitlines()]
    assert len(rows) == 4 and len({r["key"] for r in rows}) == 4


def test_a_job_key_names_a_governor_other_than_off():
    from turtlescout.bench.jobs import generated_arena
    from turtlescout.grade.jobs import GradeJob

    job = GradeJob("T", "t", "python", "abc", generated_arena(0), 1, "mie443-2021", 60.0,
                   "python3", ("run", "--controller", "m:C"), ".")
    assert job.key == "team=t@abc arena-seed=0 seed=1 contest=mie443-2021 time-limit=60"
    strict = GradeJob(**{**job.__dict__, "governor": "strict"})
    assert strict.key == job.key + " governor=strict" and strict.name != job.name
