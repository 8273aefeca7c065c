"""`turtlescout run --record X.bag | X.rosbag2`: ROS bags that ROS's own tools read.

The ROS 1 bag is read back with Debian's ROS 1 ``rosbag`` module (python3-rosbag), in
this process if it imports here, else in ``/usr/bin/python3``; without it those tests
skip, unless ``TURTLESCOUT_REQUIRE_ROS=1`` (then they fail). The ROS 2 bag folder is read
with rosbags' reader and the mcap library.
"""

import importlib
import inspect
import json
import math
import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from turtlescout import RunStatus, play
from turtlescout.cli import main
from turtlescout.outputs.rosbag_record import (
    EPOCH_S,
    ROS1,
    ROS2,
    ROS_TYPES,
    RosbagRecorder,
    check_rosbag_path,
    make_typestore,
)
from turtlescout.ros.create_msgs import TF2_MSGS, create_msgs_texts
from turtlescout.world.model import Pose2D, World

TIME_LIMIT = 20.0
STEPS = round(TIME_LIMIT * 10)
ROS_PYTHON = "/usr/bin/python3"
REQUIRE_ROS = os.environ.get("TURTLESCOUT_REQUIRE_ROS") == "1"
# kobuki_msgs/BumperEvent's md5sum, as every generated kobuki_msgs package has it.
KOBUKI_BUMPER_MD5 = "ffe360cd50f14f9251d9844083e72ac5"
ROBOT_CHAIN = ["camera_depth_frame", "base_link", "base_footprint", "odom"]
ROS1_TOPICS = {
    "/clock": "rosgraph_msgs/Clock", "/tf": "tf2_msgs/TFMessage", "/odom": "nav_msgs/Odometry",
    "/scan": "sensor_msgs/LaserScan", "/mobile_base/events/bumper": "kobuki_msgs/BumperEvent",
    "/cmd_vel_mux/input/teleop": "geometry_msgs/Twist", "/map": "nav_msgs/OccupancyGrid",
    "/ground_truth/odom": "nav_msgs/Odometry",
}
ROS2_TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock", "/tf": "tf2_msgs/msg/TFMessage",
    "/odom": "nav_msgs/msg/Odometry", "/scan": "sensor_msgs/msg/LaserScan",
    "/events/bumper": "kobuki_ros_interfaces/msg/BumperEvent",
    "/cmd_vel": "geometry_msgs/msg/Twist", "/map": "nav_msgs/msg/OccupancyGrid",
    "/ground_truth/odom": "nav_msgs/msg/Odometry",
}


# -- reading a ROS 1 bag with ROS 1 itself -------------------------------------------------


