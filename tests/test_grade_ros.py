"""``turtlescout grade`` on ROS submissions: catkin builds (one that compiles, one that
does not), and four ROS nodes played side by side (two rospy, two rclpy) without
crosstalk: each robot moves only by its own node's commands. One node ignores
SIGINT and SIGTERM and leaves a grandchild; nothing is left when grading ends.

Needs rospy in this Python (the bridge of a ROS 1 run), catkin, the sandbox, and a
ROS 2 venv named by ``TURTLESCOUT_ROS2_PYTHON``; it fails, not skips, under
``TURTLESCOUT_REQUIRE_ROS=1``.
"""

from __future__ import annotations

import csv
import itertools
import json
import math
import os
import shutil
import subprocess
import textwrap
import time
from pathlib import Path

import pytest
from ros_fixtures import rospy_available, skip_or_fail  # noqa: F401  (a fixture)

from turtlescout.cli import main
from turtlescout.grade.catkin import catkin_unavailable_reason

NODE_SOURCE = Path(__file__).resolve().parent / "ros_nodes" / "contest_node"
SIM_S = 10.0
ROSPY_NODE = """\
    #!/usr/bin/env python3
    import rospy
    from geometry_msgs.msg import Twist

    rospy.init_node("mover")
    pub = rospy.Publisher("cmd_vel_mux/input/teleop", Twist, queue_size=1)
    rate = rospy.Rate(10)
    while not rospy.is_shutdown():
        cmd = Twist()
        cmd.linear.x, cmd.angular.z = {linear}, {angular}
        pub.publish(cmd)
        try:
            rate.sleep()
        except rospy.ROSInterruptException:
            break
    """
RCLPY_NODE = """\
    import signal
    import subprocess
    import sys

    import rclpy
    from geometry_msgs.msg import Twist

    rclpy.init()
    node = rclpy.create_node("mover", parameter_overrides=[
        rclpy.parameter.Parameter("use_sim_time", value=True)])
    if {stubborn}:  # ignores SIGINT and SIGTERM, and leaves a grandchild behind
        code = "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); time.sleep(600)"
        subprocess.Popen([sys.executable, "-c", code, "{marker}"], start_new_session=True)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    pub = node.create_publisher(Twist, "/cmd_vel", 10)

    def tick():
        cmd = Twist()
        cmd.linear.x, cmd.angular.z = {linear}, {angular}
        pub.publish(cmd)

    node.create_timer(0.1, tick)
    while True:
        rclpy.spin_once(node, timeout_sec=0.1)
    """


def rospy_package(root: Path, name: str, linear: float, angular: float) -> None:
    folder = root / name
    (folder / "scripts").mkdir(parents=True)
    (folder / "package.xml").write_text(textwrap.dedent(f"""\
        <?xml version="1.0"?>
        <package format="2">
          <name>{name}</name><version>0.1.0</version><description>mover</description>
          <maintainer email="t@example.com">T</maintainer><license>MIT</license>
          <buildtool_depend>catkin</buildtool_depend><exec_depend>rospy</exec_depend>
        </package>
        """))
    (folder / "CMakeLists.txt").write_text(
        f"cmake_minimum_required(VERSION 3.0.2)\nproject({name})\n"
        "find_package(catkin REQUIRED COMPONENTS rospy)\ncatkin_package()\n")
    script = folder / "scripts" / "mover.py"
    script.write_text(textwrap.dedent(ROSPY_NODE).format(linear=linear, angular=angular))
    script.chmod(0o755)
    (folder / "submission.yaml").write_text(f"team: {name}\nkind: ros1\nnode: mover.py\n")


def rclpy_node(root: Path, name: str, linear: float, angular: float, marker: str = "",
               stubborn: bool = False) -> None:
    folder = root / name
    folder.mkdir(parents=True)
    (folder / "node.py").write_text(textwrap.dedent(RCLPY_NODE).format(
        linear=linear, angular=angular, marker=marker, stubborn=stubborn))
    (folder / "submission.yaml").write_text(
        f"team: {name}\nkind: ros2\ncommand: python3 node.py\n")


def motion(run_dir: Path) -> tuple[float, float]:
    """(path length m, total turn rad) of a run's true trajectory."""
    with (run_dir / "trajectory.csv").open() as f:
        rows = [(float(r["true_x"]), float(r["true_y"]), float(r["true_yaw"]))
                for r in csv.DictReader(f)]
    path = sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in itertools.pairwise(rows))
    turn = sum(abs(math.remainder(b[2] - a[2], math.tau)) for a, b in itertools.pairwise(rows))
    return path, turn


@pytest.fixture
def ros_class(tmp_path, rospy_available, contained):  # noqa: F811
    reason = catkin_unavailable_reason()
    if reason:
        skip_or_fail(f"cannot build catkin packages: {reason}")
    if not os.environ.get("TURTLESCOUT_ROS2_PYTHON"):
        skip_or_fail("no ROS 2 here: set TURTLESCOUT_ROS2_PYTHON to a ROS 2 venv's python")
    marker = f"turtlescout-grade-ros-leftover-{os.getpid()}-{time.monotonic_ns()}"
    root = tmp_path / "class"
    rospy_package(root, "forward1", 0.1, 0.0)
    rospy_package(root, "spin1", 0.0, 0.5)
    rclpy_node(root, "forward2", 0.1, 0.0)
    rclpy_node(root, "spin2", 0.0, 0.5, marker, stubborn=True)
    shutil.copytree(NODE_SOURCE, root / "broken")
    source = root / "broken" / "src" / "contest_node.cpp"
    source.write_text(source.read_text().replace("ros::init(", "ros::init((", 1))
    (root / "broken" / "submission.yaml").write_text(
        "team: broken\nkind: ros1\nnode: contest_node\n")
    return root, marker


def test_ros_nodes_side_by_side_without_crosstalk(ros_class, tmp_path):
    root, marker = ros_class
    out = tmp_path / "out"
    assert main(["grade", str(root), "--arena-seeds", "0", "--time-limit", f"{SIM_S:g}",
                 "--workers", "4", "--sandbox", "require", "--out", str(out),
                 "--quiet"]) == 0
    rows = {}
    for line in (out / "results.jsonl").read_text().splitlines():
        row = json.loads(line)
        rows[row["team"]] = row
    assert set(rows) == {"forward1", "spin1", "forward2", "spin2"}
    for team, row in rows.items():
        assert row["status"] == "ok", (team, row.get("reason"), row.get("stderr_tail"))
        path, turn = motion(out / row["run"])
        if team.startswith("forward"):  # 0.1 m/s straight (until it meets a wall): no turn
            assert path > 0.2 and turn < 0.05, (team, path, turn)
        else:  # 0.5 rad/s in place: ~5 rad, no travel
            assert turn > 2.0 and path < 0.05, (team, path, turn)
    # the broken build is its row, with the compiler's error
    with (out / "leaderboard.csv").open(newline="") as f:
        board = {r["team"]: r for r in csv.DictReader(f)}
    assert board["broken"]["status"] == "build-failed"
    assert "error" in board["broken"]["reason"] and "contest_node.cpp" in board["broken"][
        "reason"]
    page = (out / "teams" / "broken.html").read_text()
    assert "Last 50 lines of the build log" in page
    # every process the nodes started is gone, the stubborn node's grandchild too
    left = subprocess.run(["pgrep", "-f", marker], capture_output=True, text=True)
    assert left.stdout.strip() == "", f"left behind: {left.stdout}"
