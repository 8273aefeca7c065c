"""The simulator as a ROS robot: a contest whose controller is a ROS node elsewhere.

:class:`RosNodeController` is an ordinary controller to :func:`turtlescout.play`:
each step it publishes the observation's messages (scan, odometry, bumper events
or, for the TurtleBot 4, its hazard detections, tf, the mapper's map, the clock) and
answers with the node's latest velocity command, zero once none came for the base's
command timeout (the Kobuki's 0.6 s). In lockstep (``--rate max``)
it waits, each step, for the node's next command before the simulation goes on.

A node that ``ros sim -- COMMAND`` starts runs in the sandbox
(:mod:`turtlescout.sandbox`): its own pid, mount, IPC and UTS namespaces, the host's
filesystem read-only with the world file, the model path and the run folder hidden,
limits, and death with the contest. Its network is its own too: a private loopback,
with its ROS graph in it (a ROS 1 master of its own; ROS 2 discovery on that
loopback) and the simulator's node beside it (:mod:`turtlescout.ros.relay`). So it
reaches nothing of the host's, and two contests never share a graph.
"""

from __future__ import annotations

import os
import shlex
import shutil
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from multiprocessing.connection import Connection
from pathlib import Path

from turtlescout.errors import InputError
from turtlescout.geometry import Pose2D
from turtlescout.msgs import Observation, Twist
from turtlescout.robot.controllers.base import ControllerInfo
from turtlescout.robot.controllers.isolated import STDERR_FD
from turtlescout.ros.convert import scan_as_published
from turtlescout.ros.relay import (
    STOP_GRACE_S,
    TERM_GRACE_S,
    RelayFailed,
    RelayGraph,
    stop_process_group,
)
from turtlescout.ros.topics import (
    BASE_FOOTPRINT,
    ODOM_FRAME,
    TopicMap,
    map_to_odom,
    robot_transforms,
)
from turtlescout.ros.transport import HazardVector, RosGraph
from turtlescout.rulebook import DEFAULT_CONTEST
from turtlescout.sandbox import Limits, check_sandbox, limit_hit, spawn, stop
from turtlescout.sandbox.bwrap import HOME, package_parent

LOCKSTEP_WAIT_S = 0.1  # wall seconds a lockstep step waits for the node's command
TYPE_CHECK_PERIOD_S = 1.0  # wall seconds between looks for commands of another type
CONNECT_TIMEOUT_S = 60.0  # wall seconds a started node has to join the graph
MAP_PERIOD_S = 1.0  # sim seconds between /map messages
SIM_NODE_NAME = "turtlescout_sim"  # the simulator's node in the graph
# Variables whose folders a node may need to read (its workspaces, its libraries).
PATH_VARIABLES = ("PATH", "LD_LIBRARY_PATH", "PYTHONPATH", "ROS_PACKAGE_PATH",
                  "CMAKE_PREFIX_PATH", "AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH",
                  "PKG_CONFIG_PATH", "ROSLISP_PACKAGE_DIRECTORIES", "ROS_ROOT", "ROS_ETC_DIR",
                  "VIRTUAL_ENV", "FASTDDS_DEFAULT_PROFILES_FILE",
                  "FASTRTPS_DEFAULT_PROFILES_FILE")


class NodeFailed(RuntimeError):
    """The team's node exited, or never joined the graph."""


@dataclass(frozen=True)
class CommandLog:
    """The node's velocity commands as they arrive (written by the transport thread)."""

    latest: Twist = field(default_factory=Twist)
    sim_time: float = -1.0  # the clock when it arrived (-1: none yet)
    count: int = 0


def node_limits(time_limit_s: float = DEFAULT_CONTEST.rules.time_limit_s) -> Limits:
    """A node's sandbox limits: 4 GiB, four busy cores' CPU time over the contest (at
    least 1800 s), and 512 tasks (a ROS node has many threads)."""
    return Limits(memory_bytes=4 << 30, cpu_seconds=max(1800, int(4 * time_limit_s)),
                  processes=512)


def node_paths(command: Sequence[str], env: dict[str, str]) -> list[Path]:
    """What a node may need to read besides the host's system: its executable, the files
    its command names, the folders of its path variables and the working folder
    (bound anew when the sandbox would hide them, as it does ``/tmp``)."""
    executable = shutil.which(command[0], path=env.get("PATH")) or command[0]
    found = [executable, *command[1:], os.getcwd(), env.get("VIRTUAL_ENV", "")]
    venv = Path(executable).absolute().parent.parent  # a venv's python: its packages too
    if (venv / "pyvenv.cfg").is_file():
        found.append(str(venv))
    found += [p for name in PATH_VARIABLES for p in env.get(name, "").split(os.pathsep)]
    return [Path(p).absolute() for p in dict.fromkeys(found) if p and os.path.exists(p)]


