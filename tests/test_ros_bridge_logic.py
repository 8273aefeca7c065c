"""The bridge's logic without ROS: the sim side and the drive side on an in-memory graph."""

import threading
import time
from dataclasses import replace

import numpy as np
import pytest
from factories import ROBOT, RULES, laser_scan

from turtlescout.descriptions.turtlebot4 import TURTLEBOT4
from turtlescout.errors import InputError
from turtlescout.geometry import Pose2D
from turtlescout.msgs import (
    Bumper,
    BumperEvent,
    BumperState,
    BumperStates,
    HazardDetection,
    HazardType,
    LaserScan,
    Observation,
    OccupancyGrid,
    Odometry,
    Twist,
)
from turtlescout.robot.controllers.base import ControllerInfo
from turtlescout.robot.mapping.base import make_mapper
from turtlescout.robot.stack import RobotStack
from turtlescout.ros.drive_node import DriveNode
from turtlescout.ros.sim_node import NodeFailed, RosNodeController
from turtlescout.ros.topics import TOPICS, topics_for
from turtlescout.ros.transport import HazardVector
from turtlescout.rulebook import DEFAULT_CONTEST, MIE443_2026


def info_for(time_limit_s: float) -> ControllerInfo:
    """The 2021 contest's info, ``time_limit_s`` long."""
    return ControllerInfo(0, replace(DEFAULT_CONTEST.rules, time_limit_s=time_limit_s),
                          DEFAULT_CONTEST.robot)


class MemoryGraph:
    """A RosGraph in memory: what was published, and a hand to deliver messages."""

    def __init__(self):
        self.published: list[tuple[str, object]] = []
        self.callbacks: dict[str, list] = {}
        self.kinds: dict[str, tuple[str, bool]] = {}  # topic: (kind, best effort)
        self.on_publish = None  # called as on_publish(topic, value), e.g. a fake node
        self.types: dict[str, tuple[str, ...]] = {}  # topic: other nodes' other types

    def advertise(self, topic, kind, latch=False, best_effort=False):
        self.kinds[topic] = (kind, best_effort)

        def publish(value):
            self.published.append((topic, value))
            if self.on_publish:
                self.on_publish(topic, value)
        return publish

    def subscribe(self, topic, kind, callback):
        self.kinds[topic] = (kind, False)
        self.callbacks.setdefault(topic, []).append(callback)

    def deliver(self, topic, value):
        for callback in self.callbacks.get(topic, []):
            callback(value)

    def peers(self, topic):
        return 1

    def other_types(self, topic):
        return self.types.get(topic, ())

    def ok(self):
        return True

    def close(self):
        pass

    def topics(self):
        return [topic for topic, _ in self.published]


def scan(stamp, front=3.0):
    return laser_scan(front, stamp)


def observation(t, events=(), new_scan=True):
    return Observation(t, scan(t if new_scan else 0.0), BumperStates(events=tuple(events)),
                       Odometry(t, 0.1 * t, 0.0, 0.0))


def sim_controller(graph, **kw):
    controller = RosNodeController(graph, TOPICS["1"], announce=lambda line: None, **kw)
    controller.reset(info_for(60.0))
    return controller


def test_each_step_publishes_the_robot_and_answers_with_the_nodes_command():
    graph = MemoryGraph()
    controller = sim_controller(graph)
    press = BumperEvent(0.1, Bumper.CENTER, BumperState.PRESSED)
    assert controller.step(observation(0.0)) == Twist()  # no command yet: stand still
    graph.deliver("/cmd_vel_mux/input/teleop", Twist(0.2, 0.1))
    graph.published.clear()
    assert controller.step(observation(0.1, [press])) == Twist(0.2, 0.1)
    assert graph.topics() == ["/odom", "/tf", "/mobile_base/events/bumper", "/scan", "/clock"]
    assert dict(graph.published)["/clock"] == 0.1
    assert dict(graph.published)["/mobile_base/events/bumper"] == press
    frames = [(t.parent, t.child) for t in dict(graph.published)["/tf"]]
    assert frames == [("odom", "base_footprint"), ("base_footprint", "base_link"),
                      ("base_link", "camera_depth_frame")]


def test_a_repeated_scan_is_not_published_again():
    graph = MemoryGraph()
    controller = sim_controller(graph)
    controller.step(observation(0.0))
    controller.step(Observation(0.1, scan(0.0), BumperStates(), Odometry(0.1, 0, 0, 0)))
    assert graph.topics().count("/scan") == 1  # the same scan again is not news