def summarize(path: str, reindex: bool = False) -> dict:
    """What the tests check of a ROS 1 bag, read with Debian's rosbag (JSON-able); with
    ``reindex``, first what ``rosbag reindex`` does to a bag without its index.

    Self-contained: it also runs as a script in ``/usr/bin/python3``.
    """
    import math

    import genmsg
    import genmsg.msg_loader
    import rosbag
    import roslib.message

    if reindex:
        with rosbag.Bag(path, "a", allow_unindexed=True) as bag:
            for _ in bag.reindex():
                pass

    s = {"counts": {}, "types": {}, "md5": {}, "latching": {}, "definitions": {},
         "scan": {"frames": [], "meta": [], "beams": [], "nan": 0, "finite_min": math.inf,
                  "finite_max": 0.0, "late": 0},
         "odom": [], "truth_frames": [], "tf_pairs": [], "tf_odd": 0,
         "bumps": [], "bumper_constants": None, "clock": [], "map": [], "cmd_max": 0.0}
    odom_at, tf_at = {}, {}  # stamp (ns): odom -> base_footprint, from /odom and /tf
    with rosbag.Bag(path) as bag:  # raises for a bag without its index
        info = bag.get_type_and_topic_info()
        s["types"] = {t: v.msg_type for t, v in info.topics.items()}
        s["counts"] = {t: v.message_count for t, v in info.topics.items()}
        s["md5"] = dict(info.msg_types)
        s["start"], s["end"] = bag.get_start_time(), bag.get_end_time()
        s["compression"] = bag.get_compression_info().compression
        # rosbag drops the connections of topics without messages (no bump: no bumper)
        for conn in bag._connections.values():
            s["definitions"][conn.topic] = conn.msg_def
            s["latching"][conn.topic] = conn.header.get("latching", b"0").decode()
        for topic, msg, t in bag.read_messages():
            bag_t = t.to_sec()
            if topic == "/scan":
                sc = s["scan"]
                sc["frames"].append(msg.header.frame_id)
                meta = [msg.angle_min, msg.angle_max, msg.angle_increment, msg.range_min,
                        msg.range_max]
                if meta not in sc["meta"]:
                    sc["meta"].append(meta)
                sc["beams"].append(len(msg.ranges))
                finite = [r for r in msg.ranges if math.isfinite(r)]
                sc["nan"] += sum(1 for r in msg.ranges if math.isnan(r))
                sc["finite_min"] = min([sc["finite_min"], *finite])
                sc["finite_max"] = max([sc["finite_max"], *finite])
                sc["late"] += abs(msg.header.stamp.to_sec() - bag_t) > 1e-6
            elif topic == "/odom":
                p = msg.pose.pose.position
                s["odom"].append([msg.header.frame_id, msg.child_frame_id,
                                  len(msg.pose.covariance), msg.pose.covariance[35]])
                odom_at[msg.header.stamp.to_nsec()] = (p.x, p.y)
            elif topic == "/ground_truth/odom":
                pair = [msg.header.frame_id, msg.child_frame_id]
                if pair not in s["truth_frames"]:
                    s["truth_frames"].append(pair)
            elif topic == "/tf":
                pairs = [[tr.header.frame_id, tr.child_frame_id] for tr in msg.transforms]
                if pairs not in s["tf_pairs"]:
                    s["tf_pairs"].append(pairs)
                stamps = {tr.header.stamp.to_nsec() for tr in msg.transforms}
                s["tf_odd"] += len(stamps) != 1
                for tr in msg.transforms:
                    if (tr.header.frame_id, tr.child_frame_id) == ("odom", "base_footprint"):
                        v = tr.transform.translation
                        tf_at[tr.header.stamp.to_nsec()] = (v.x, v.y)
            elif topic == "/mobile_base/events/bumper":
                s["bumps"].append([msg.bumper, msg.state])
                s["bumper_constants"] = [msg.LEFT, msg.CENTER, msg.RIGHT, msg.RELEASED,
                                         msg.PRESSED]
            elif topic == "/clock":
                s["clock"].append(msg.clock.to_sec())
            elif topic == "/map":
                s["map"].append([msg.header.frame_id, msg.info.width * msg.info.height,
                                 len(msg.data), sorted(set(msg.data))])
            elif topic == "/cmd_vel_mux/input/teleop":
                s["cmd_max"] = max(s["cmd_max"], abs(msg.linear.x))
    s["tf_off_odom"] = sum(1 for stamp, xy in tf_at.items()
                           if not math.dist(xy, odom_at.get(stamp, (math.inf, 0.0))) < 1e-9)
    s["tf_off_odom"] += len(set(odom_at) ^ set(tf_at))
    # md5sums as ROS 1 computes them: genmsg from the bag's definition text, and the
    # message classes installed with ROS (kobuki_msgs is not packaged in Debian).
    bumper_def = s["definitions"].get("/mobile_base/events/bumper")
    if bumper_def is not None:
        ctx = genmsg.MsgContext.create_default()
        spec = genmsg.msg_loader.load_msg_from_string(ctx, bumper_def,
                                                      "kobuki_msgs/BumperEvent")
        s["genmsg_bumper_md5"] = genmsg.compute_md5(ctx, spec)
    s["installed_md5"] = {}
    for msg_type in s["md5"]:
        try:
            cls = roslib.message.get_message_class(msg_type)
        except Exception:
            cls = None
        if cls is not None:
            s["installed_md5"][msg_type] = cls._md5sum
    return s


def _ros1_python() -> str | None:
    """An interpreter that imports Debian's rosbag: this one, else /usr/bin/python3."""
    try:
        importlib.import_module("rosbag")
        importlib.import_module("genmsg")
        return sys.executable
    except Exception:
        pass
    if Path(ROS_PYTHON).exists():
        probe = subprocess.run([ROS_PYTHON, "-c", "import rosbag, genmsg"],
                               capture_output=True)
        if probe.returncode == 0:
            return ROS_PYTHON
    return None


