"""The shipped kobuki_msgs, a C++ node built against it, and that node talking to rospy.

Checked: the package's files and md5sum, a catkin build of the C++ contest node, and
the node exchanging messages with rospy through :func:`bumper_event_class`.

The first tests need nothing of ROS. The md5 test needs genpy, the build needs
Debian's catkin and roscpp, the interop tests a ROS master and rospy; each skips with
its reason when that is missing, or fails instead under TURTLESCOUT_REQUIRE_ROS=1.
"""

import hashlib
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
import xml.etree.ElementTree as ET
import xmlrpc.client
from pathlib import Path

import pytest
from ros_fixtures import (
    ros1_master,
    ros1_master_unavailable_reason,
    rospy_python,
    rospy_unavailable_reason,
    skip_or_fail,
)

import turtlescout
from turtlescout.errors import InputError
from turtlescout.ros import kobuki

REAL_MD5 = "ffe360cd50f14f9251d9844083e72ac5"
# kobuki_msgs/msg/BumperEvent.msg as upstream has it, comments and all.
UPSTREAM_TEXT = """\
# Provides a bumper event.
# This message is generated whenever a particular bumper is pressed or released.
# Note that, despite bumper field on SensorState messages, state field is not a
# bitmask, but the new state of a single sensor.

# bumper
uint8 LEFT   = 0
uint8 CENTER = 1
uint8 RIGHT  = 2

# state
uint8 RELEASED = 0
uint8 PRESSED  = 1

uint8 bumper
uint8 state
"""


def ros_md5(text):
    """ROS 1's md5sum of a .msg of builtin types: constants then fields, normalised."""
    constants, fields = [], []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if "=" in line:
            decl, value = line.split("=", 1)
            constants.append(f"{' '.join(decl.split())}={value.strip()}")
        else:
            fields.append(" ".join(line.split()))
    return hashlib.md5("\n".join(constants + fields).encode()).hexdigest()


# --- the package's files (no ROS needed) ------------------------------------------

def test_shipped_msg_is_upstream_text_with_the_real_md5():
    assert kobuki.bumper_event_text() == UPSTREAM_TEXT
    assert ros_md5(kobuki.bumper_event_text()) == REAL_MD5 == kobuki.BUMPER_EVENT_MD5


def test_write_package_writes_a_catkin_package_of_bumper_event_only(tmp_path):
    package = kobuki.write_package(tmp_path / "ws" / "src")
    assert package == tmp_path / "ws" / "src" / "kobuki_msgs"
    files = sorted(str(p.relative_to(package)) for p in package.rglob("*") if p.is_file())
    assert files == ["CMakeLists.txt", "msg/BumperEvent.msg", "package.xml"]
    assert (package / "msg" / "BumperEvent.msg").read_text() == UPSTREAM_TEXT
    assert not [p for p in package.parent.iterdir() if p.name != "kobuki_msgs"]  # no staging
    assert oct(package.stat().st_mode & 0o777) == "0o755"

    xml = ET.parse(package / "package.xml").getroot()
    assert xml.findtext("name") == "kobuki_msgs"
    assert "BumperEvent" in xml.findtext("description")
    assert "only" in " ".join(xml.findtext("description").split())
    assert {e.text for e in xml.findall("build_depend")} == {"message_generation", "std_msgs"}
    assert {e.text for e in xml.findall("exec_depend")} == {"message_runtime", "std_msgs"}
    assert xml.findtext("buildtool_depend") == "catkin"
    cmake = (package / "CMakeLists.txt").read_text()
    assert "project(kobuki_msgs)" in cmake
    assert re.search(r"find_package\(catkin REQUIRED COMPONENTS message_generation std_msgs\)",
                     cmake)
    assert "add_message_files(DIRECTORY msg FILES BumperEvent.msg)" in cmake
    assert "generate_messages(DEPENDENCIES std_msgs)" in cmake
    assert "catkin_package(CATKIN_DEPENDS message_runtime std_msgs)" in cmake


def test_write_package_again_is_a_no_op_and_a_changed_copy_is_an_error(tmp_path):
    package = kobuki.write_package(tmp_path)
    assert kobuki.write_package(tmp_path) == package
    msg = package / "msg" / "BumperEvent.msg"
    msg.write_text(UPSTREAM_TEXT.replace("CENTER = 1", "CENTER = 7"))
    with pytest.raises(InputError) as e:
        kobuki.write_package(tmp_path)
    text = str(e.value)
    assert "\n" not in text and str(package) in text and "msg/BumperEvent.msg" in text
    assert "CENTER = 7" in msg.read_text()  # never overwritten