def test_the_kobuki_stops_0_6_s_after_the_last_command():
    graph = MemoryGraph()
    controller = sim_controller(graph)
    controller.step(observation(0.0))
    graph.deliver("/mobile_base/commands/velocity", Twist(0.2, 0.0))  # the other input
    assert controller.step(observation(0.5)) == Twist(0.2, 0.0)
    assert controller.step(observation(0.5 + ROBOT.base.cmd_timeout_s + 0.05)) == Twist()


def test_lockstep_waits_for_the_nodes_answer_to_the_scan():
    graph = MemoryGraph()
    controller = sim_controller(graph, lockstep=True)

    def node(topic, value):  # answers each /scan from another thread, a little later
        if topic == "/scan":
            threading.Timer(0.02, graph.deliver,
                            ("/cmd_vel_mux/input/teleop", Twist(value.stamp, 0.0))).start()

    graph.on_publish = node
    for k in range(5):
        t = 0.1 * k
        assert controller.step(observation(t)) == Twist(t, 0.0)  # the answer to this scan
    assert len(controller.latencies_s) == 5 and min(controller.latencies_s) > 0


class ExitedNode:
    def __init__(self, code):
        self.code = code

    def exit_code(self):
        return self.code

    def describe(self):
        return "./contest1"

    def limit_hit(self):
        return None


def test_a_node_that_fails_ends_the_run_and_one_that_finishes_leaves_the_robot_standing():
    graph = MemoryGraph()
    controller = sim_controller(graph)
    controller.node = ExitedNode(3)
    with pytest.raises(NodeFailed, match=r"\./contest1\) exited with code 3"):
        controller.step(observation(0.0))
    controller = sim_controller(graph)
    graph.deliver("/cmd_vel_mux/input/teleop", Twist(0.2, 0.0))
    controller.node = ExitedNode(0)
    assert controller.step(observation(0.1)) == Twist()
    assert controller.state == "node-finished"


def test_a_node_that_never_joins_is_an_error():
    class Nobody(MemoryGraph):
        def peers(self, topic):
            return 0

    controller = RosNodeController(Nobody(), TOPICS["1"], wait_for_node_s=0.1,
                                   announce=lambda line: None)
    started = time.monotonic()
    with pytest.raises(NodeFailed, match="no node joined"):
        controller.reset(info_for(60.0))
    assert time.monotonic() - started < 10


class Recording:
    """A controller that keeps what it saw and drives forward."""

    def __init__(self):
        self.seen = []

    def reset(self, info):
        pass

    def step(self, obs):
        self.seen.append(obs)
        return Twist(0.5, 0.0)


def drive(time_limit_s=5.0, governor=False):
    graph = MemoryGraph()
    controller = Recording()
    stack = RobotStack(controller, make_mapper("odometry", robot=DEFAULT_CONTEST.robot),
                       info_for(time_limit_s), governor)
    stack.start()
    return graph, controller, DriveNode(graph, TOPICS["1"], stack)


def test_drive_answers_each_scan_through_the_stack():
    graph, controller, _ = drive()
    graph.deliver("/scan", scan(10.0))  # before any odometry: nothing to map against
    assert graph.published == []
    graph.deliver("/odom", Odometry(10.0, 0.0, 0.0, 0.0))
    graph.deliver("/mobile_base/events/bumper",
                  BumperEvent(0.0, Bumper.LEFT, BumperState.PRESSED))
    graph.deliver("/scan", scan(10.1))
    graph.deliver("/scan", scan(10.2))
    assert graph.published == [("/cmd_vel_mux/input/teleop", Twist(0.5, 0.0))] * 2
    first, second = controller.seen
    assert first.time == 0.0 and second.time == pytest.approx(0.1)  # from the first scan
    assert first.bumpers.left and [e.bumper for e in first.bumpers.events] == [Bumper.LEFT]
    assert first.bumpers.events[0].stamp == 10.0  # the robot's time, not the transport's
    assert second.bumpers.left and second.bumpers.events == ()  # still pressed, no news


def test_drive_holds_the_command_to_the_governor_and_stops_at_the_time_limit():
    graph, _, node = drive(time_limit_s=1.0, governor=None)  # None: the default governor
    graph.deliver("/odom", Odometry(0.0, 0.0, 0.0, 0.0))
    graph.deliver("/scan", scan(0.0))
    (_, cmd), = graph.published
    assert 0 < cmd.linear_x <= RULES.max_speed  # 0.5 m/s asked
    graph.deliver("/scan", scan(1.0))
    assert graph.published[-1] == ("/cmd_vel_mux/input/teleop", Twist())
    assert node.finished.is_set()


