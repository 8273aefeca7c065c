"""A sandboxed ROS node's own graph: a master, the simulator's node and the team's node,
alone on a private loopback.

``ros sim -- COMMAND`` starts :func:`main` in the sandbox (:mod:`turtlescout.sandbox`)
with a network namespace of its own. There it starts a ROS 1 master (ROS 2 needs none:
its discovery stays on that loopback), joins the graph as the simulator's node, and
starts the team's command. Nothing of the host's network is reachable, and no other
contest's graph: two contests never cross, whatever their ports and domain ids.

The contest talks to it over a socket. :class:`RelayGraph` is the contest's
:class:`~turtlescout.ros.graph.RosGraph`: what it publishes goes in (pickled: the
contest is trusted), and what comes back (commands, peer counts, the node's exit code)
is JSON, checked field by field, so nothing the sandbox sends can run code in the
contest.
"""

from __future__ import annotations

import contextlib
import json
import os
import pickle
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any

from turtlescout.errors import InputError
from turtlescout.msgs import Twist

MASTER_PORT = 11311  # the sandbox's own port space: every contest can use it
MASTER_URI = f"http://127.0.0.1:{MASTER_PORT}"
MASTER_START_S = 20.0  # wall seconds for the private master to answer
STATE_PERIOD_S = 0.05  # how often the sandbox reports peers and the node's exit code
MAX_REPLY = 1 << 16  # bytes of one message from the sandbox
STOP_GRACE_S = 5.0  # wall seconds the node gets to exit after SIGINT
TERM_GRACE_S = 2.0  # and after SIGTERM
COMMAND_KINDS = ("twist", "twist_stamped")  # what may come back: velocity commands
MAX_TYPE_TOPICS = 8  # a state's other types: at most this many topics, and names each
MAX_TYPE_NAME = 200  # characters of a type name


class RelayFailed(RuntimeError):
    """The sandbox's side of the bridge failed, or answered nonsense."""


# ROS 2 discovery by unicast to 127.0.0.1 (the sandbox's loopback has no multicast),
# over UDP only: the sandbox's shared memory is its own.
FASTDDS_PROFILE = """<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>turtlescout_udp_localhost</transport_id>
        <type>UDPv4</type>
        <interfaceWhiteList><address>127.0.0.1</address></interfaceWhiteList>
        <maxInitialPeersRange>32</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="turtlescout_sandboxed_node" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>turtlescout_udp_localhost</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <metatrafficUnicastLocatorList><locator/></metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
"""
PROFILE_VARIABLES = ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE")


def ros_settings(generation: str | None, env: dict[str, str],
                 profile: str | None = None) -> dict[str, str]:
    """``env`` set up for the sandbox's private graph: ROS 1 on its own master at
    127.0.0.1; ROS 2 with the Fast DDS ``profile`` file (:data:`FASTDDS_PROFILE`)
    unless ``env`` names one of its own."""
    out = dict(env)
    if generation == "1":
        out.pop("ROS_HOSTNAME", None)
        out.update(ROS_MASTER_URI=MASTER_URI, ROS_IP="127.0.0.1")
    elif generation == "2" and profile and not any(out.get(v) for v in PROFILE_VARIABLES):
        out.pop("ROS_LOCALHOST_ONLY", None)
        out.update(ROS_AUTOMATIC_DISCOVERY_RANGE="SYSTEM_DEFAULT",
                   FASTDDS_DEFAULT_PROFILES_FILE=profile)
    return out