def _to_hide(paths: Sequence[Path], needs: Sequence[Path]) -> list[Path]:
    """``paths``; one that does not exist yet (the run folder) by the nearest folder
    above it that does, unless the node needs that folder (the working folder)."""
    out = []
    for path in paths:
        path = Path(path).absolute()
        if not path.exists():
            path = next((p for p in path.parents if p.exists()), Path("/"))
            if path == Path("/") or any(n.is_relative_to(path) for n in needs):
                continue
        out.append(path)
    return out


class NodeProcess:
    """A node started by ``ros sim -- COMMAND...``, optionally under libfaketime, in the
    sandbox unless ``sandbox`` is ``off`` (see :mod:`turtlescout.sandbox`).

    In the sandbox the node has a network of its own, with the ROS graph of generation
    ``ros`` in it (:mod:`turtlescout.ros.relay`): :attr:`graph` is the contest's end of
    that graph. Without ``ros`` the command runs alone there. A plain node (``off``, or
    no sandbox here) shares the host's network and graph, and :attr:`graph` is None.

    ``hidden``: files and folders the node must not see (the world file, the run
    folder); ``limits``: the sandbox's (default :func:`node_limits`).

    Raises
    ------
    InputError
        No command, a command not found, or the sandbox's graph could not start (ROS
        not installed for this Python, say).
    """

    def __init__(self, command: Sequence[str], env: dict[str, str] | None = None,
                 sandbox: str = "auto", hidden: Sequence[Path] = (),
                 limits: Limits | None = None, ros: str | None = None):
        if not command:
            raise InputError("--: no command given after --")
        if shutil.which(command[0]) is None and not os.path.exists(command[0]):
            raise InputError(f"{command[0]}: command not found")
        self.command = list(command)
        self.sandboxed = check_sandbox(sandbox)
        self.graph: RelayGraph | None = None
        if not self.sandboxed:
            self.proc = subprocess.Popen(self.command, env=env, start_new_session=True,
                                         stdout=STDERR_FD)  # its prints: our stderr
            return
        base = dict(os.environ if env is None else env)
        # Logs and caches go to the sandbox's own HOME (the host's is read-only there).
        private_home = {"ROS_HOME": f"{HOME}/.ros", "ROS_LOG_DIR": f"{HOME}/.ros/log"}
        needs = node_paths(self.command, base)
        ours, theirs = socket.socketpair()
        relay_env = {**os.environ, **private_home, "PYTHONPATH": os.pathsep.join(
            p for p in (str(package_parent()), os.environ.get("PYTHONPATH", "")) if p)}
        argv = [sys.executable, "-c", "from turtlescout.ros.relay import main; main()",
                str(theirs.fileno())]
        try:
            self.proc = spawn(argv, mode=sandbox, env=relay_env, pass_fds=[theirs.fileno()],
                              host_fs=True, read_only=needs, hidden=_to_hide(hidden, needs),
                              limits=limits or node_limits(), cwd=Path.cwd(),
                              stdout=STDERR_FD)
        except BaseException:
            ours.close()
            raise
        finally:
            theirs.close()
        self.graph = RelayGraph(Connection(ours.detach()))
        self.graph.send_setup({"generation": ros, "command": self.command, "cwd": os.getcwd(),
                               "env": {**base, **private_home}, "node_name": SIM_NODE_NAME,
                               "use_sim_time": True})
        try:
            self.graph.wait_ready(CONNECT_TIMEOUT_S)
        except RelayFailed as exc:
            self.stop()
            raise InputError(f"ros sim: the node's sandbox: {exc}") from None

    def exit_code(self) -> int | None:
        """The node's exit code, or None while it runs."""
        if self.graph is None:
            return self.proc.poll()
        if self.graph.node_exit is not None:
            return self.graph.node_exit
        if self.graph.alive and self.proc.poll() is None:
            return None
        return self.proc.poll() or 1  # its sandbox ended before it said how the node did

    def stop(self) -> int | None:
        """SIGINT (as Ctrl-C in its terminal), then SIGTERM, then SIGKILL (in the
        sandbox: then to every process it started); its exit code."""
        if self.graph is not None:
            if self.proc.poll() is None:
                self.graph.stop_node(STOP_GRACE_S + 2 * TERM_GRACE_S + 1.0)
            code = stop(self.proc)
            return self.graph.node_exit if self.graph.node_exit is not None else code
        stop_process_group(self.proc)  # a plain node: its own session, as the relay's is
        return self.proc.wait()

    def limit_hit(self) -> str | None:
        """The sandbox limit the node ran into (``memory limit (4 GiB)``), or None."""
        return limit_hit(self.proc) if self.sandboxed else None

    def describe(self) -> str:
        """The command line, for messages."""
        return shlex.join(self.command)