def test_a_node_sending_nan_is_a_controller_error_with_every_output(tmp_path, outputs):
    from turtlescout import play

    graph = MemoryGraph()
    graph.on_publish = lambda topic, value: (
        topic == "/clock" and value >= 1.0
        and graph.deliver("/cmd_vel_mux/input/teleop", Twist(float("nan"), 0.0)))
    result = play(0, RosNodeController(graph, TOPICS["1"], announce=lambda line: None),
                  "odometry", time_limit_s=5.0, governor="off", out=tmp_path / "run")
    assert result.status == "controller-error"
    assert "non-finite" in result.error
    assert 1.0 <= outputs(tmp_path / "run")["sim_time_s"] < 2.0


# -- the TurtleBot 4 (ROS 2): /hazard_detection and TwistStamped /cmd_vel ---------------------


def tb4_scan(stamp, ranges=3.0):
    spec = TURTLEBOT4.scan
    return LaserScan(stamp, spec.angle_min, spec.angle_max, spec.angle_increment,
                     spec.range_min, spec.range_max, np.full(spec.beams, ranges),
                     frame_id=spec.frame_id)


def bump(t, *zones):
    return tuple(HazardDetection(t, HazardType.BUMP, zone) for zone in zones)


def tb4_info(time_limit_s=60.0):
    return ControllerInfo(0, replace(MIE443_2026.rules, time_limit_s=time_limit_s), TURTLEBOT4)


def test_the_turtlebot_4_is_ros_2_only():
    assert topics_for(TURTLEBOT4, "2").hazards == "/hazard_detection"
    assert topics_for(ROBOT, "2") == TOPICS["2"] and topics_for(ROBOT, "1") == TOPICS["1"]
    with pytest.raises(InputError, match="ROS 2 only") as err:
        topics_for(TURTLEBOT4, "1")
    assert "\n" not in str(err.value)


def test_a_tb4_sim_publishes_hazards_by_zone_and_takes_twist_stamped():
    graph = MemoryGraph()
    controller = RosNodeController(graph, topics_for(TURTLEBOT4, "2"),
                                   announce=lambda line: None)
    controller.reset(tb4_info())
    assert graph.kinds["/hazard_detection"] == ("hazards", True)  # SensorDataQoS
    assert graph.kinds["/scan"] == ("scan", False)  # reliable, as sllidar_ros2 sends it
    assert graph.kinds["/odom"] == ("odom", False)
    assert graph.kinds["/cmd_vel"] == ("twist_stamped", False)
    assert set(graph.callbacks) == {"/cmd_vel"}
    free = Observation(0.0, tb4_scan(0.0), BumperStates(), Odometry(0.0, 0.0, 0.0, 0.0))
    assert controller.step(free) == Twist()
    assert dict(graph.published)["/hazard_detection"] == HazardVector(0.0, ())  # every step
    graph.deliver("/cmd_vel", Twist(0.2, 0.1))
    graph.published.clear()
    pressed = BumperStates(left=True, center=True,
                           events=(BumperEvent(0.1, Bumper.LEFT, BumperState.PRESSED),),
                           hazards=bump(0.1, "bump_front_left", "bump_front_center"))
    assert controller.step(Observation(0.1, tb4_scan(0.1), pressed,
                                       Odometry(0.1, 0.01, 0.0, 0.0))) == Twist(0.2, 0.1)
    assert graph.topics() == ["/odom", "/tf", "/hazard_detection", "/scan", "/clock"]
    published = dict(graph.published)
    hazards = published["/hazard_detection"]
    assert hazards.frame_id == "base_link" and hazards.stamp == 0.1
    assert [(d.type, d.frame_id) for d in hazards.detections] == [
        (HazardType.BUMP, "bump_front_left"), (HazardType.BUMP, "bump_front_center")]
    assert published["/odom"].child_frame_id == "base_link"
    frames = [(t.parent, t.child) for t in published["/tf"]]
    assert frames == [("odom", "base_link"), ("base_link", "rplidar_link")]
    # The TurtleBot 2 on ROS 2 is as it was: kobuki bumper, Twist, reliable scan.
    graph2 = MemoryGraph()
    RosNodeController(graph2, TOPICS["2"], announce=lambda line: None).reset(info_for(60.0))
    assert graph2.kinds["/scan"] == ("scan", False)
    assert graph2.kinds["/events/bumper"] == ("bumper", False)
    assert graph2.kinds["/cmd_vel"] == ("twist", False)


