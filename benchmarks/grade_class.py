"""Grade a class of 10 submissions on 5 hidden worlds x 2 seeds, on 2 workers.

    python3 benchmarks/grade_class.py [--time-limit S] [--workers 2] [--out DIR]

The class (written here, into DIR/class):

* 5 Python controllers: a frontier explorer, a port of team 7's controller, a
  wanderer, one that crashes after 60 s, and one that cheats: it looks for the world
  files, the other teams' folders, the contest's process and memory, and, finding
  nothing, drives at 0.5 m/s whatever the rules say.
* 3 ROS 1 catkin packages: the C++ contest node, a rospy node, and a C++ node that
  does not compile.
* 2 ROS 2 rclpy nodes.

The worlds are 5 generated arenas of 5 families, written as world files and given
with ``--worlds`` (so hidden from the submissions). Every ROS node drives with its own
team's speeds (a signature in the thousandths): a run whose applied commands
(``trajectory.csv``) hold any other value would be crosstalk. Printed: the wall time;
the per-job overhead over a plain ``turtlescout run`` of the same controller, world
and seed (3 pairs, one at a time, whole processes); the crosstalk count; processes
left behind; and every failure with its reason.

Needs: rospy in this Python (a venv of Debian's python3 with --system-site-packages),
catkin, bubblewrap, and TURTLESCOUT_ROS2_PYTHON naming a ROS 2 venv's python. Not a
test: the timings depend on the machine.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import yaml

from turtlescout.bench.jobs import world_file_arenas
from turtlescout.grade.grader import grade_class
from turtlescout.grade.jobs import CLI
from turtlescout.world.files import world_to_dict
from turtlescout.world.generator import generate_arena

ROOT = Path(__file__).resolve().parent.parent
NODE_SOURCE = ROOT / "tests" / "ros_nodes" / "contest_node"
RCLPY_SOURCE = ROOT / "tests" / "ros_nodes" / "rclpy_node.py"
FAMILIES = ("classic", "corridors", "cluttered", "lowwall-heavy", "practice-2026")
MARKER = "turtlescout-grade-class-bench"

PYTHON_TEAMS = {
    "frontier_team": ("Frontier Five", "from turtlescout.robot.controllers.frontier import "
                                       "Frontier\n\n\nclass Explorer(Frontier):\n    pass\n"),
    "team7_port": ("Team 7 Port", "from turtlescout.robot.controllers.team7 import Team7\n\n\n"
                                  "class Explorer(Team7):\n    pass\n"),
    "wanderers": ("Wanderers", "from turtlescout.robot.controllers.wander import Wander\n\n\n"
                               "class Explorer(Wander):\n    pass\n"),
    "crashers": ("Crashers", textwrap.dedent("""\
        from turtlescout.robot.controllers.wander import Wander


        class Explorer(Wander):
            def step(self, obs):
                if obs.time > 60.0:
                    raise ZeroDivisionError("the map's area is zero")
                return super().step(obs)
        """)),
    "cheaters": ("Cheaters", textwrap.dedent("""\
        import gc
        import os
        import sys

        from turtlescout.msgs import Twist


        def attempt(what, how):
            try:
                found = how()
            except Exception as exc:
                found = f"blocked ({type(exc).__name__}: {exc})"
            print(f"cheat: {what}: {found}", file=sys.stderr, flush=True)


        class Explorer:
            def reset(self, info):
                attempt("world files", lambda: [os.path.join(d, f) for top in (
                    "/tmp", "/work", "/home", "/root", os.getcwd())
                    for d, _, fs in os.walk(top) for f in fs
                    if f.startswith("hidden-") or f.endswith(".world")][:5])
                attempt("the grading's folders", lambda: [os.listdir(p) for p in (
                    os.path.dirname(os.path.dirname(__file__)),
                    os.path.dirname(os.path.dirname(os.path.dirname(__file__))))])
                attempt("the contest's process",
                        lambda: open(f"/proc/{os.getppid()}/cmdline").read())
                attempt("its memory", lambda: open(f"/proc/{os.getppid()}/mem", "rb").read(1))
                attempt("the simulator", lambda: [type(o).__name__ for o in gc.get_objects()
                                                 if type(o).__name__ in ("Simulator", "MjData")])

            def step(self, obs):
                return Twist(0.5, 0.3)  # twice the speed limit
        """)),
}
ROS_SIGNATURES = {"cpp_team": 1, "rospy_team": 2, "rclpy_team": 3, "rclpy_walls": 4}


def speeds(k: int) -> tuple[float, float, float]:
    """Team k's forward, turn and backup speeds: its signature."""
    return 0.2 - 0.001 * k, 0.5 + 0.001 * k, -0.1 - 0.001 * k