def _one_line_naming(error, path):
    text = str(error.value)
    assert "\n" not in text, text
    assert str(path) in text, text


def test_write_package_onto_a_file_is_an_input_error(tmp_path):
    a_file = tmp_path / "src"
    a_file.write_text("not a folder")
    with pytest.raises(InputError) as e:
        kobuki.write_package(a_file)
    _one_line_naming(e, a_file)
    with pytest.raises(InputError) as e:
        kobuki.write_package(a_file / "below")
    _one_line_naming(e, a_file / "below")

    (tmp_path / "ws").mkdir()
    (tmp_path / "ws" / "kobuki_msgs").write_text("a file where the package goes")
    with pytest.raises(InputError) as e:
        kobuki.write_package(tmp_path / "ws")
    _one_line_naming(e, tmp_path / "ws" / "kobuki_msgs")


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_write_package_into_an_unwritable_place_is_an_input_error():
    # /proc takes no new files, not even from root.
    for place in (Path("/proc"), Path("/proc/turtlescout_kobuki/src")):
        with pytest.raises(InputError) as e:
            kobuki.write_package(place)
        _one_line_naming(e, place)
    assert not Path("/proc/kobuki_msgs").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_write_package_into_a_read_only_folder_is_an_input_error(tmp_path):
    tmp_path.chmod(0o500)
    try:
        with pytest.raises(InputError) as e:
            kobuki.write_package(tmp_path)
        _one_line_naming(e, tmp_path)
    finally:
        tmp_path.chmod(0o700)


# --- the Python class (genpy) -----------------------------------------------------

CLASS_CHECK = r'''
import io, sys
from turtlescout.ros import kobuki

BumperEvent = kobuki.bumper_event_class()
assert BumperEvent is kobuki.bumper_event_class()  # generated once
assert BumperEvent._type == "kobuki_msgs/BumperEvent"
assert BumperEvent._md5sum == sys.argv[1], BumperEvent._md5sum
assert BumperEvent._full_text == kobuki.bumper_event_text()
assert (BumperEvent.LEFT, BumperEvent.CENTER, BumperEvent.RIGHT) == (0, 1, 2)
assert (BumperEvent.RELEASED, BumperEvent.PRESSED) == (0, 1)
assert BumperEvent.__slots__ == ["bumper", "state"]
buf = io.BytesIO()
BumperEvent(bumper=BumperEvent.RIGHT, state=BumperEvent.PRESSED).serialize(buf)
assert buf.getvalue() == b"\x02\x01", buf.getvalue()
back = BumperEvent().deserialize(b"\x01\x00")
assert (back.bumper, back.state) == (1, 0)
print("OK")
'''


def rospy_env(env=None):
    """``env`` (default os.environ) for a process run with :func:`rospy_python`."""
    env = dict(os.environ if env is None else env)
    if rospy_python() != sys.executable:  # Debian's python3: find this turtlescout
        package_parent = str(Path(turtlescout.__file__).resolve().parent.parent)
        env["PYTHONPATH"] = os.pathsep.join(
            p for p in (package_parent, env.get("PYTHONPATH", "")) if p)
    return env