def test_a_slam_map_comes_with_the_mappers_map_to_odom():
    """As slam_toolbox (and slam_gmapping) do: map -> odom puts the odometry's base at
    the mapper's estimate. An odometry-frame map has no such transform."""
    graph = MemoryGraph()
    controller = RosNodeController(graph, topics_for(TURTLEBOT4, "2"),
                                   announce=lambda line: None)
    controller.reset(tb4_info())
    grid = OccupancyGrid(0.0, 0.05, -1.0, -1.0, np.zeros((40, 40), np.int8), "map")
    odom = Odometry(0.0, 1.0, 0.5, 0.3)
    estimate = Pose2D(1.1, 0.4, 0.35)
    controller.step(Observation(0.0, tb4_scan(0.0), BumperStates(), odom, grid, estimate))
    tf = dict(graph.published)["/tf"]
    assert [(t.parent, t.child) for t in tf] == [
        ("map", "odom"), ("odom", "base_link"), ("base_link", "rplidar_link")]
    correction = Pose2D(tf[0].x, tf[0].y, tf[0].yaw)
    placed = correction.compose(Pose2D(odom.x, odom.y, odom.yaw))
    assert placed.as_tuple() == pytest.approx(estimate.as_tuple())
    graph.published.clear()
    controller.step(Observation(0.1, tb4_scan(0.1), BumperStates(), odom,
                                replace(grid, frame_id="odom"), estimate))
    first = dict(graph.published)["/tf"][0]
    assert (first.parent, first.child) == ("odom", "base_link")
    # --no-map: the node's own SLAM sends map -> odom, so turtlescout does not.
    quiet = MemoryGraph()
    own_slam = RosNodeController(quiet, topics_for(TURTLEBOT4, "2"),
                                 announce=lambda line: None, publish_map=False)
    own_slam.reset(tb4_info())
    own_slam.step(Observation(0.0, tb4_scan(0.0), BumperStates(), odom, grid, estimate))
    assert [t.parent for t in dict(quiet.published)["/tf"]] == ["odom", "base_link"]


def test_tb4_drive_reads_hazards_and_publishes_twist_stamped():
    graph = MemoryGraph()
    controller = Recording()
    stack = RobotStack(controller, make_mapper("odometry", robot=TURTLEBOT4), tb4_info(),
                       False)
    stack.start()
    DriveNode(graph, topics_for(TURTLEBOT4, "2"), stack)
    assert graph.kinds["/cmd_vel"] == ("twist_stamped", False)
    assert graph.kinds["/hazard_detection"] == ("hazards", False)
    graph.deliver("/odom", Odometry(5.0, 0.0, 0.0, 0.0))
    graph.deliver("/hazard_detection", HazardVector(5.0, bump(5.0, "bump_right")))
    graph.deliver("/scan", tb4_scan(5.0))
    graph.deliver("/hazard_detection", HazardVector(5.05, bump(5.05, "bump_right")))
    graph.deliver("/scan", tb4_scan(5.1))
    graph.deliver("/hazard_detection", HazardVector(5.15, ()))
    graph.deliver("/scan", tb4_scan(5.2))
    assert graph.published == [("/cmd_vel", Twist(0.5, 0.0))] * 3
    first, second, third = (obs.bumpers for obs in controller.seen)
    assert first.right and not first.left and not first.center
    assert [(e.bumper, e.state) for e in first.events] == [(Bumper.RIGHT, BumperState.PRESSED)]
    assert [h.frame_id for h in first.hazards] == ["bump_right"]
    assert second.right and second.events == ()  # still pressed, no news
    assert not third.any and [(e.bumper, e.state) for e in third.events] == [
        (Bumper.RIGHT, BumperState.RELEASED)]