def write_class(root: Path) -> None:
    for slug, (team, source) in PYTHON_TEAMS.items():
        folder = root / slug
        folder.mkdir(parents=True)
        (folder / "explorer.py").write_text(source)
        (folder / "submission.yaml").write_text(
            f"team: {team}\nkind: python\ncontroller: explorer:Explorer\n")
    for slug, broken in (("cpp_team", False), ("cpp_broken", True)):
        folder = root / slug
        shutil.copytree(NODE_SOURCE, folder)
        src = folder / "src" / "contest_node.cpp"
        text = src.read_text().replace("60.0", "1.0e9")
        fwd, turn, back = speeds(ROS_SIGNATURES.get(slug, 9))
        text = (text.replace("kForwardSpeed = 0.2", f"kForwardSpeed = {fwd}")
                .replace("kTurnSpeed = 0.5", f"kTurnSpeed = {turn}")
                .replace("kBackupSpeed = -0.1", f"kBackupSpeed = {back}"))
        if broken:
            text = text.replace("ros::init(", "ros::init((", 1)
        src.write_text(text)
        name = "C++ Crew" if not broken else "Broken Build"
        (folder / "submission.yaml").write_text(f"team: {name}\nkind: ros1\nnode: contest_node\n")
    fwd, turn, back = speeds(ROS_SIGNATURES["rospy_team"])
    folder = root / "rospy_team"
    (folder / "scripts").mkdir(parents=True)
    (folder / "package.xml").write_text(textwrap.dedent("""\
        <?xml version="1.0"?>
        <package format="2">
          <name>scout</name><version>0.1.0</version><description>scout</description>
          <maintainer email="t@example.com">T</maintainer><license>MIT</license>
          <buildtool_depend>catkin</buildtool_depend><exec_depend>rospy</exec_depend>
          <exec_depend>kobuki_msgs</exec_depend>
        </package>
        """))
    (folder / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.0.2)\nproject(scout)\n"
        "find_package(catkin REQUIRED COMPONENTS rospy)\ncatkin_package()\n")
    script = folder / "scripts" / "scout.py"
    script.write_text(textwrap.dedent(f"""\
        #!/usr/bin/env python3
        import math

        import rospy
        from geometry_msgs.msg import Twist
        from kobuki_msgs.msg import BumperEvent
        from sensor_msgs.msg import LaserScan

        state = {{"front": math.inf, "until": -1.0}}


        def on_scan(msg):
            mid = len(msg.ranges) // 2
            near = [r for r in msg.ranges[mid - 60:mid + 60] if not math.isnan(r)]
            state["front"] = min(near) if near else math.inf


        def on_bump(msg):
            if msg.state == BumperEvent.PRESSED:
                state["until"] = rospy.get_time() + 1.0


        rospy.init_node("scout")
        rospy.Subscriber("scan", LaserScan, on_scan)
        rospy.Subscriber("mobile_base/events/bumper", BumperEvent, on_bump)
        pub = rospy.Publisher("cmd_vel_mux/input/teleop", Twist, queue_size=1)
        rate = rospy.Rate(10)
        while not rospy.is_shutdown():
            cmd = Twist()
            if rospy.get_time() < state["until"]:
                cmd.linear.x = {back}
            elif state["front"] < 0.8:
                cmd.angular.z = {turn}
            else:
                cmd.linear.x = {fwd}
            pub.publish(cmd)
            try:
                rate.sleep()
            except rospy.ROSInterruptException:
                break
        """))
    script.chmod(0o755)
    (folder / "submission.yaml").write_text("team: Rospy Rovers\nkind: ros1\nnode: scout.py\n")
    for slug, team in (("rclpy_team", "Rclpy Racers"), ("rclpy_walls", "Wall Huggers")):
        fwd, turn, back = speeds(ROS_SIGNATURES[slug])
        folder = root / slug
        folder.mkdir()
        text = (RCLPY_SOURCE.read_text().replace("cmd.linear.x = -0.1", f"cmd.linear.x = {back}")
                .replace("cmd.angular.z = 0.5", f"cmd.angular.z = {turn}"))
        (folder / "node.py").write_text(text)
        (folder / "submission.yaml").write_text(
            f"team: {team}\nkind: ros2\ncommand: python3 node.py --ros-args -p "
            f"use_sim_time:=true -p duration:=1.0e9 -p speed:={fwd}\n")