@pytest.fixture(scope="session")
def ros1():
    """``ros1(path, reindex=False)``: :func:`summarize` of a ROS 1 bag, by ROS 1's rosbag."""
    python = _ros1_python()
    if python is None:
        reason = ("Debian's ROS 1 rosbag is not importable here nor in /usr/bin/python3 "
                  "(apt install python3-rosbag)")
        if REQUIRE_ROS:
            pytest.fail(f"{reason}, and TURTLESCOUT_REQUIRE_ROS=1")
        pytest.skip(reason)

    def read(path, reindex: bool = False) -> dict:
        if python == sys.executable:
            return json.loads(json.dumps(summarize(str(path), reindex)))
        script = (inspect.getsource(summarize) + "\nimport json\n"
                  + f"print(json.dumps(summarize({str(path)!r}, {reindex!r})))\n")
        done = subprocess.run([python, "-c", script], capture_output=True, text=True,
                              timeout=120)
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout)

    return read


def chain(pairs) -> list[str]:
    """The frames from ``camera_depth_frame`` up to the root of a TFMessage's pairs."""
    parent = {child: par for par, child in pairs}
    frames = ["camera_depth_frame"]
    while frames[-1] in parent and len(frames) < 10:
        frames.append(parent[frames[-1]])
    return frames


# -- recordings ----------------------------------------------------------------------------


@pytest.fixture
def corridor(rooms):
    """A 12 m corridor (its far end beyond the scan's 5 m: NaN beams), a low wall ahead
    that the wanderer bumps into (bumper events)."""
    return World((*rooms.walls(12, 2.5), rooms.box(-4.0, 0.0, 0.2, 0.8, h=0.05)),
                 Pose2D(-5.0, 0.0, 0.0), name="corridor")


def record(world, path: Path, mapper="odometry"):
    result = play(world, "wander", mapper, time_limit_s=TIME_LIMIT,
                  observers=[RosbagRecorder(path)])
    assert result.status is RunStatus.COMPLETED
    return result


def test_ros1_bag_opens_in_rosbag_with_the_turtlebot_topics(corridor, tmp_path, ros1):
    path = tmp_path / "run.bag"
    record(corridor, path)
    s = ros1(path)
    assert s["types"] == ROS1_TOPICS
    assert {ROS_TYPES[ROS1][t].replace("/msg/", "/") for t in s["types"]} == set(
        ROS1_TOPICS.values())
    c = s["counts"]
    for topic in ("/scan", "/odom", "/tf", "/cmd_vel_mux/input/teleop", "/ground_truth/odom"):
        assert c[topic] == STEPS, topic
    assert c["/clock"] == STEPS + 1  # each step, and the end with the final map
    assert c["/map"] == TIME_LIMIT + 1  # once per simulated second, and the final map
    assert s["compression"] == "lz4"  # roslz4 decompresses the chunks

    # Simulated time, offset by EPOCH_S: bag time = header stamps = /clock.
    assert s["start"] == EPOCH_S and EPOCH_S + TIME_LIMIT - 0.2 <= s["end"] <= EPOCH_S + 20
    clock = s["clock"]
    assert clock == sorted(clock) and clock[0] == EPOCH_S
    assert np.allclose(np.diff(clock[:STEPS]), 0.1, atol=1e-6)  # every control step
    assert s["scan"]["late"] == 0

    scan = s["scan"]
    assert set(scan["frames"]) == {"camera_depth_frame"} and set(scan["beams"]) == {640}
    [(amin, amax, inc, rmin, rmax)] = scan["meta"]
    assert math.isclose(amin, -0.5216, abs_tol=1e-6) and math.isclose(amax, 0.5243, abs_tol=1e-6)
    assert math.isclose(amin + 639 * inc, amax, abs_tol=1e-3)
    assert math.isclose(rmin, 0.45, abs_tol=1e-6) and rmax == 5.0
    assert scan["nan"] > 0  # beyond range: NaN, kept (not inf, not dropped)
    assert rmin * 0.99 <= scan["finite_min"] and scan["finite_max"] <= rmax / math.cos(amax)

    assert {(f, child, n) for f, child, n, _ in s["odom"]} == {("odom", "base_footprint", 36)}
    yaw_var = [v for *_, v in s["odom"]]
    assert yaw_var == sorted(yaw_var) and yaw_var[-1] > 0  # the covariance, accumulating
    assert s["truth_frames"] == [["world", "base_footprint"]]
    [pairs] = s["tf_pairs"]  # the odometry mapper: no map -> odom
    assert chain(pairs) == ROBOT_CHAIN
    assert s["tf_odd"] == 0 and s["tf_off_odom"] == 0
    assert {f for f, *_ in s["map"]} == {"odom"}
    assert all(n == m for _, n, m, _ in s["map"]) and set(s["map"][-1][3]) == {-1, 0, 100}
    assert s["latching"]["/map"] == "1" and s["latching"]["/scan"] == "0"
    assert 0 < s["cmd_max"] <= 0.25

    assert s["bumps"] and all(b in (0, 1, 2) and st in (0, 1) for b, st in s["bumps"])
    assert [1, 1] in s["bumps"] and [1, 0] in s["bumps"]  # centre pressed, then released
    assert s["bumper_constants"] == [0, 1, 2, 0, 1]


