"""``turtlescout ros``: the simulator as a ROS robot, a controller as a ROS node, the
``kobuki_msgs`` package for a team's catkin workspace, and ``irobot_create_msgs`` and
``tf2_msgs`` built for ROS 2."""

from __future__ import annotations

import sys
import time
from pathlib import Path

from turtlescout.commands.common import (
    DEFAULT_TIME_LIMIT_S,
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    for_flag,
    non_negative_int,
    positive_float,
)
from turtlescout.descriptions import ROBOTS
from turtlescout.errors import InputError
from turtlescout.rulebook import DEFAULT_CONTEST, contest_profile

ROBOT_GONE_S = 2.0  # ros drive ends when the robot's /scan has been gone this long


def register(sub) -> None:
    """Add ``ros sim``, ``ros drive``, ``ros kobuki-msgs`` and ``ros build-msgs`` to ``sub``."""
    from turtlescout.commands.run import add_contest_arguments, add_contest_choice
    from turtlescout.robot.controllers.base import DEFAULT_CONTROLLER
    from turtlescout.robot.mapping.base import DEFAULT_MAPPER

    ros = sub.add_parser("ros", help="the ROS bridge: your ROS node drives the simulated "
                                     "robot, or a controller drives a ROS robot")
    verbs = ros.add_subparsers(dest="ros_command", required=True)

    sim = verbs.add_parser(
        "sim", help="the simulator as a ROS TurtleBot 2 (or 4); a ROS node drives it",
        description="Publishes /scan, /odom, /mobile_base/events/bumper, /tf, /clock and "
                    "/map as the contest's Gazebo does, takes /cmd_vel_mux/input/teleop, "
                    "and scores the run; the TurtleBot 4 (--robot turtlebot4, --ros 2): "
                    "/hazard_detection and TwistStamped /cmd_vel. With '-- COMMAND...' it "
                    "starts the node itself.")
    add_contest_arguments(sim, governor_default="off")
    _add_ros_argument(sim)
    sim.add_argument("--rate", default="1", metavar="R|max",
                     help="sim time per wall time: 1 (default, real time), a factor, or max "
                          "(lockstep with the node's commands, on /clock)")
    sim.add_argument("--no-map", action="store_true",
                     help="do not publish turtlescout's map on /map (run your own SLAM)")
    sim.add_argument("--faketime", action="store_true",
                     help="run the node under libfaketime at --rate, so that its wall "
                          "clock (std::chrono, ros::WallTime) keeps pace with sim time")
    sim.add_argument("--hide", action="append", type=Path, default=[], metavar="PATH",
                     help="also hide this file or folder from the node it starts "
                          "(repeatable; the world file and the run folder always are)")
    sim.add_argument("node", nargs="*", metavar="-- COMMAND",
                     help="the node to start, after --; without it, wait for yours")
    sim.set_defaults(func=cmd_sim, live=False, speed=None)  # no live view: RViz is yours

    drive = verbs.add_parser(
        "drive", help="a turtlescout controller as a ROS node on a robot's topics",
        description="Subscribes /scan, /odom and the bumper events, and publishes the "
                    "controller's governed command on /cmd_vel_mux/input/teleop; the "
                    "contest (--contest) gives the robot, the rules the governor holds "
                    "the command to, the time limit and the mapper.")
    add_contest_choice(drive, robot_help="another robot than the contest's, whose topics to "
                                         "use (turtlebot4: /hazard_detection and "
                                         "TwistStamped /cmd_vel, --ros 2 only)")
    drive.add_argument("--controller", default=DEFAULT_CONTROLLER,
                       help=f"built-in name or module:Class (default {DEFAULT_CONTROLLER})")
    drive.add_argument("--mapper", default=None,
                       help=f"mapper (default: the contest's, {DEFAULT_MAPPER} for both)")
    drive.add_argument("--governor", default="strict", choices=("strict", "scan", "off"),
                       help="speed governor (default strict)")
    drive.add_argument("--seed", type=non_negative_int, default=0, help="run seed (default 0)")
    drive.add_argument("--time-limit", type=positive_float, default=None,
                       metavar="S", help="stop after this many seconds of scan time "
                                         "(default: the contest's, "
                                         f"{DEFAULT_TIME_LIMIT_S:.0f} in "
                                         f"{DEFAULT_CONTEST.name})")
    _add_ros_argument(drive)
    drive.set_defaults(func=cmd_drive)

    kobuki = verbs.add_parser(
        "kobuki-msgs", help="write the kobuki_msgs catkin package (BumperEvent) into DIR")
    kobuki.add_argument("directory", type=Path, metavar="DIR",
                        help="your catkin workspace's src/ folder")
    kobuki.set_defaults(func=cmd_kobuki_msgs)

    build_msgs = verbs.add_parser(
        "build-msgs", help="build the TurtleBot 4's irobot_create_msgs (HazardDetection) and "
                           "tf2_msgs (TFMessage, for /tf) for ROS 2 into this venv (cmake "
                           "and g++, about a minute)",
        description="Generates irobot_create_msgs/msg/HazardDetection and "
                    "HazardDetectionVector, and tf2_msgs/msg/TFMessage, with the rosidl "
                    "wheels of turtlescout[ros2], builds them with cmake and g++, and "
                    "installs them for this Python.")
    build_msgs.add_argument("--prefix", type=Path, metavar="DIR",
                            help="install prefix (default: this venv, where nothing needs "
                                 "setting)")
    build_msgs.set_defaults(func=cmd_build_msgs)