class RelayGraph:
    """The contest's end of the sandbox's graph (a :class:`RosGraph`).

    ``conn`` is the socket to :func:`main`. Commands arrive in a reader thread, as with
    a graph of this process; :attr:`node_exit` is the node's exit code once it ended.
    """

    def __init__(self, conn: Connection):
        self._conn = conn
        self._send_lock = threading.Lock()
        self._callbacks: dict[str, list[Callable[[Any], None]]] = {}
        self._peers: dict[str, int] = {}
        self._other_types: dict[str, tuple[str, ...]] = {}
        self._remote_ok = True
        self.alive = True
        self.failure: str | None = None
        self.node_exit: int | None = None
        self.stopped = threading.Event()
        self._ready = threading.Event()
        self._said_ready = False
        self._reader = threading.Thread(target=self._read, name="ros-relay", daemon=True)
        self._reader.start()

    def send_setup(self, setup: dict[str, Any]) -> None:
        """The first message: what :func:`main` is to start (see :func:`_serve`)."""
        self._send(setup)

    def wait_ready(self, timeout_s: float) -> None:
        """Wait until the sandbox's graph is up and the node started.

        Raises
        ------
        RelayFailed
            It failed (its first error line), or said nothing for ``timeout_s``.
        """
        if not self._ready.wait(timeout_s):
            raise RelayFailed(f"the sandbox's ROS graph did not start within {timeout_s:.0f} s")
        if self.failure is not None:
            raise RelayFailed(self.failure)
        if not self._said_ready:
            raise RelayFailed("the sandbox ended before its ROS graph started")

    # RosGraph

    def advertise(self, topic: str, kind: str, latch: bool = False,
                  best_effort: bool = False) -> Callable[[Any], None]:
        """A function that publishes a turtlescout value of ``kind`` on ``topic``."""
        # (A best-effort topic, the TurtleBot 4's, says so; the others as they always were.)
        self._send(("advertise", topic, kind, latch, *((True,) if best_effort else ())))

        def publish(value: Any) -> None:
            self._send(("publish", topic, value))

        return publish

    def subscribe(self, topic: str, kind: str, callback: Callable[[Any], None]) -> None:
        """Call ``callback(value)`` (in the reader thread) per message on ``topic``."""
        if kind not in COMMAND_KINDS:
            raise ValueError(f"{topic}: only velocity commands come back from the sandbox")
        self._callbacks.setdefault(topic, []).append(callback)
        self._send(("subscribe", topic, kind))

    def peers(self, topic: str) -> int:
        """Other nodes connected on ``topic``, as the sandbox last reported."""
        return self._peers.get(topic, 0)

    def other_types(self, topic: str) -> tuple[str, ...]:
        """The types other nodes publish on a command ``topic``, as the sandbox last
        reported (none for the other topics)."""
        return self._other_types.get(topic, ())

    def ok(self) -> bool:
        """False once the sandbox's graph went away."""
        return self.alive and self._remote_ok

    def close(self) -> None:
        """Leave the graph (the sandbox ends when its node is stopped)."""
        self._send(("close",))

    def stop_node(self, wait_s: float) -> bool:
        """Ask the sandbox to stop its node (SIGINT, then SIGTERM, then SIGKILL); whether
        it said so within ``wait_s``."""
        self._send(("stop",))
        return self.stopped.wait(wait_s)

    # the wire

    def _send(self, message: Any) -> None:
        if not self.alive:
            return
        data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
        try:
            with self._send_lock:
                self._conn.send_bytes(data)
        except OSError:
            self.alive = False

    def _read(self) -> None:
        try:
            while True:
                self._handle(json.loads(self._conn.recv_bytes(MAX_REPLY)))
        except (EOFError, OSError):
            pass
        except (ValueError, TypeError, KeyError, OverflowError, RelayFailed) as exc:
            self.failure = self.failure or f"the sandbox's bridge sent nonsense ({exc})"
        self.alive = False
        self._ready.set()
        self.stopped.set()

    def _handle(self, message: dict) -> None:
        kind = message["t"]
        if kind == "cmd":
            callbacks = self._callbacks.get(message["topic"])
            linear, angular = message["v"]
            if callbacks is None or not all(type(v) in (int, float)
                                            for v in (linear, angular)):
                raise RelayFailed(f"a command on {message['topic']!r}: {message['v']!r}")
            for callback in callbacks:
                callback(Twist(float(linear), float(angular)))
        elif kind == "state":
            peers, node, types = message["peers"], message["node"], message.get("types", {})
            if not (isinstance(peers, dict) and all(isinstance(n, int) for n in peers.values())
                    and (node is None or type(node) is int) and _is_type_report(types)):
                raise RelayFailed(f"a state of {message!r}")
            self._peers, self._remote_ok = peers, bool(message["ok"])
            self._other_types = {topic: tuple(names) for topic, names in types.items()}
            if node is not None:
                self.node_exit = node
        elif kind == "ready":
            self._said_ready = True
            self._ready.set()
        elif kind == "stopped":
            if type(message["node"]) is int:
                self.node_exit = message["node"]
            self.stopped.set()
        elif kind == "error":
            self.failure = str(message["text"])[:500]
            self._ready.set()
        else:
            raise RelayFailed(f"an unknown message {kind!r}")


# The sandbox's side.

def _reply(conn: Connection, lock: threading.Lock, **message: Any) -> None:
    data = json.dumps(message).encode()
    with lock:
        conn.send_bytes(data)


def _command_relay(conn: Connection, lock: threading.Lock, topic: str
                   ) -> Callable[[Twist], None]:
    """A callback sending each command on ``topic`` to the contest, as checked JSON."""
    def relay(cmd: Twist) -> None:
        _reply(conn, lock, t="cmd", topic=topic, v=[cmd.linear_x, cmd.angular_z])

    return relay


def _start_master(env: dict[str, str]) -> subprocess.Popen:
    """Debian's ``rosmaster --core`` on the sandbox's loopback, once it answers."""
    import rosgraph

    try:
        master = subprocess.Popen(["rosmaster", "--core", "-p", str(MASTER_PORT)], env=env,
                                  stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                  start_new_session=True)
    except FileNotFoundError:
        raise InputError("rosmaster not found: apt-get install python3-rosmaster "
                         "(or ros-core-dev)") from None
    deadline = time.monotonic() + MASTER_START_S
    while not rosgraph.is_master_online(MASTER_URI):
        if master.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"the sandbox's ROS master (rosmaster) did not start "
                               f"(exit code {master.poll()})")
        time.sleep(0.1)
    return master