def test_ros1_md5sums_are_the_real_ones(corridor, tmp_path, ros1):
    path = tmp_path / "run.bag"
    record(corridor, path)
    s = ros1(path)
    assert s["md5"]["kobuki_msgs/BumperEvent"] == KOBUKI_BUMPER_MD5 == s["genmsg_bumper_md5"]
    assert "uint8 PRESSED  = 1" in s["definitions"]["/mobile_base/events/bumper"]
    installed = s["installed_md5"]
    assert {"sensor_msgs/LaserScan", "nav_msgs/Odometry"} <= set(installed)  # ROS 1 has them
    assert all(s["md5"][t] == md5 for t, md5 in installed.items()), (s["md5"], installed)


def test_ros1_bag_of_a_slam_run_chains_map_to_the_camera(tmp_path, ros1):
    path = tmp_path / "gmapping.bag"
    result = play(0, "wander", "gmapping", time_limit_s=5, observers=[RosbagRecorder(path)])
    assert result.status is RunStatus.COMPLETED
    s = ros1(path)
    [pairs] = s["tf_pairs"]
    assert chain(pairs) == [*ROBOT_CHAIN, "map"]
    assert {f for f, *_ in s["map"]} == {"map"}


def test_ros2_bag_is_an_mcap_folder_with_ros2msg_schemas(corridor, tmp_path):
    path = tmp_path / "run.rosbag2"
    record(corridor, path)
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["version"] == 8
    assert meta["relative_file_paths"] == ["run.rosbag2.mcap"]
    assert meta["starting_time"]["nanoseconds_since_epoch"] == EPOCH_S * 10**9
    assert meta["custom_data"]["turtlescout.controller"] == "wander"
    with (path / "run.rosbag2.mcap").open("rb") as f:
        summary = make_reader(f).get_summary()
    assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
    assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}

    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(path) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        counts = {c.topic: c.msgcount for c in reader.connections}
        qos = {c.topic: c.ext.offered_qos_profiles[0].durability.name
               for c in reader.connections}
        for c in reader.connections:  # the bag describes its own types
            if c.msgtype not in store.fielddefs:
                store.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        msgs: dict[str, list] = {t: [] for t in types}
        for c, t, raw in reader.messages():
            msgs[c.topic].append((t, store.deserialize_cdr(raw, c.msgtype)))
    assert types == ROS2_TOPICS == ROS_TYPES[ROS2]
    for topic in ("/scan", "/odom", "/tf", "/cmd_vel", "/ground_truth/odom"):
        assert counts[topic] == STEPS, topic
    assert counts["/clock"] == STEPS + 1 and counts["/map"] == TIME_LIMIT + 1
    assert counts["/events/bumper"] > 0
    assert qos["/map"] == "TRANSIENT_LOCAL" and qos["/scan"] == "VOLATILE"

    scans = [m for _, m in msgs["/scan"]]
    assert {m.header.frame_id for m in scans} == {"camera_depth_frame"}
    assert any(np.isnan(m.ranges).any() for m in scans) and len(scans[0].ranges) == 640
    t0, first = msgs["/scan"][0]
    assert t0 == EPOCH_S * 10**9 and (first.header.stamp.sec, first.header.stamp.nanosec) == (
        EPOCH_S, 0)
    pairs = [(tr.header.frame_id, tr.child_frame_id) for tr in msgs["/tf"][0][1].transforms]
    assert chain(pairs) == ROBOT_CHAIN
    bumps = [(m.bumper, m.state) for _, m in msgs["/events/bumper"]]
    assert (1, 1) in bumps and (1, 0) in bumps
    grid = msgs["/map"][-1][1]
    assert grid.header.frame_id == "odom" and len(grid.data) == grid.info.width * grid.info.height