def faketime_env(rate: float, env: dict[str, str] | None = None) -> dict[str, str]:
    """``env`` with libfaketime preloaded so the node's wall clock runs ``rate`` times fast.

    Raises
    ------
    InputError
        libfaketime is not installed (Debian: ``apt-get install faketime``).
    """
    for lib in ("/usr/lib/x86_64-linux-gnu/faketime/libfaketime.so.1",
                "/usr/lib/aarch64-linux-gnu/faketime/libfaketime.so.1",
                "/usr/lib/faketime/libfaketime.so.1"):
        if os.path.exists(lib):
            break
    else:
        raise InputError("--faketime: libfaketime not found (apt-get install faketime)")
    out = dict(os.environ if env is None else env)
    out["LD_PRELOAD"] = ":".join(p for p in (lib, out.get("LD_PRELOAD", "")) if p)
    out["FAKETIME"] = f"+0 x{rate:g}"
    out["FAKETIME_NO_CACHE"] = "1"
    return out


class RosNodeController:
    """A controller that is a ROS node in another process (a team's ``contest1``).

    Parameters
    ----------
    graph : RosGraph
        The simulator's own node.
    topics : TopicMap
        Where to publish and listen.
    lockstep : bool
        Wait up to :data:`LOCKSTEP_WAIT_S` each step for the node's next command.
    publish_map : bool
        Publish the mapper's map on ``/map`` (off for a team running its own SLAM).
    node : NodeProcess, optional
        The node, when ``ros sim`` started it: its exit ends the run.
    wait_for_node_s : float or None
        How long ``reset`` waits for a node to join; None waits until Ctrl-C.
    label : str
        The controller's name in the metrics and recordings.
    """

    def __init__(self, graph: RosGraph, topics: TopicMap, lockstep: bool = False,
                 publish_map: bool = True, node: NodeProcess | None = None,
                 wait_for_node_s: float | None = None,
                 announce: Callable[[str], None] | None = None, label: str = "ros node"):
        self.label = label
        self.graph = graph
        self.topics = topics
        self.lockstep = lockstep
        self.publish_map = publish_map
        self.node = node
        self.wait_for_node_s = wait_for_node_s
        self.announce = announce or (lambda line: print(line, file=sys.stderr))
        self.commands = CommandLog()
        self._arrived = threading.Condition()
        self._clock = 0.0
        self._last_scan_stamp: float | None = None
        self._next_map = 0.0
        self.state = "waiting"
        self.latencies_s: list[float] = []  # scan published -> next command, wall (lockstep)
        self._next_type_check = 0.0  # monotonic s: when to look for mistyped commands again

    def reset(self, info: ControllerInfo) -> None:
        """Advertise the robot's topics, listen for commands, wait for the node."""
        self._cmd_timeout_s = info.robot.base.cmd_timeout_s
        self._robot = info.robot
        g, t = self.graph, self.topics

        def advertise(topic: str, kind: str) -> Callable[[object], None]:
            if topic in t.best_effort:  # (only the TurtleBot 4's topics: theirs as before)
                return g.advertise(topic, kind, best_effort=True)
            return g.advertise(topic, kind)

        self._pub = {
            "scan": advertise(t.scan, "scan"),
            "odom": advertise(t.odom, "odom"),
            "tf": advertise(t.tf, "tf"),
            "clock": advertise(t.clock, "clock"),
        }
        if t.bumper is not None:
            self._pub["bumper"] = advertise(t.bumper, "bumper")
        if t.hazards is not None:
            self._pub["hazards"] = advertise(t.hazards, "hazards")
        if self.publish_map:
            self._pub["map"] = g.advertise(t.map, "map", latch=True)
        for topic in t.commands:
            g.subscribe(topic, t.command_kind, self._on_command)
        self._wait_for_node()
        self.state = "driving"

    def _wait_for_node(self) -> None:
        t = self.topics
        watched = (*t.sensors, *t.commands)
        self.announce(f"turtlescout: waiting for a node on {', '.join(watched)}")
        start = time.monotonic()
        while not any(self.graph.peers(topic) for topic in watched):
            self._check_node()
            if (self.wait_for_node_s is not None
                    and time.monotonic() - start > self.wait_for_node_s):
                raise NodeFailed(f"no node joined within {self.wait_for_node_s:.0f} s")
            self._pub["clock"](0.0)
            time.sleep(0.05)
        time.sleep(0.2)  # let the other connections of the node's handshake complete
        self.announce("turtlescout: a node joined; the contest starts")

    def _check_command_types(self) -> None:
        """While no command has come: a node that sends another type on a command topic
        (a Humble-era ``Twist`` on a Jazzy TurtleBot 4's ``/cmd_vel``) never reaches the
        robot, here as on the real one. Say so, once a wall second at most, rather than
        play a contest in which the robot cannot move."""
        now = time.monotonic()
        if now < self._next_type_check:
            return
        self._next_type_check = now + TYPE_CHECK_PERIOD_S
        t = self.topics
        for topic in t.commands:
            if others := self.graph.other_types(topic):
                raise NodeFailed(
                    f"the node publishes {' and '.join(others)} on {topic}, but the "
                    f"{self._robot.name} takes {t.command_type} there: its commands never "
                    "reach the robot")

    def _check_node(self) -> None:
        code = None if self.node is None else self.node.exit_code()
        if code == 0 and self.state == "driving":  # it finished: the robot stands
            self.state = "node-finished"
            self.announce(f"turtlescout: the node exited at {self._clock:.1f} s sim time; "
                          "the robot stands until the time limit")
        elif (self.node is not None and code is not None
              and (code != 0 or self.state == "waiting")):
            hit = self.node.limit_hit()
            raise NodeFailed(f"the node ({self.node.describe()}) "
                             + (f"hit its {hit} and " if hit else "")
                             + f"exited with code {code} at {self._clock:.1f} s sim time")
        if not self.graph.ok():
            raise NodeFailed("the ROS graph shut down")

    def _on_command(self, cmd: Twist) -> None:
        with self._arrived:
            self.commands = CommandLog(cmd, self._clock, self.commands.count + 1)
            self._arrived.notify_all()

    def step(self, obs: Observation) -> Twist:
        """Publish this step's messages; the node's command (zero if it is stale)."""
        self._check_node()
        if self.state == "node-finished":
            return Twist()
        pub = self._pub
        odom = obs.odom
        base_frame = self.topics.base_frame
        if base_frame != BASE_FOOTPRINT:  # the TurtleBot 4's odometry: of base_link
            odom = replace(odom, child_frame_id=base_frame)
        pub["odom"](odom)
        transforms = robot_transforms(odom.stamp, odom.x, odom.y, odom.yaw, self._robot,
                                      base_frame)
        grid = obs.map
        # A SLAM map comes with its map -> odom, as its node sends it; with --no-map the
        # node's own SLAM (slam_gmapping, slam_toolbox) sends that transform.
        if self.publish_map and grid is not None and grid.frame_id != ODOM_FRAME:
            transforms.insert(0, map_to_odom(odom.stamp, grid.frame_id, obs.best_pose(),
                                             Pose2D(odom.x, odom.y, odom.yaw)))
        pub["tf"](transforms)
        if "bumper" in pub:
            for event in obs.bumpers.events:
                pub["bumper"](event)
        if "hazards" in pub:  # every step, as the Create 3 does: empty when nothing is hit
            pub["hazards"](HazardVector(obs.time, obs.bumpers.hazards))
        if "map" in pub and obs.map is not None and obs.time >= self._next_map - 1e-9:
            pub["map"](obs.map)
            self._next_map += MAP_PERIOD_S
        seen = self.commands.count
        with self._arrived:
            self._clock = obs.time
        sent = time.perf_counter()
        scan = obs.scan
        new_scan = scan is not None and scan.stamp != self._last_scan_stamp
        if scan is not None and new_scan:
            self._last_scan_stamp = scan.stamp
            pub["scan"](scan_as_published(scan, self._robot.scan))
        pub["clock"](obs.time)
        if self.lockstep:
            with self._arrived:
                answered = self._arrived.wait_for(lambda: self.commands.count > seen,
                                                  LOCKSTEP_WAIT_S)
            if answered and new_scan:
                self.latencies_s.append(time.perf_counter() - sent)
        log = self.commands
        if log.count == 0:
            self._check_command_types()
        if log.sim_time < 0 or obs.time - log.sim_time > self._cmd_timeout_s:
            return Twist()  # the base's command timeout (the Kobuki's: 0.6 s)
        return log.latest