def _add_ros_argument(parser) -> None:
    parser.add_argument("--ros", default="1", choices=("1", "2"),
                        help="ROS generation (default 1: rospy, Noetic-era topics)")


def cmd_sim(args) -> int:
    """Play a contest driven by a ROS node; the exit code is ``run``'s."""
    from turtlescout.api import close_parts, play
    from turtlescout.commands.run import (
        apply_contest,
        check_contest_flags,
        contest_observers,
        progress_bar,
        report_result,
        run_world,
    )
    from turtlescout.outputs.live import Pacer, parse_speed
    from turtlescout.ros.graph import connect
    from turtlescout.ros.sim_node import (
        CONNECT_TIMEOUT_S,
        SIM_NODE_NAME,
        NodeProcess,
        RosNodeController,
        faketime_env,
        node_limits,
    )
    from turtlescout.ros.topics import topics_for
    from turtlescout.sandbox import check_sandbox

    apply_contest(args)
    robot = ROBOTS[args.robot]
    topics = topics_for(robot, args.ros)  # the TurtleBot 4: ROS 2 only, one line
    if topics.hazards is not None:
        from turtlescout.ros.create_msgs import require_create_msgs

        require_create_msgs()  # its /hazard_detection needs them, here and in the sandbox
    world = run_world(args)
    with for_flag("--sandbox"):
        check_sandbox(args.sandbox)
    with for_flag("--rate"):
        rate = parse_speed(args.rate)  # None: max, in lockstep
    env = None
    if args.faketime:
        if not args.node:
            raise InputError("--faketime: only for a node started by ros sim (-- COMMAND)")
        if rate is None:
            raise InputError("--faketime: needs a numeric --rate (max has no fixed pace)")
        env = faketime_env(rate)
    out, mapper = check_contest_flags(args)
    node = graph = None
    try:
        observers = ([Pacer(rate)] if rate is not None else []) + contest_observers(args, out)
        if args.node:  # in the sandbox: its own graph, the world and the run folder hidden
            hidden = [p for p in (args.world, *(args.model_path or ()), out, *args.hide) if p]
            node = NodeProcess(args.node, env, sandbox=args.sandbox, hidden=hidden,
                               limits=node_limits(args.time_limit), ros=args.ros)
        graph = node.graph if node is not None and node.graph is not None else connect(
            args.ros, SIM_NODE_NAME, use_sim_time=True)  # the host's graph
        controller = RosNodeController(
            graph, topics, lockstep=rate is None, publish_map=not args.no_map,
            node=node, wait_for_node_s=CONNECT_TIMEOUT_S if node else None,
            label=f"ros{args.ros} node" + (f" ({node.describe()})" if node else ""))
        bar = None if args.quiet else progress_bar(args.time_limit)
        result = None
        try:
            result = play(world, controller, mapper, seed=args.seed, contest=args.contest,
                          robot=args.robot, time_limit_s=args.time_limit,
                          odometry_noise=args.odometry_noise,
                          scan_noise_std=args.scan_noise, governor=args.governor, out=out,
                          observers=observers, progress=bar.update if bar else None,
                          sandbox=args.sandbox)
        finally:
            if bar:
                bar.close(result.record.sim_time_s if result else None)
    finally:
        if node is not None:
            node.stop()
        if graph is not None:
            graph.close()
        close_parts(mapper)  # (play() closes it too; not if it never started)
    return report_result(result, args, out, who="node")


