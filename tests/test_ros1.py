"""The ROS 1 bridge for real: a private master, ``turtlescout ros sim`` in one process
and a team's node (rospy, or C++ built with catkin) or ``ros drive`` in another."""

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from ros_fixtures import drive_against_sim

TESTS = Path(__file__).parent
ROSPY_NODE = TESTS / "ros_nodes" / "rospy_node.py"


@pytest.fixture
def ros(ros1_env, rospy_available):
    """``ros(*args, timeout=...)`` runs ``turtlescout ARGS`` on the private master."""
    env = {**os.environ, **ros1_env}

    def run(*args, timeout=240, env=env):
        return subprocess.run([sys.executable, "-m", "turtlescout.cli", *map(str, args)],
                              env=env, capture_output=True, text=True, timeout=timeout)

    run.env = env
    return run


def _metrics(out: Path) -> dict:
    return json.loads((out / "metrics.json").read_text())


def test_rospy_node_drives_the_sim_and_feels_the_bumper(ros, brick_world, tmp_path, outputs):
    out = tmp_path / "run"
    done = ros("ros", "sim", "--world", brick_world, "--time-limit", 60, "--rate", "max",
               "--out", out, "--quiet", "--", sys.executable, ROSPY_NODE,
               "_duration:=70", "_speed:=0.3")
    assert done.returncode == 0, done.stderr
    assert "BUMPER 1 1" in done.stderr  # the bumper reached the node (its prints: stderr)
    m = outputs(out)
    assert m["status"] == "completed" and m["sim_time_s"] == pytest.approx(60, abs=0.2)
    assert m["path_length_m"] > 1.0  # the referee saw the node's motion
    assert m["invisible_bumps"] >= 1
    assert m["max_speed_mps"] > 0.26  # 0.3 m/s as written: no governor unless asked
    assert m["controller"].startswith("ros1 node")


SHOW_HOST = """import socket, sys
try:
    socket.create_connection(("127.0.0.1", int(sys.argv[1])), 5)
    print("HOST reached", file=sys.stderr)
except OSError as exc:
    print("HOST", exc.strerror, file=sys.stderr)
"""