def test_bumper_event_class_has_the_real_md5_and_wire_format():
    reason = rospy_unavailable_reason()
    if reason:
        skip_or_fail(reason)
    proc = subprocess.run([rospy_python(), "-c", CLASS_CHECK, REAL_MD5], env=rospy_env(),
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == "OK", proc.stdout + proc.stderr


def test_bumper_event_class_without_genpy_says_what_to_install(monkeypatch):
    kobuki.bumper_event_class.cache_clear()
    monkeypatch.setitem(sys.modules, "genpy", None)
    monkeypatch.setitem(sys.modules, "genpy.dynamic", None)
    try:
        with pytest.raises(ImportError, match="python3-genpy"):
            kobuki.bumper_event_class()
    finally:
        kobuki.bumper_event_class.cache_clear()


# --- the C++ node, built once with catkin_make ------------------------------------

def test_catkin_builds_the_contest_node_against_the_shipped_kobuki_msgs(contest_node):
    workspace, built = contest_node
    assert built.executable == workspace / "devel" / "lib" / "contest_node" / "contest_node"
    assert os.access(built.executable, os.X_OK)
    # The C++ header gencpp made from the shipped text carries the real md5 ...
    header = (workspace / "devel" / "include" / "kobuki_msgs" / "BumperEvent.h").read_text()
    assert f"0x{REAL_MD5[:16]}ULL" in header and f"0x{REAL_MD5[16:]}ULL" in header
    # ... and so does the statically generated Python module beside it.
    static = (workspace / "devel" / "lib" / "python3" / "dist-packages" / "kobuki_msgs" / "msg"
              / "_BumperEvent.py").read_text()
    assert f'_md5sum = "{REAL_MD5}"' in static
    assert built.env["ROS_PACKAGE_PATH"].split(os.pathsep)[0] == str(workspace / "src")
    assert "ROS_MASTER_URI" not in built.env


# --- the node and rospy on one master ---------------------------------------------

# Publishes scans and bumper events to the node, and records the Twists it sends back.
# Each line on stdout is a word; the last is "TWISTS <json>".
DRIVER = r'''
import json, math, sys, time
import rospy
from geometry_msgs.msg import Twist
from sensor_msgs.msg import LaserScan
from turtlescout.ros.kobuki import bumper_event_class

BumperEvent = bumper_event_class()
rospy.init_node("kobuki_interop_driver")
bumper = rospy.Publisher("/mobile_base/events/bumper", BumperEvent, queue_size=10)
scan = rospy.Publisher("/scan", LaserScan, queue_size=10)
phase = ["wait"]
twists = []
rospy.Subscriber("/cmd_vel_mux/input/teleop", Twist,
                 lambda m: twists.append((phase[0], round(m.linear.x, 3), round(m.angular.z, 3))))

def until(check, seconds):
    deadline = time.monotonic() + seconds
    while not check():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.02)
    return True

connected = until(lambda: bumper.get_num_connections() and scan.get_num_connections()
                  and twists, 30.0)
print("CONNECTED" if connected else "NOT_CONNECTED", flush=True)
if not connected:
    print("TWISTS " + json.dumps(twists), flush=True)
    sys.exit(1)

N = 64
def laser(front):
    msg = LaserScan()
    msg.header.stamp = rospy.Time.now()
    msg.header.frame_id = "camera_depth_frame"
    msg.angle_min, msg.angle_max = -0.5, 0.5
    msg.angle_increment = 1.0 / (N - 1)
    msg.range_min, msg.range_max = 0.45, 10.0
    ranges = []
    for i in range(N):
        angle = msg.angle_min + i * msg.angle_increment
        r = front if abs(angle) < 0.2 else 3.0
        ranges.append(float("nan") if i % 7 == 0 else r)  # a Kinect's holes
    msg.ranges = ranges
    return msg

def scans(name, front, seconds):
    phase[0] = name
    for _ in range(int(seconds * 20)):
        scan.publish(laser(front))
        time.sleep(0.05)

scans("clear", 3.0, 1.5)
scans("near", 0.5, 1.5)
phase[0] = "bump"
bumper.publish(BumperEvent(bumper=BumperEvent.CENTER, state=BumperEvent.PRESSED))
time.sleep(0.05)
bumper.publish(BumperEvent(bumper=BumperEvent.CENTER, state=BumperEvent.RELEASED))
scans("bump", 3.0, 0.8)
scans("after", 3.0, 1.5)
phase[0] = "stop"
print("PUBLISHED", flush=True)
until(lambda: twists[-1][0] == "stop" and twists[-1][1:] == (0.0, 0.0), 15.0)
print("TWISTS " + json.dumps(twists), flush=True)
'''

# Publishes /clock from t=100 s, ten times faster than the wall clock, for 30 s at most.
CLOCK = r'''
import time
import rospy
from rosgraph_msgs.msg import Clock
rospy.init_node("kobuki_clock_driver")
clock = rospy.Publisher("/clock", Clock, queue_size=10)
t0 = time.monotonic()
while time.monotonic() - t0 < 30.0 and not rospy.is_shutdown():
    now = 100.0 + 10.0 * (time.monotonic() - t0)
    clock.publish(Clock(clock=rospy.Time.from_sec(now)))
    time.sleep(0.01)
'''


class Lines:
    """A process's stdout, read on a thread into a list of lines."""

    def __init__(self, proc):
        self.lines = []
        self._thread = threading.Thread(target=self._read, args=(proc.stdout,), daemon=True)
        self._thread.start()

    def _read(self, stream):
        """Collect ``stream``'s lines until it closes."""
        for line in stream:
            self.lines.append(line.rstrip("\n"))

    def wait_for(self, prefix, seconds):
        """The first line starting with ``prefix``, waiting up to ``seconds``; or None."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            for line in self.lines:
                if line.startswith(prefix):
                    return line
            time.sleep(0.05)
        return None

    def text(self):
        """Everything read so far (after giving the reader a moment to finish)."""
        self._thread.join(timeout=5)
        return "\n".join(self.lines)


@pytest.fixture
def ros1(contest_node):
    for reason in (ros1_master_unavailable_reason(), rospy_unavailable_reason()):
        if reason:
            skip_or_fail(reason)
    with ros1_master() as ros_env:
        yield {**os.environ, **contest_node[1].env, **ros_env}


def _start(command, env):
    return subprocess.Popen(command, env=env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)


def _end(proc, seconds=10.0):
    """Wait for ``proc``; interrupt it, then kill it, if it does not end."""
    for sig in (None, signal.SIGINT, signal.SIGKILL):
        if sig is not None and proc.poll() is None:
            proc.send_signal(sig)
        try:
            return proc.wait(timeout=seconds)
        except subprocess.TimeoutExpired:
            continue
    return proc.wait()


def test_cpp_node_and_rospy_exchange_bumper_scan_and_twist(contest_node, ros1):
    node = _start([str(contest_node[1].executable), "_duration:=120"], ros1)
    node_out = Lines(node)
    driver = _start([rospy_python(), "-c", DRIVER], rospy_env(ros1))
    driver_out = Lines(driver)
    try:
        assert driver_out.wait_for("PUBLISHED", 60.0), driver_out.text() + node_out.text()
        node.send_signal(signal.SIGINT)  # the node stops the robot, then exits
        assert _end(node) == 0, node_out.text()
        assert _end(driver, 30.0) == 0, driver_out.text()
    finally:
        _end(node, 1.0)
        _end(driver, 1.0)
    out = node_out.text().splitlines()
    assert "BUMPER 1 1" in out and "BUMPER 1 0" in out, out
    assert out.index("BUMPER 1 1") < out.index("BUMPER 1 0")
    assert "SCAN 50" in out, out
    assert any(line.startswith("STOPPED") for line in out), out

    twists = [tuple(t) for t in json.loads(driver_out.wait_for("TWISTS ", 1.0)[7:])]
    seen = {(p, lx, az) for p, lx, az in twists}
    assert ("clear", 0.2, 0.0) in seen, twists  # forward
    assert ("near", 0.0, 0.5) in seen, twists  # an obstacle ahead: turn left
    assert ("bump", -0.1, 0.0) in seen, twists  # bumped: back up
    assert ("after", 0.2, 0.0) in seen, twists  # and on again after about a second
    backing = [t for t in twists if t[1] < 0]
    assert 5 <= len(backing) <= 15, backing  # ~1 s at 10 Hz
    assert twists[-1] == ("stop", 0.0, 0.0), twists[-5:]  # zero velocity before exiting


def test_cpp_node_stops_after_its_duration_in_sim_time(contest_node, ros1):
    master = xmlrpc.client.ServerProxy(ros1["ROS_MASTER_URI"])
    assert master.setParam("/turtlescout_tests", "/use_sim_time", True)[0] == 1
    started = time.monotonic()
    node = _start([str(contest_node[1].executable), "_duration:=20.0"], ros1)
    node_out = Lines(node)
    clock = None
    try:
        time.sleep(1.0)
        assert node.poll() is None, node_out.text()  # no /clock yet: waits, not done
        clock = _start([rospy_python(), "-c", CLOCK], rospy_env(ros1))
        # 20 s of sim time pass in 2 s of wall time; on the wall clock it would take 20.
        try:
            assert node.wait(timeout=10.0) == 0, node_out.text()
        except subprocess.TimeoutExpired:
            pytest.fail("the node ran on past 20 s of sim time (10 s of wall time):\n"
                        + "\n".join(node_out.lines))
    finally:
        _end(node, 1.0)
        if clock is not None:
            clock.send_signal(signal.SIGINT)
            _end(clock, 5.0)
    assert time.monotonic() - started < 15.0
    print(f"node ran {time.monotonic() - started:.1f} s of wall time")
    assert any(line.startswith("STOPPED") for line in node_out.text().splitlines())