def test_a_beam_without_a_return_is_published_as_the_robots_driver_says():
    """NaN here; +inf from the TurtleBot 4's lidar driver (REP 117), NaN from the
    Kinect's depthimage_to_laserscan."""
    ranges = np.full(TURTLEBOT4.scan.beams, 3.0)
    ranges[[0, 160]] = np.nan
    graph = MemoryGraph()
    controller = RosNodeController(graph, topics_for(TURTLEBOT4, "2"),
                                   announce=lambda line: None)
    controller.reset(tb4_info())
    controller.step(Observation(0.0, tb4_scan(0.0, ranges), BumperStates(),
                                Odometry(0.0, 0.0, 0.0, 0.0)))
    published = dict(graph.published)["/scan"].ranges
    assert np.isposinf(published[[0, 160]]).all() and (published[1:160] == 3.0).all()
    kinect_ranges = scan(0.0).ranges.copy()
    kinect_ranges[:10] = np.nan
    kinect = replace(scan(0.0), ranges=kinect_ranges)
    graph2 = MemoryGraph()
    controller2 = RosNodeController(graph2, TOPICS["2"], announce=lambda line: None)
    controller2.reset(info_for(60.0))
    controller2.step(Observation(0.0, kinect, BumperStates(), Odometry(0.0, 0.0, 0.0, 0.0)))
    assert np.array_equal(dict(graph2.published)["/scan"].ranges, kinect.ranges,
                          equal_nan=True)


def test_a_node_sending_plain_twist_to_a_tb4_is_told_in_one_line():
    """A Humble-era node publishing Twist on a Jazzy TurtleBot 4's /cmd_vel never moves
    it: the run stops, saying so, rather than play on with a robot standing still."""
    graph = MemoryGraph()
    controller = RosNodeController(graph, topics_for(TURTLEBOT4, "2"),
                                   announce=lambda line: None)
    controller.reset(tb4_info())
    obs = Observation(0.0, tb4_scan(0.0), BumperStates(), Odometry(0.0, 0.0, 0.0, 0.0))
    assert controller.step(obs) == Twist()  # nobody else on /cmd_vel yet: no complaint
    graph.types["/cmd_vel"] = ("geometry_msgs/msg/Twist",)
    controller._next_type_check = 0.0  # (the check runs once a wall second)
    with pytest.raises(NodeFailed) as err:
        controller.step(replace(obs, time=0.1))
    message = str(err.value)
    assert "\n" not in message
    assert "geometry_msgs/msg/Twist on /cmd_vel" in message
    assert "takes geometry_msgs/msg/TwistStamped" in message
    # Once its commands arrive, nothing is asked any more.
    graph.deliver("/cmd_vel", Twist(0.1, 0.0))
    assert controller.step(replace(obs, time=0.2)) == Twist(0.1, 0.0)


@pytest.mark.parametrize(("flags", "contest", "robot"), [
    ((), DEFAULT_CONTEST, DEFAULT_CONTEST.robot),
    (("--contest", "mie443-2026"), MIE443_2026, TURTLEBOT4),
    (("--contest", "mie443-2026", "--robot", "turtlebot2"), MIE443_2026,
     DEFAULT_CONTEST.robot),
], ids=["2021", "2026", "2026-turtlebot2"])
def test_ros_drive_takes_the_rules_and_the_robot_from_contest(monkeypatch, capsys, flags,
                                                              contest, robot):
    import turtlescout.ros.create_msgs as create_msgs
    import turtlescout.ros.drive_node as drive_node
    import turtlescout.ros.graph as ros_graph
    from turtlescout.cli import main

    seen = {}

    class Finished:  # the drive node, done at once: what ros drive built for it
        def __init__(self, graph, topics, stack):
            seen.update(topics=topics, info=stack.info, governor=stack.governor)
            self.finished, self.steps, self.error = threading.Event(), 0, None
            self.finished.set()

        def stop(self):
            pass

    monkeypatch.setattr(drive_node, "DriveNode", Finished)
    monkeypatch.setattr(ros_graph, "connect", lambda generation, name, **kw: MemoryGraph())
    monkeypatch.setattr(create_msgs, "require_create_msgs", lambda: None)  # (not built here)
    assert main(["ros", "drive", "--ros", "2", "--mapper", "odometry", *flags]) == 0
    info = seen["info"]
    assert info.robot == robot and info.rules == contest.rules  # 480 s in 2026, 900 in 2021
    assert info.time_limit_s == contest.rules.time_limit_s
    assert info.control_period_s == contest.rules.control_period_s
    assert seen["governor"].rules == contest.rules  # the speed limits it holds to
    assert seen["governor"].robot == robot
    assert seen["topics"] == topics_for(robot, "2")
    assert "done after 0 steps" in capsys.readouterr().err