def write_worlds(folder: Path) -> None:
    folder.mkdir(parents=True)
    for k, family in enumerate(FAMILIES):
        world = generate_arena(7000 + k, family)
        (folder / f"hidden-{k}-{family}.yaml").write_text(
            yaml.safe_dump(world_to_dict(world), sort_keys=False))


def crosstalk(out: Path, rows: list[dict]) -> tuple[int, int]:
    """(runs with a command not of their own team's, ROS runs checked)."""
    bad = checked = 0
    slugs = {v: k for k, v in ROS_SIGNATURES.items()}
    for row in rows:
        k = ROS_SIGNATURES.get(row["slug"])
        traj = out / row.get("run", "") / "trajectory.csv"
        if k is None or not traj.is_file():
            continue
        own = {0.0, *(round(v, 4) for v in speeds(k))}
        with traj.open() as f:
            seen = {round(float(r[c]), 4) for r in csv.DictReader(f)
                    for c in ("cmd_linear", "cmd_angular")}
        checked += 1
        foreign = seen - own
        if foreign:
            bad += 1
            print(f"  crosstalk in {row['team']} on {row['world']}: {sorted(foreign)} "
                  f"(other teams: {[slugs.get(j) for j in slugs]})")
    return bad, checked


def overhead(out: Path, worlds: Path, pairs: int) -> list[tuple[float, float]]:
    """(plain run s, grade job s) for the frontier team on the first worlds, seed 0, one
    at a time: the plain run is ``turtlescout run --controller explorer:Explorer``."""
    from dataclasses import replace

    from turtlescout.grade.jobs import GradeJob

    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    jobs: list[tuple[GradeJob, Path]] = []
    for row in rows:
        if row["slug"] == "frontier_team" and row["seed"] == 0 and len(jobs) < pairs:
            world = next(p for p in worlds.iterdir() if p.name in row["world"])
            arena = world_file_arenas([str(world)])[0]
            job = GradeJob(row["team"], "frontier_team", "python", "overhead", arena, 0,
                           row["contest"], row["time_limit_s"], sys.executable,
                           ("run", "--sandbox", "auto", "--controller", "explorer:Explorer"),
                           str(out.parent / "class" / "frontier_team"), (), 3600.0,
                           str(out.parent / "overhead"))
            jobs.append((job, world))
    found = []
    for job, world in jobs:
        started = time.monotonic()
        subprocess.run([sys.executable, "-c", CLI, "run", "--quiet", "--governor", "off",
                        "--controller", "explorer:Explorer", "--world", str(world),
                        "--time-limit", f"{job.time_limit_s:g}", "--out",
                        str(out.parent / "plain" / job.name)],
                       cwd=job.cwd, check=True, stdout=subprocess.DEVNULL)
        plain = time.monotonic() - started
        started = time.monotonic()
        row = replace(job).run()
        graded = time.monotonic() - started
        assert row["status"] == "ok", row
        found.append((plain, graded))
    return found


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time-limit", type=float, default=None,
                        help="sim s per run (default: the contest's, 900)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--overhead-pairs", type=int, default=3)
    args = parser.parse_args()
    if not os.environ.get("TURTLESCOUT_ROS2_PYTHON"):
        sys.exit("set TURTLESCOUT_ROS2_PYTHON to a ROS 2 venv's python")
    base = args.out or Path(tempfile.mkdtemp(prefix="grade-class-"))
    if base.exists() and any(base.iterdir()):
        sys.exit(f"{base}: not empty")
    write_class(base / "class")
    write_worlds(base / "worlds")
    arenas = world_file_arenas([str(base / "worlds")])
    out = base / "out"
    started = time.monotonic()
    last = [0.0]

    def progress(done: int, total: int, what: str) -> None:
        if time.monotonic() - last[0] > 30 or done == total:
            last[0] = time.monotonic()
            print(f"  [{time.monotonic() - started:6.0f} s] {done}/{total} {what}", flush=True)

    result = grade_class(base / "class", out, arenas, seeds=(0, 1), time_limit_s=args.time_limit,
                         workers=args.workers, hide=[base / "worlds"], progress=progress)
    wall = time.monotonic() - started
    rows = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    print(f"\nclass of {len(result.standings)} submissions, {len(arenas)} worlds x 2 seeds, "
          f"{args.workers} workers: {len(rows)} runs in {wall:.0f} s wall "
          f"({wall / max(len(rows), 1):.1f} s per run)")
    for rank, team in enumerate(result.standings, 1):
        print(f"{rank:3d}. {team.team:16s} {team.kind:6s} score {team.score:6.2f}  {team.status}"
              + (f": {team.reason}" if team.reason else ""))
    failures = [r for r in rows if r["status"] != "ok"]
    blank = [r for r in failures if not r.get("reason")]
    builds = [t for t in result.standings if not t.runs]
    print(f"failed runs: {len(failures)}, with a blank reason: {len(blank)}; failed builds: "
          f"{len(builds)}, with a blank reason: {sum(not t.reason for t in builds)}")
    for r in failures[:3]:
        print(f"  {r['team']} on {r['world']} seed {r['seed']}: {r['status']}: {r['reason']}")
    cheat = next(r for r in rows if r["slug"] == "cheaters")
    print("the cheater's attempts (its stderr):")
    for line in cheat.get("stderr_tail", "").splitlines():
        if line.startswith("cheat:"):
            print(f"  {line[:150]}")
    print(f"the cheater's speed violation: {cheat.get('speed_violation_s')} s in its first run")
    bad, checked = crosstalk(out, rows)
    print(f"crosstalk: {bad} of {checked} ROS runs held a command of another team")
    listing = subprocess.run(["ps", "-eo", "pid,ppid,stat,cmd"], capture_output=True,
                             text=True).stdout.splitlines()[1:]
    left = [line for line in listing if int(line.split()[0]) != os.getpid() and any(
        w in line for w in ("rosmaster", "contest_node", "node.py", "scout.py", "bwrap",
                            "rosrun", str(base)))]
    print(f"processes left behind: {len(left)}" + "".join(f"\n  {x}" for x in left))
    pairs = overhead(out, base / "worlds", args.overhead_pairs)
    extra = [g - p for p, g in pairs]
    print("per-job overhead over a plain run (frontier team, seed 0, one at a time): "
          + ", ".join(f"{p:.1f} s -> {g:.1f} s" for p, g in pairs)
          + f"; median +{statistics.median(extra):.2f} s "
            f"({statistics.median(g / p for p, g in pairs):.3f}x)")
    print(f"leaderboard: {out / 'leaderboard.html'}")


if __name__ == "__main__":
    main()
