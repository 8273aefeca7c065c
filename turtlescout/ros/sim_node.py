"""The simulator as a ROS robot: a contest whose controller is a ROS node elsewhere.

:class:`RosNodeController` is an ordinary controller to :func:`turtlescout.play`:
each step it publishes the observation's messages (scan, odometry, bumper events,
tf, the mapper's map, the clock) and answers with the node's latest velocity
command, zero once none came for the Kobuki's 0.6 s. In lockstep (``--rate max``)
it waits, each step, for the node's next command before the simulation goes on.
"""

from __future__ import annotations

import os
import shlex
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

from turtlescout import turtlebot2 as tb
from turtlescout.errors import InputError
from turtlescout.msgs import Observation, Twist
from turtlescout.robot.controllers.base import ControllerInfo
from turtlescout.ros.graph import RosGraph
from turtlescout.ros.topics import TopicMap, robot_transforms

LOCKSTEP_WAIT_S = 0.1  # wall seconds a lockstep step waits for the node's command
CONNECT_TIMEOUT_S = 60.0  # wall seconds a started node has to join the graph
MAP_PERIOD_S = 1.0  # sim seconds between /map messages
STOP_GRACE_S = 5.0  # wall seconds a node gets to exit after SIGINT


class NodeFailed(RuntimeError):
    """The team's node exited, or never joined the graph."""


@dataclass(frozen=True)
class CommandLog:
    """The node's velocity commands as they arrive (written by the transport thread)."""

    latest: Twist = field(default_factory=Twist)
    sim_time: float = -1.0  # the clock when it arrived (-1: none yet)
    count: int = 0


class NodeProcess:
    """A node started by ``ros sim -- COMMAND...``, optionally under libfaketime."""

    def __init__(self, command: Sequence[str], env: dict[str, str] | None = None):
        if not command:
            raise InputError("--: no command given after --")
        if shutil.which(command[0]) is None and not os.path.exists(command[0]):
            raise InputError(f"{command[0]}: command not found")
        self.command = list(command)
        self.proc = subprocess.Popen(self.command, env=env, start_new_session=True)

    def exit_code(self) -> int | None:
        """The node's exit code, or None while it runs."""
        return self.proc.poll()

    def stop(self) -> int:
        """SIGINT (as Ctrl-C in its terminal), then SIGTERM, then SIGKILL; its exit code."""
        for sig, wait_s in ((signal.SIGINT, STOP_GRACE_S), (signal.SIGTERM, 2.0),
                            (signal.SIGKILL, 2.0)):
            if self.proc.poll() is not None:
                break
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.proc.wait(wait_s)
            except subprocess.TimeoutExpired:
                continue
        return self.proc.wait()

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
    """

    def __init__(self, graph: RosGraph, topics: TopicMap, lockstep: bool = False,
                 publish_map: bool = True, node: NodeProcess | None = None,
                 wait_for_node_s: float | None = None, announce=None):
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

    def reset(self, info: ControllerInfo) -> None:
        """Advertise the robot's topics, listen for commands, wait for the node."""
        g, t = self.graph, self.topics
        self._pub = {
            "scan": g.advertise(t.scan, "scan"),
            "odom": g.advertise(t.odom, "odom"),
            "bumper": g.advertise(t.bumper, "bumper"),
            "tf": g.advertise(t.tf, "tf"),
            "clock": g.advertise(t.clock, "clock"),
        }
        if self.publish_map:
            self._pub["map"] = g.advertise(t.map, "map", latch=True)
        for topic in t.commands:
            g.subscribe(topic, "twist", self._on_command)
        self._wait_for_node()
        self.state = "driving"

    def _wait_for_node(self) -> None:
        t = self.topics
        watched = (t.scan, t.odom, t.bumper, *t.commands)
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

    def _check_node(self) -> None:
        code = None if self.node is None else self.node.exit_code()
        if code == 0 and self.state == "driving":  # it finished: the robot stands
            self.state = "node-finished"
            self.announce(f"turtlescout: the node exited at {self._clock:.1f} s sim time; "
                          "the robot stands until the time limit")
        elif code is not None and (code != 0 or self.state == "waiting"):
            raise NodeFailed(f"the node ({self.node.describe()}) exited with code {code} "
                             f"at {self._clock:.1f} s sim time")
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
        pub["odom"](odom)
        pub["tf"](robot_transforms(odom.stamp, odom.x, odom.y, odom.yaw))
        for event in obs.bumpers.events:
            pub["bumper"](event)
        if "map" in pub and obs.map is not None and obs.time >= self._next_map - 1e-9:
            pub["map"](obs.map)
            self._next_map += MAP_PERIOD_S
        seen = self.commands.count
        with self._arrived:
            self._clock = obs.time
        sent = time.perf_counter()
        new_scan = obs.scan is not None and obs.scan.stamp != self._last_scan_stamp
        if new_scan:
            self._last_scan_stamp = obs.scan.stamp
            pub["scan"](obs.scan)
        pub["clock"](obs.time)
        if self.lockstep:
            with self._arrived:
                answered = self._arrived.wait_for(lambda: self.commands.count > seen,
                                                  LOCKSTEP_WAIT_S)
            if answered and new_scan:
                self.latencies_s.append(time.perf_counter() - sent)
        log = self.commands
        if log.sim_time < 0 or obs.time - log.sim_time > tb.CMD_TIMEOUT_S:
            return Twist()  # the Kobuki's command timeout
        return log.latest