def test_sandboxed_nodes_have_graphs_of_their_own(rospy_available, contained, brick_world,
                                                  tmp_path):
    # No master on the host, and two contests at once: each node's master is its own,
    # at the same port inside its own network, and it reaches nothing of the host's.
    env = {**os.environ, "ROS_MASTER_URI": "http://127.0.0.1:9"}
    with socket.socket() as host:
        host.bind(("127.0.0.1", 0))
        host.listen()
        port = host.getsockname()[1]
        runs = {}
        for speed in (0.3, 0.12):
            out = tmp_path / f"run-{speed}"
            node = ["/bin/sh", "-c", f'{sys.executable} -c "$0" {port} && exec "$@"',
                    SHOW_HOST, sys.executable, ROSPY_NODE, "_duration:=40", f"_speed:={speed}"]
            runs[out] = subprocess.Popen(
                [sys.executable, "-m", "turtlescout.cli", "ros", "sim", "--world", brick_world,
                 "--time-limit", "30", "--rate", "max", "--out", out, "--quiet",
                 "--sandbox", "require", "--", *node],
                env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        done = {out: (proc.wait(240), proc.communicate()[1]) for out, proc in runs.items()}
        host.setblocking(False)
        with pytest.raises(BlockingIOError):
            host.accept()  # nobody came
    for out, (code, err) in done.items():
        assert code == 0, err
        assert "HOST Connection refused" in err
        m = _metrics(out)
        assert m["status"] == "completed" and m["path_length_m"] > 1.0
    fast, slow = (_metrics(out)["max_speed_mps"] for out in done)
    assert fast > 0.26 and 0.1 < slow < 0.14  # each robot moved at its own node's speed


def test_catkin_built_cpp_node_drives_the_sim(ros, contest_node, brick_world, tmp_path,
                                             outputs):
    out = tmp_path / "run"
    _, built = contest_node
    done = ros("ros", "sim", "--world", brick_world, "--time-limit", 60, "--rate", "max",
               "--out", out, "--quiet", "--", built.executable, "_duration:=70",
               env={**ros.env, **built.env})
    assert done.returncode == 0, done.stderr
    assert "BUMPER 1 1" in done.stderr and "SCAN 50" in done.stderr
    m = outputs(out)
    assert m["status"] == "completed" and m["sim_time_s"] == pytest.approx(60, abs=0.2)
    assert m["path_length_m"] > 1.0 and m["invisible_bumps"] >= 1
    assert m["max_speed_mps"] > 0.15  # the node's 0.2 m/s, no governor


def test_governor_holds_the_node_only_when_asked(ros, brick_world, tmp_path):
    out = tmp_path / "run"
    done = ros("ros", "sim", "--world", brick_world, "--time-limit", 20, "--rate", "max",
               "--governor", "strict", "--out", out, "--quiet", "--", sys.executable,
               ROSPY_NODE, "_duration:=30", "_speed:=0.3")
    assert done.returncode == 0, done.stderr
    m = _metrics(out)
    assert 0.05 < m["max_speed_mps"] <= 0.11  # strict: 0.1 m/s
    assert m["governor"] == "strict"


def test_ros_drive_explores_against_ros_sim(ros):
    m, drive_err = drive_against_sim("1", ros.env)
    assert m["sim_time_s"] == pytest.approx(120, abs=0.2)
    assert m["coverage"] > 0.5  # it explored: the start sees ~10% of the arena
    assert "went away" in drive_err


def test_a_node_that_dies_still_gets_its_outputs(ros, brick_world, tmp_path, outputs):
    out = tmp_path / "run"
    done = ros("ros", "sim", "--world", brick_world, "--time-limit", 60, "--rate", "max",
               "--out", out, "--quiet", "--", sys.executable, ROSPY_NODE,
               "_duration:=70", "_crash_after:=5")
    assert done.returncode == 2
    m = outputs(out)
    assert m["status"] == "controller-error"
    assert 4 < m["sim_time_s"] < 10
    lines = [line for line in done.stderr.splitlines() if "error" in line]
    assert len(lines) == 1 and "exited with code 3" in lines[0]


def test_ctrl_c_writes_the_outputs_and_exits_130(ros, tmp_path, outputs):
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "turtlescout.cli", "ros", "sim", "--arena-seed", "0",
         "--time-limit", "300", "--out", str(out), "--quiet"],
        env=ros.env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    node = subprocess.Popen([sys.executable, str(ROSPY_NODE), "_duration:=400"],
                            env=ros.env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        buf = ""
        while "contest starts" not in buf and time.monotonic() < deadline:
            buf += proc.stderr.readline()
        time.sleep(2.0)  # real time (--rate 1): two seconds of contest
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        node.kill()
        proc.kill()
    assert proc.returncode == 130, buf + err
    m = outputs(out)
    assert m["status"] == "interrupted" and 1.0 < m["sim_time_s"] < 20


def test_no_master_is_one_line_and_exit_2(rospy_available, tmp_path):
    env = {**os.environ, "ROS_MASTER_URI": "http://127.0.0.1:9"}  # nothing listens there
    done = subprocess.run([sys.executable, "-m", "turtlescout.cli", "ros", "sim",
                           "--out", str(tmp_path / "run"), "--quiet"],
                          env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "turtlescout: error: no ROS master at http://127.0.0.1:9: start one with 'roscore' "
        "(or set ROS_MASTER_URI)"]


def test_kobuki_msgs_command_writes_the_package(tmp_path):
    done = subprocess.run([sys.executable, "-m", "turtlescout.cli", "ros", "kobuki-msgs",
                           str(tmp_path / "src")], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "src" / "kobuki_msgs" / "msg" / "BumperEvent.msg").is_file()
    assert (tmp_path / "src" / "kobuki_msgs" / "package.xml").is_file()


def test_faketime_runs_a_nodes_wall_clock_at_the_rate():
    from turtlescout.errors import InputError
    from turtlescout.ros.sim_node import faketime_env

    try:
        env = faketime_env(10.0)
    except InputError as exc:
        from ros_fixtures import skip_or_fail

        skip_or_fail(str(exc))
    code = "import time; a = time.monotonic(); time.sleep(5.0); print(time.monotonic() - a)"
    started = time.monotonic()
    done = subprocess.run(["/bin/sh", "-c", f"exec {sys.executable} -c '{code}'"], env=env,
                          capture_output=True, text=True, timeout=60)
    real = time.monotonic() - started
    assert done.returncode == 0, done.stderr
    assert float(done.stdout) >= 5.0  # five seconds on the node's own clock...
    assert real < 4.0  # ...took about half a second of real time, never five


def test_no_ros_installed_is_one_line_saying_what_to_install(monkeypatch, tmp_path, capsys):
    from turtlescout.cli import main

    monkeypatch.setitem(sys.modules, "rospy", None)  # as on a machine without ROS 1
    assert main(["ros", "sim", "--out", str(tmp_path / "run"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "apt-get install python3-rospy" in err[0]
    assert not (tmp_path / "run").exists()


# --- a team's package on a kobuki_msgs underlay, as the README builds it ------------


def test_node_built_on_a_kobuki_msgs_underlay_runs_with_rosrun(ros, underlay_node, brick_world,
                                                              tmp_path, outputs):
    root, built = underlay_node
    # The overlay holds the node only; kobuki_msgs comes from the underlay's install space.
    assert not (root / "catkin_ws" / "src" / "kobuki_msgs").exists()
    assert "add_dependencies" not in (
        root / "catkin_ws" / "src" / "contest_node" / "CMakeLists.txt").read_text()
    assert (root / "kobuki_ws" / "install" / "include" / "kobuki_msgs" / "BumperEvent.h").is_file()
    assert not (root / "catkin_ws" / "devel" / "include" / "kobuki_msgs").exists()
    # devel/setup.bash chains the underlay: both workspaces are on the paths.
    assert built.env["ROS_PACKAGE_PATH"].split(os.pathsep)[:2] == [
        str(root / "catkin_ws" / "src"), str(root / "kobuki_ws" / "install" / "share")]
    assert built.env["CMAKE_PREFIX_PATH"].split(os.pathsep)[:2] == [
        str(root / "catkin_ws" / "devel"), str(root / "kobuki_ws" / "install")]

    out = tmp_path / "run"
    done = ros("ros", "sim", "--world", brick_world, "--time-limit", 30, "--rate", "max",
               "--out", out, "--quiet", "--", "rosrun", "contest_node", "contest_node",
               "_duration:=40", env={**ros.env, **built.env})
    assert done.returncode == 0, done.stderr
    assert "BUMPER 1 1" in done.stderr, done.stdout + done.stderr
    m = outputs(out)
    assert m["status"] == "completed" and m["sim_time_s"] == pytest.approx(30, abs=0.2)
    assert m["path_length_m"] > 0.5