def stop_process_group(node: subprocess.Popen) -> int | None:
    """SIGINT to ``node``'s process group (as Ctrl-C in its terminal), then SIGTERM, then
    SIGKILL, each with its grace; its exit code (None if even SIGKILL left it)."""
    for sig, wait_s in ((signal.SIGINT, STOP_GRACE_S), (signal.SIGTERM, TERM_GRACE_S),
                        (signal.SIGKILL, TERM_GRACE_S)):
        if node.poll() is not None:
            break
        with contextlib.suppress(ProcessLookupError):
            os.killpg(node.pid, sig)
        with contextlib.suppress(subprocess.TimeoutExpired):
            node.wait(wait_s)
    return node.poll()


def _serve(conn: Connection, setup: dict, lock: threading.Lock) -> None:
    """Start the graph of ``setup["generation"]`` (``"1"``, ``"2"`` or None: none) and
    the node ``setup["command"]``; relay messages until the contest says ``close``."""
    generation = setup["generation"]
    profile = None
    if generation == "2":
        profile = os.path.join(os.environ.get("HOME", "/tmp"), "fastdds-localhost.xml")
        with open(profile, "w") as f:
            f.write(FASTDDS_PROFILE)
    relay_env = ros_settings(generation, dict(os.environ), profile)
    os.environ.clear()
    os.environ.update(relay_env)
    graph = None
    if generation == "1":
        from turtlescout.ros.ros1 import import_ros1

        import_ros1()  # or one line saying what to install
        _start_master(relay_env)
    if generation is not None:
        from turtlescout.ros.graph import connect

        graph = connect(generation, setup["node_name"], use_sim_time=setup["use_sim_time"])
    node = subprocess.Popen(setup["command"], env=ros_settings(generation, setup["env"],
                                                               profile),
                            cwd=setup["cwd"], stdin=subprocess.DEVNULL,
                            start_new_session=True)
    topics: list[str] = []
    command_topics: list[str] = []
    publishers: dict[str, Callable[[Any], None]] = {}
    done = threading.Event()

    def report() -> None:
        while not done.wait(STATE_PERIOD_S):
            peers = {t: graph.peers(t) for t in topics} if graph is not None else {}
            types = ({t: list(graph.other_types(t)) for t in command_topics}
                     if graph is not None else {})
            _reply(conn, lock, t="state", peers=peers, types=types,
                   ok=graph is None or graph.ok(), node=_shell_code(node.poll()))

    _reply(conn, lock, t="ready")
    threading.Thread(target=report, name="ros-relay-state", daemon=True).start()
    try:
        while True:
            message = pickle.loads(conn.recv_bytes())
            if message[0] == "publish":
                publishers[message[1]](message[2])
            elif message[0] in ("advertise", "subscribe") and graph is None:
                raise RuntimeError("no ROS graph in this sandbox")
            elif message[0] == "advertise" and graph is not None:
                _, topic, kind, latch, *best_effort = message
                publishers[topic] = graph.advertise(topic, kind, latch, bool(best_effort))
                topics.append(topic)
            elif message[0] == "subscribe" and graph is not None:
                _, topic, kind = message
                graph.subscribe(topic, kind, _command_relay(conn, lock, topic))
                topics.append(topic)
                command_topics.append(topic)
            elif message[0] == "stop":
                done.set()
                _reply(conn, lock, t="stopped", node=_shell_code(stop_process_group(node)))
            elif message[0] == "close":
                break
    finally:
        done.set()
        stop_process_group(node)
        if graph is not None:
            graph.close()


def _is_type_report(types: Any) -> bool:
    """Whether ``types`` is a state's ``{topic: [type name, ...]}`` (a few short strings)."""
    return (isinstance(types, dict) and len(types) <= MAX_TYPE_TOPICS
            and all(isinstance(topic, str) and isinstance(names, list)
                    and len(names) <= MAX_TYPE_TOPICS
                    and all(isinstance(n, str) and len(n) <= MAX_TYPE_NAME for n in names)
                    for topic, names in types.items()))


def _shell_code(code: int | None) -> int | None:
    """An exit code as a shell says it: 128 + N for a process killed by signal N."""
    return 128 - code if code is not None and code < 0 else code


def main() -> None:
    """The sandbox's side: ``python -c '...main()' FD``; the setup comes first on FD."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the contest's
    conn = Connection(int(sys.argv[1]))
    lock = threading.Lock()
    try:
        setup = pickle.loads(conn.recv_bytes())
        assert set(setup) >= {"generation", "command", "env", "cwd", "node_name",
                              "use_sim_time"} and setup["generation"] in ("1", "2", None)
        _serve(conn, setup, lock)
    except (EOFError, BrokenPipeError):
        pass
    except BaseException as exc:  # the contest says it in one line
        text = str(exc) if isinstance(exc, InputError) else f"{type(exc).__name__}: {exc}"
        with contextlib.suppress(OSError):
            _reply(conn, lock, t="error", text=(text.splitlines() or [""])[0])
    finally:
        sys.stdout.flush()
        os._exit(0)