def cmd_drive(args) -> int:
    """Drive a ROS robot with a turtlescout controller until the time limit or Ctrl-C."""
    from dataclasses import replace

    from turtlescout.commands.run import apply_contest
    from turtlescout.contest.runner import robot_stack
    from turtlescout.errors import check_number
    from turtlescout.robot.controllers.base import load_controller
    from turtlescout.robot.mapping.base import make_mapper
    from turtlescout.ros.drive_node import DriveNode
    from turtlescout.ros.graph import connect
    from turtlescout.ros.topics import topics_for

    apply_contest(args)  # --robot, --mapper and --time-limit: the contest's unless given
    contest = contest_profile(args.contest)
    robot = ROBOTS[args.robot]
    topics = topics_for(robot, args.ros)  # the TurtleBot 4: ROS 2 only, one line
    if topics.hazards is not None:
        from turtlescout.ros.create_msgs import require_create_msgs

        require_create_msgs()
    with for_flag("--controller"):  # the robot's own code: loaded here, not isolated
        controller = load_controller(args.controller)
    with for_flag("--mapper"):
        mapper = make_mapper(args.mapper, seed=args.seed, robot=robot)
    with for_flag("--time-limit"):
        rules = replace(contest.rules, time_limit_s=check_number(args.time_limit, "time limit",
                                                                 positive=True))
    graph = connect(args.ros, "turtlescout_drive")  # its clock: the messages' stamps
    try:
        stack = robot_stack(controller, mapper, seed=args.seed, rules=rules,
                            robot=robot, governor=args.governor)
        stack.start()
        node = DriveNode(graph, topics, stack)
        print(f"turtlescout: {args.controller} drives on {topics.scan} -> "
              f"{topics.commands[0]} (Ctrl-C to stop)", file=sys.stderr)
        robot_seen, gone_since = False, None
        try:
            while not node.finished.wait(0.2):
                if not graph.ok():
                    break
                here = graph.peers(topics.scan) > 0
                robot_seen |= here
                gone_since = None if here else (gone_since or time.monotonic())
                if robot_seen and gone_since and time.monotonic() - gone_since > ROBOT_GONE_S:
                    print("turtlescout: the robot's scan publisher went away", file=sys.stderr)
                    break
        except KeyboardInterrupt:
            node.stop()
            print(f"turtlescout: interrupted after {node.steps} steps", file=sys.stderr)
            return EXIT_INTERRUPTED
        node.stop()
        time.sleep(0.2)  # let the zero command go out
    finally:
        graph.close()
    if node.error is not None:
        print(f"turtlescout: error: controller {args.controller}: "
              f"{type(node.error).__name__}: {node.error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"turtlescout: done after {node.steps} steps", file=sys.stderr)
    return 0


def cmd_kobuki_msgs(args) -> int:
    """Write the ``kobuki_msgs`` catkin package into ``DIR``."""
    from turtlescout.ros.kobuki import write_package

    path = write_package(args.directory)
    print(f"wrote {path}: build it with catkin_make in your workspace")
    return 0


def cmd_build_msgs(args) -> int:
    """Build and install ``irobot_create_msgs`` and ``tf2_msgs`` for this Python (ROS 2
    Jazzy wheels)."""
    from turtlescout.ros.create_msgs import PACKAGES, build_msgs

    started = time.monotonic()
    site = build_msgs(args.prefix, progress=lambda line: print(line, file=sys.stderr))
    imports = "; ".join(f"from {p.name}.msg import {', '.join(p.messages)}" for p in PACKAGES)
    print(f"built {', '.join(p.name for p in PACKAGES)} into {site} in "
          f"{time.monotonic() - started:.0f} s: {imports}")
    return 0