@pytest.mark.parametrize("name", ["cut.bag", "cut.rosbag2"])
def test_an_interrupted_run_leaves_a_closed_bag(name, tmp_path, interrupted, ros1):
    out, path = tmp_path / "run", tmp_path / name
    code, _, stderr = interrupted("run", "--arena-seed", "0", "--mapper", "odometry",
                                  "--speed", "20", "--out", str(out), "--record", str(path))
    assert code == 130, stderr
    assert "Traceback" not in stderr and "warning" not in stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "interrupted"
    sim_end = EPOCH_S + metrics["sim_time_s"]
    if name.endswith(".bag"):
        s = ros1(path)  # rosbag refuses a bag without its index
        assert s["counts"]["/scan"] > 5 and s["counts"]["/map"] >= 1
        assert s["clock"][-1] <= sim_end + 1e-6
    else:
        with Reader(path) as reader:  # metadata.yaml and the MCAP summary are there
            counts = {c.topic: c.msgcount for c in reader.connections}
            assert reader.end_time <= (sim_end + 0.01) * 1e9
        assert counts["/scan"] > 5 and counts["/map"] >= 1


def test_a_killed_run_leaves_a_bag_that_rosbag_reindex_repairs(tmp_path, ros1):
    path = tmp_path / "killed.bag"
    proc = subprocess.Popen(
        [sys.executable, "-m", "turtlescout.cli", "run", "--mapper", "odometry", "--speed",
         "20", "--out", str(tmp_path / "run"), "--quiet", "--record", str(path)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 90
        while not (path.exists() and path.stat().st_size > 400_000) and proc.poll() is None:
            assert time.monotonic() < deadline, "the bag never grew"
            time.sleep(0.2)  # waiting for chunks on disk, not timing anything
        proc.kill()
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    s = ros1(path, reindex=True)  # what rosbag reindex does: the chunks are all there
    assert s["counts"]["/scan"] > 20 and s["counts"]["/map"] > 2
    assert chain(s["tf_pairs"][0]) == ROBOT_CHAIN


def test_cli_records_a_ros1_bag_and_a_ros2_bag_inside_out(tmp_path, capsys, ros1):
    out, bag = tmp_path / "run", tmp_path / "x.bag"
    assert main(["run", "--arena-seed", "0", "--time-limit", "10", "--record", str(bag),
                 "--out", str(out), "--quiet"]) == 0
    s = ros1(bag)
    assert s["counts"]["/scan"] == 100 and s["counts"]["/map"] == 11
    assert s["types"].items() <= ROS1_TOPICS.items()
    assert chain(s["tf_pairs"][0]) == [*ROBOT_CHAIN, "map"]  # gmapping: its map -> odom
    out2 = tmp_path / "run2"
    folder = out2 / "bag.rosbag2"  # --record inside --out
    assert main(["run", "--arena-seed", "0", "--time-limit", "3", "--record", str(folder),
                 "--out", str(out2), "--quiet"]) == 0
    assert (out2 / "metrics.json").is_file()
    with Reader(folder) as reader:
        assert {c.topic: c.msgcount for c in reader.connections}["/scan"] == 30


@pytest.mark.parametrize(
    ("record", "message"),
    [
        ("nodir/run.bag", "--record: nodir/run.bag: directory nodir does not exist"),
        ("nodir/run.rosbag2", "--record: nodir/run.rosbag2: directory nodir does not exist"),
        ("folder.bag", "--record: folder.bag: is a directory"),
        ("notes", "--record: notes: folder exists and is not a rosbag2 bag"),
        ("file.rosbag2", "--record: file.rosbag2: is a file, not a folder"),
        ("run.bag2", "--record: run.bag2: expected a file name ending in .mcap or .bag"),
    ],
)
def test_a_bad_bag_path_exits_2_with_one_line(record, message, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "folder.bag").mkdir()
    (tmp_path / "notes").mkdir()
    (tmp_path / "notes" / "todo.txt").write_text("keep me\n")
    (tmp_path / "file.rosbag2").write_text("")
    assert main(["run", "--time-limit", "2", "--quiet", "--out", "out",
                 "--record", record]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert (tmp_path / "notes" / "todo.txt").is_file()
    assert not (tmp_path / "out").exists()  # refused before the contest


def test_an_earlier_bag_is_replaced_and_nothing_else_is(tmp_path, corridor):
    bag, folder = tmp_path / "again.bag", tmp_path / "again"
    for _ in range(2):
        play(corridor, "wander", "odometry", time_limit_s=2,
             observers=[RosbagRecorder(bag), RosbagRecorder(folder)])
    with Reader(folder) as reader:
        assert {c.topic: c.msgcount for c in reader.connections}["/scan"] == 20
    assert sorted(p.name for p in folder.iterdir()) == ["again.mcap", "metadata.yaml"]
    lookalike = tmp_path / "lookalike"  # .mcap files, but no rosbag2 metadata.yaml
    lookalike.mkdir()
    (lookalike / "foxglove.mcap").write_bytes(b"\x89MCAP0\r\n")
    with pytest.raises(Exception, match="not a rosbag2 bag"):
        check_rosbag_path(lookalike)
    assert (lookalike / "foxglove.mcap").is_file()


def test_a_failing_writer_switches_itself_off_and_still_closes(tmp_path, corridor, capsys):
    recorder = RosbagRecorder(tmp_path / "broken.rosbag2")
    original = recorder.bag.write

    def write(topic, t, msg):
        if topic == "/map" and t > 1.0:
            raise OSError(28, "No space left on device")
        original(topic, t, msg)

    recorder.bag.write = write
    result = play(corridor, "wander", "odometry", time_limit_s=5, observers=[recorder])
    assert result.status is RunStatus.COMPLETED
    assert "RosbagRecorder.on_step failed (OSError" in capsys.readouterr().err
    with Reader(tmp_path / "broken.rosbag2") as reader:  # closed, with what came before
        assert 0 < {c.topic: c.msgcount for c in reader.connections}["/scan"] < 50


def test_ctrl_c_in_process_keeps_every_step_before_it(tmp_path, corridor, ros1):
    """The writer thread owns the bag: a Ctrl-C on the main thread cuts no message."""
    path = tmp_path / "ctrl-c.bag"
    steps = []

    class CtrlC:
        def on_start(self, config):
            pass

        def on_step(self, frame):
            steps.append(frame.time)
            if len(steps) == 30:
                os.kill(os.getpid(), signal.SIGINT)

        def on_end(self, record):
            pass

    result = play(corridor, "wander", "odometry", time_limit_s=TIME_LIMIT,
                  observers=[RosbagRecorder(path), CtrlC()])
    assert result.status is RunStatus.INTERRUPTED
    s = ros1(path)
    assert s["counts"]["/scan"] == s["counts"]["/tf"] == len(steps) == 30
    assert s["counts"]["/map"] == 3 + 1  # t = 0, 1, 2, and the final map


# -- the TurtleBot 4's messages (ROS 2 only) ---------------------------------------------------

HAZARD_VECTOR, HAZARD = ("irobot_create_msgs/msg/HazardDetectionVector",
                         "irobot_create_msgs/msg/HazardDetection")
# The RIHS01 hashes rcl gives the messages `turtlescout ros build-msgs` builds (checked
# against rcl in tests/ros2/test_create_msgs.py); a real Create 3 on Jazzy has the same.
HAZARD_HASHES = {
    HAZARD_VECTOR: "RIHS01_90913822b0a9155a64b12352ba73b2ca9248d73874ebf7700ed277b2dca57edd",
    HAZARD: "RIHS01_ca2fe36a5bcf9c309e62060716d6ea354ee477686dac2ec089f7c91f2f30d8e6",
}


def _cdr_string(text: str, offset: int) -> tuple[bytes, int]:
    """A CDR string (uint32 length with its NUL, the bytes, NUL) at ``offset``, which is
    4-aligned, and the offset after it."""
    raw = struct.pack("<I", len(text) + 1) + text.encode() + b"\0"
    return raw, offset + len(raw)


def test_a_ros2_typestore_round_trips_a_hazard_detection_vector():
    store = make_typestore(ROS2)
    T = store.types
    HazardDetection = T[HAZARD]
    assert (HazardDetection.BACKUP_LIMIT, HazardDetection.BUMP, HazardDetection.CLIFF,
            HazardDetection.STALL, HazardDetection.WHEEL_DROP,
            HazardDetection.OBJECT_PROXIMITY) == (0, 1, 2, 3, 4, 5)
    assert {name: store.hash_rihs01(name) for name in HAZARD_HASHES} == HAZARD_HASHES

    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    msg = T[HAZARD_VECTOR](
        header=Header(stamp=Time(sec=1_000_000_012, nanosec=5), frame_id="base_link"),
        detections=[HazardDetection(
            header=Header(stamp=Time(sec=1_000_000_012, nanosec=5),
                          frame_id="bump_front_left"),
            type=HazardDetection.BUMP)])
    raw = bytes(store.serialize_cdr(msg, HAZARD_VECTOR))

    # The CDR bytes, little-endian, by hand: what rclpy sends for the same message.
    expected = b"\0\x01\0\0"  # encapsulation: CDR_LE
    body = struct.pack("<iI", 1_000_000_012, 5)
    frame, offset = _cdr_string("base_link", len(body))
    body += frame + b"\0" * (-offset % 4) + struct.pack("<I", 1)  # one detection
    body += struct.pack("<iI", 1_000_000_012, 5)
    frame, offset = _cdr_string("bump_front_left", len(body))
    body += frame + bytes([HazardDetection.BUMP])
    assert raw == expected + body

    back = store.deserialize_cdr(raw, HAZARD_VECTOR)
    assert back.header.frame_id == "base_link" and len(back.detections) == 1
    detection = back.detections[0]
    assert detection.header.frame_id == "bump_front_left"
    assert detection.type == HazardDetection.BUMP
    assert (detection.header.stamp.sec, detection.header.stamp.nanosec) == (1_000_000_012, 5)
    empty = T[HAZARD_VECTOR](header=Header(stamp=Time(sec=0, nanosec=0), frame_id=""),
                             detections=[])
    assert store.deserialize_cdr(store.serialize_cdr(empty, HAZARD_VECTOR),
                                 HAZARD_VECTOR).detections == []


def test_a_ros2_bag_takes_hazards_and_twist_stamped_and_describes_them(tmp_path):
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = make_typestore(ROS2)
    T = store.types
    Header, Time = T["std_msgs/msg/Header"], T["builtin_interfaces/msg/Time"]
    Vector3 = T["geometry_msgs/msg/Vector3"]
    hazard = T[HAZARD_VECTOR](
        header=Header(stamp=Time(sec=7, nanosec=0), frame_id="base_link"),
        detections=[T[HAZARD](header=Header(stamp=Time(sec=7, nanosec=0),
                                            frame_id="bump_front_left"), type=1)])
    twist = T["geometry_msgs/msg/TwistStamped"](
        header=Header(stamp=Time(sec=7, nanosec=0), frame_id="base_link"),
        twist=T["geometry_msgs/msg/Twist"](linear=Vector3(x=0.25, y=0.0, z=0.0),
                                           angular=Vector3(x=0.0, y=0.0, z=-0.5)))
    path = tmp_path / "tb4.rosbag2"
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        for topic, msg in (("/hazard_detection", hazard), ("/cmd_vel", twist)):
            conn = writer.add_connection(topic, msg.__msgtype__, typestore=store)
            writer.write(conn, 7 * 10**9, store.serialize_cdr(msg, msg.__msgtype__))

    fresh = get_typestore(Stores.ROS2_JAZZY)  # knows no irobot_create_msgs
    assert HAZARD_VECTOR not in fresh.fielddefs
    with Reader(path) as reader:
        for c in reader.connections:  # the bag describes its own types
            if c.msgtype not in fresh.fielddefs:
                fresh.register(get_types_from_msg(c.msgdef.data, c.msgtype))
        got = {c.topic: fresh.deserialize_cdr(raw, c.msgtype)
               for c, _, raw in reader.messages()}
    assert got["/hazard_detection"].detections[0].header.frame_id == "bump_front_left"
    assert got["/hazard_detection"].detections[0].type == 1
    assert (got["/cmd_vel"].twist.linear.x, got["/cmd_vel"].twist.angular.z) == (0.25, -0.5)
    assert got["/cmd_vel"].header.frame_id == "base_link"
    assert fresh.hash_rihs01(HAZARD_VECTOR) == HAZARD_HASHES[HAZARD_VECTOR]


def test_hazards_are_ros2_only_and_come_from_the_shipped_texts():
    assert set(create_msgs_texts()) == set(HAZARD_HASHES)
    assert HAZARD_VECTOR not in make_typestore(ROS1).fielddefs
    assert "geometry_msgs/msg/TwistStamped" in make_typestore(ROS2).fielddefs


TF_MESSAGE = "tf2_msgs/msg/TFMessage"


def test_tf_message_comes_from_the_shipped_text_which_is_the_upstream_one():
    text = TF2_MSGS.texts()[TF_MESSAGE]
    assert text == "geometry_msgs/TransformStamped[] transforms\n"
    # ROS 1: Noetic's store lacks tf2_msgs, so the bags' type is the shipped text's, with
    # ROS 1's md5sum (python3-tf2-msgs's TFMessage._md5sum).
    assert make_typestore(ROS1).generate_msgdef(TF_MESSAGE)[1] == \
        "94810edda583a504dfda3829e70d7eec"
    # ROS 2: Jazzy's store has the real tf2_msgs; the shipped text gives the same hash.
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    fresh = get_typestore(Stores.EMPTY)
    fresh.register({name: fields for name, fields in jazzy.fielddefs.items()
                    if not name.startswith("tf2_msgs/")})
    fresh.register(get_types_from_msg(text, TF_MESSAGE))
    assert fresh.hash_rihs01(TF_MESSAGE) == jazzy.hash_rihs01(TF_MESSAGE) \
        == make_typestore(ROS2).hash_rihs01(TF_MESSAGE)


def test_a_tb4_ros2_bag_has_hazard_detection_and_twist_stamped(corridor, tmp_path):
    path = tmp_path / "tb4.rosbag2"
    result = play(corridor, "wander", "odometry", robot="turtlebot4", time_limit_s=TIME_LIMIT,
                  observers=[RosbagRecorder(path)])
    assert result.status is RunStatus.COMPLETED
    store = make_typestore(ROS2)
    with Reader(path) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        reliability = {c.topic: c.ext.offered_qos_profiles[0].reliability.name
                       for c in reader.connections}
        msgs: dict[str, list] = {t: [] for t in types}
        for c, _, raw in reader.messages():
            msgs[c.topic].append(store.deserialize_cdr(raw, c.msgtype))
    assert types["/hazard_detection"] == HAZARD_VECTOR
    assert types["/cmd_vel"] == "geometry_msgs/msg/TwistStamped"
    assert "/events/bumper" not in types  # the Create 3 has no kobuki bumper events
    assert reliability["/hazard_detection"] == "BEST_EFFORT"  # as the Create 3 sends it
    assert reliability["/scan"] == reliability["/odom"] == "RELIABLE"  # as sllidar_ros2
    assert len(msgs["/hazard_detection"]) == STEPS  # every step, empty when nothing is hit
    assert {m.header.frame_id for m in msgs["/hazard_detection"]} == {"base_link"}
    bumps = [d for m in msgs["/hazard_detection"] for d in m.detections]
    assert bumps and {d.type for d in bumps} == {1}  # BUMP: the low wall ahead
    assert {d.header.frame_id for d in bumps} <= {
        "bump_left", "bump_front_left", "bump_front_center", "bump_front_right", "bump_right"}
    assert {m.header.frame_id for m in msgs["/cmd_vel"]} == {"base_link"}
    assert max(m.twist.linear.x for m in msgs["/cmd_vel"]) > 0
    assert {m.child_frame_id for m in msgs["/odom"]} == {"base_link"}
    pairs = [(tr.header.frame_id, tr.child_frame_id) for tr in msgs["/tf"][0].transforms]
    assert pairs == [("odom", "base_link"), ("base_link", "rplidar_link")]
    assert {m.header.frame_id for m in msgs["/scan"]} == {"rplidar_link"}
