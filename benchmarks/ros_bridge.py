"""What the ROS bridge costs: real-time factor of a contest driven by a trivial ROS node.

    python benchmarks/ros_bridge.py --ros 1|2|both [--time-limit 300] [--repeats 1]
                                    [--arena-seed 0] [--no-drive]
                                    [--ros1-python PY] [--ros2-python PY]

e.g. /work/rosvenv/bin/python benchmarks/ros_bridge.py --ros both \\
         --ros2-python /work/ros2venv/bin/python

Rows, per ROS generation and repeat, each measured in a fresh process of that
generation's interpreter (rospy: Debian's python3 or a --system-site-packages venv of
it; rclpy: a venv with the ROS 2 wheels; the two cannot share one):

baseline
    ``turtlescout.play(arena, Trivial(), MAPPER, governor="off")`` in-process.
    ``Trivial`` drives at 0.2 m/s and turns at 0.5 rad/s while the front range (the
    nearest valid beam within 15 degrees of straight ahead; none valid counts as
    blocked) is under 0.7 m.
rosN node
    The same controller as a minimal rospy / rclpy node (this script, ``--node N``),
    started as a subprocess; it answers each /scan with a Twist on
    /cmd_vel_mux/input/teleop (ROS 1) or /cmd_vel (ROS 2) and uses sim time. The sim
    side is ``RosNodeController(..., lockstep=True)`` (what ``ros sim --rate max -- CMD``
    plays) in the worker's own process.
rosN drive
    ``turtlescout ros sim --rate max`` and ``turtlescout ros drive --controller wander
    --mapper odometry --governor off`` as two processes (``--no-drive`` skips it);
    RTF from the sim's ``--json`` metrics, its start-up from the sim's "waiting for a
    node" line (when ``ros drive`` is launched) to its "a node joined" line.

Columns: "RTF" is sim seconds over the contest's wall seconds, without the node's
start-up (the time ``reset`` waits for the node to join, given separately as
"start-up s", from launching the node); "RTF all" is ``metrics["realtime_factor"]``,
which includes it. Latencies, in ms, median and 95th percentile over every step of
every repeat: ``controller.latencies_s``, from the /scan publish call to the
arrival of the node's next command. "misses" counts steps without a latency sample
(no command within LOCKSTEP_WAIT_S). The ratio is the baseline's RTF (same
interpreter) over the row's. RTFs are medians over repeats. The target, per ROS
row: >= 10x real time with a trivial node.

ROS 1 gets a private ``rosmaster --core`` on a free loopback port (ROS_HOME and
ROS_LOG_DIR in a temporary folder), stopped at the end; ROS 2 gets a pid-based
ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. Nothing is cached: every
row is played in full, every time.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import json
import math
import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import xmlrpc.client
from pathlib import Path

TARGET_RTF = 10.0
MAPPER = "gmapping-plus-fast"  # the default mapper (turtlescout is imported late here)
SPEED = 0.2  # m/s
TURN_RATE = 0.5  # rad/s
STOP_DISTANCE = 0.7  # m
FRONT_HALF_ANGLE = math.radians(15.0)
COMMAND_TOPIC = {"1": "/cmd_vel_mux/input/teleop", "2": "/cmd_vel"}
ROS2_PYTHON_VAR = "TURTLESCOUT_ROS2_PYTHON"
NODE_WAIT_S = 60.0  # wall seconds the node has to join
DRIVE_EXIT_S = 15.0  # wall seconds ros drive gets to notice the sim is gone
ROS1_HINT = ("ROS 1 needs rospy: run this with /usr/bin/python3 or a venv of it made with "
             "--system-site-packages (e.g. /work/rosvenv/bin/python), or pass --ros1-python")
ROS2_HINT = (f"ROS 2 needs rclpy: pass --ros2-python (or set {ROS2_PYTHON_VAR}) to a venv "
             "with pip install 'turtlescout[ros2]' (e.g. /work/ros2venv/bin/python)")


# -- the trivial controller, shared by the in-process baseline and the nodes ---------


def front_range(angle_min: float, angle_increment: float, ranges) -> float:
    """Nearest finite range within FRONT_HALF_ANGLE of straight ahead; 0 if none."""
    lo = max(0, math.ceil((-FRONT_HALF_ANGLE - angle_min) / angle_increment))
    hi = min(len(ranges), math.floor((FRONT_HALF_ANGLE - angle_min) / angle_increment) + 1)
    valid = [r for r in ranges[lo:hi] if math.isfinite(r)]
    return min(valid) if valid else 0.0  # all invalid: too near to see, so blocked


def trivial_command(angle_min: float, angle_increment: float, ranges) -> tuple[float, float]:
    """(linear m/s, angular rad/s): forward, or turn in place when the front is near."""
    if front_range(angle_min, angle_increment, ranges) < STOP_DISTANCE:
        return 0.0, TURN_RATE
    return SPEED, 0.0


class Trivial:
    """The trivial controller for ``turtlescout.play``."""

    def reset(self, info) -> None:
        pass

    def step(self, obs):
        from turtlescout.msgs import Twist

        scan = obs.scan
        if scan is None:
            return Twist()
        return Twist(*trivial_command(scan.angle_min, scan.angle_increment, scan.ranges))


# -- the trivial node (this script run with --node 1|2) ------------------------------


def run_ros1_node() -> int:
    import rospy
    from geometry_msgs.msg import Twist
    from sensor_msgs.msg import LaserScan

    rospy.init_node("trivial_node")  # /use_sim_time is set by the sim's graph
    pub = rospy.Publisher(COMMAND_TOPIC["1"], Twist, queue_size=10)

    def on_scan(msg) -> None:
        cmd = Twist()
        cmd.linear.x, cmd.angular.z = trivial_command(msg.angle_min, msg.angle_increment,
                                                      msg.ranges)
        pub.publish(cmd)

    rospy.Subscriber("/scan", LaserScan, on_scan, queue_size=10, tcp_nodelay=True)
    rospy.spin()
    return 0


def run_ros2_node() -> int:
    import rclpy
    from geometry_msgs.msg import Twist
    from rclpy.executors import ExternalShutdownException
    from rclpy.parameter import Parameter
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import LaserScan

    rclpy.init()
    node = rclpy.create_node("trivial_node",
                             parameter_overrides=[Parameter("use_sim_time", value=True)])
    pub = node.create_publisher(Twist, COMMAND_TOPIC["2"], 10)

    def on_scan(msg) -> None:
        cmd = Twist()
        cmd.linear.x, cmd.angular.z = trivial_command(msg.angle_min, msg.angle_increment,
                                                      msg.ranges)
        pub.publish(cmd)

    node.create_subscription(LaserScan, "/scan", on_scan, qos_profile_sensor_data)
    with contextlib.suppress(KeyboardInterrupt, ExternalShutdownException):
        rclpy.spin(node)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


# -- workers: one measurement each, in a fresh process --------------------------------


def play_baseline(args) -> dict:
    from turtlescout import play
    from turtlescout.world.generator import generate_arena

    world = generate_arena(args.arena_seed)
    result = play(world, Trivial(), MAPPER, time_limit_s=args.time_limit, governor="off")
    return contest_result(result, startup_s=None)


def play_node(args) -> dict:
    from turtlescout import play
    from turtlescout.ros.graph import connect
    from turtlescout.ros.sim_node import NodeProcess, RosNodeController
    from turtlescout.ros.topics import TOPICS
    from turtlescout.world.generator import generate_arena

    class TimedController(RosNodeController):
        """Times ``reset``: the wait for the node to join, not part of the contest."""

        reset_s = 0.0
        joined_at = math.nan

        def reset(self, info) -> None:
            t0 = time.perf_counter()
            super().reset(info)
            self.joined_at = time.perf_counter()
            self.reset_s = self.joined_at - t0

    world = generate_arena(args.arena_seed)
    node = graph = None
    try:
        launched = time.perf_counter()
        # In the sandbox the node has a graph of its own; plainly it joins the host's.
        node = NodeProcess([sys.executable, os.path.abspath(__file__), "--node", args.ros],
                           ros=args.ros)
        graph = node.graph or connect(args.ros, "turtlescout_sim", use_sim_time=True)
        controller = TimedController(graph, TOPICS[args.ros], lockstep=True, node=node,
                                     wait_for_node_s=NODE_WAIT_S)
        result = play(world, controller, MAPPER, time_limit_s=args.time_limit,
                      governor="off")
    finally:
        if node is not None:
            node.stop()
        if graph is not None:
            graph.close()
    out = contest_result(result, startup_s=controller.joined_at - launched,
                         reset_s=controller.reset_s)
    out["latencies_s"] = controller.latencies_s
    out["commands"] = controller.commands.count
    return out


def contest_result(result, startup_s: float | None, reset_s: float = 0.0) -> dict:
    m, rec = result.metrics, result.record
    return {
        "status": str(getattr(rec.status, "value", rec.status)),
        "error": result.error,
        "sim_time_s": rec.sim_time_s,
        "wall_time_s": rec.wall_time_s,
        "contest_wall_s": rec.wall_time_s - reset_s,
        "realtime_factor": m["realtime_factor"],
        "startup_s": startup_s,
        "steps": len(rec.trajectory),
        "coverage": m["coverage"],
    }


class LineClock:
    """Reads a process's stderr in a thread, echoes it, and times the lines it wants."""

    def __init__(self, stream, wanted: dict[str, str]):
        self.stream, self.wanted, self.times = stream, wanted, {}
        self.thread = threading.Thread(target=self._read, daemon=True)
        self.thread.start()

    def _read(self) -> None:
        for line in self.stream:
            now = time.perf_counter()
            sys.stderr.write(line)
            for key, text in self.wanted.items():
                if text in line and key not in self.times:
                    self.times[key] = now

    def wait(self, key: str, timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while key not in self.times and time.monotonic() < end:
            if not self.thread.is_alive():
                return key in self.times
            time.sleep(0.02)
        return key in self.times


def stop_process(proc: subprocess.Popen, grace_s: float = 5.0) -> int:
    """SIGINT, then SIGTERM, then SIGKILL to ``proc``'s own process group."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        if proc.poll() is not None:
            break
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(grace_s)
    return proc.wait()


def play_drive(args) -> dict:
    """``ros sim --rate max`` and ``ros drive --controller wander``, two processes."""
    cli = [sys.executable, "-m", "turtlescout.cli"]
    with tempfile.TemporaryDirectory(prefix="ros_bridge_drive_") as tmp:
        sim = subprocess.Popen(
            [*cli, "ros", "sim", "--ros", args.ros, "--rate", "max",
             "--arena-seed", str(args.arena_seed), "--mapper", MAPPER,
             "--time-limit", str(args.time_limit), "--out", os.path.join(tmp, "run"),
             "--json", "--quiet"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
        drive = None
        try:
            clock = LineClock(sim.stderr, {"waiting": "waiting for a node",
                                           "joined": "a node joined"})
            if not clock.wait("waiting", NODE_WAIT_S):
                raise RuntimeError("ros sim never started waiting for a node")
            drive = subprocess.Popen(
                [*cli, "ros", "drive", "--ros", args.ros, "--controller", "wander",
                 "--mapper", "odometry", "--governor", "off",
                 "--time-limit", str(args.time_limit + 60)], start_new_session=True)
            if not clock.wait("joined", NODE_WAIT_S):
                raise RuntimeError("ros drive never joined")
            stdout, _ = sim.communicate(timeout=2 * args.time_limit + 120)
            clock.thread.join(5)
        finally:
            code = stop_process(sim)
            if drive is not None:
                with contextlib.suppress(subprocess.TimeoutExpired):
                    drive.wait(DRIVE_EXIT_S)
                stop_process(drive)
        lines = [line for line in stdout.splitlines() if line.startswith("{")]
        if code != 0 or not lines:
            raise RuntimeError(f"ros sim exited with code {code} (no metrics)")
        m = json.loads(lines[-1])
    waited = clock.times["joined"] - clock.times["waiting"]
    return {
        "status": m["status"], "error": None, "sim_time_s": m["sim_time_s"],
        "wall_time_s": m["wall_time_s"], "contest_wall_s": m["wall_time_s"] - waited,
        "realtime_factor": m["realtime_factor"], "startup_s": waited,
        "steps": round(m["sim_time_s"] * 10), "coverage": m["coverage"],
    }


def run_worker(args) -> None:
    play_fn = {"baseline": play_baseline, "node": play_node, "drive": play_drive}[args.worker]
    try:
        out = play_fn(args)
    except Exception as exc:
        out = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
    Path(args.result).write_text(json.dumps(out))


# -- the orchestrator ------------------------------------------------------------------


def check_python(python: str, module: str, hint: str) -> str:
    probe = subprocess.run([python, "-c", f"import {module}, turtlescout"],
                           capture_output=True, text=True)
    if probe.returncode != 0:
        last = (probe.stderr.strip().splitlines() or ["?"])[-1]
        sys.exit(f"ros_bridge: {python} cannot import {module} and turtlescout ({last}). "
                 f"{hint}")
    return python


def ros_python(gen: str, args) -> str:
    if gen == "1":
        if args.ros1_python:
            return check_python(args.ros1_python, "rospy", ROS1_HINT)
        if importlib.util.find_spec("rospy") is None:
            sys.exit(f"ros_bridge: {sys.executable} has no rospy. {ROS1_HINT}")
        return sys.executable
    python = args.ros2_python or os.environ.get(ROS2_PYTHON_VAR)
    if python:
        return check_python(python, "rclpy", ROS2_HINT)
    if importlib.util.find_spec("rclpy") is None:
        sys.exit(f"ros_bridge: {sys.executable} has no rclpy. {ROS2_HINT}")
    return sys.executable


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def ros1_master(home: str):
    """A private ``rosmaster --core`` on a free loopback port; its environment."""
    port = free_port()
    env = {"ROS_MASTER_URI": f"http://127.0.0.1:{port}", "ROS_IP": "127.0.0.1",
           "ROS_HOSTNAME": "127.0.0.1", "ROS_HOME": home, "ROS_LOG_DIR": home}
    with open(os.path.join(home, "master.log"), "w") as log:
        master = subprocess.Popen(["rosmaster", "--core", "-p", str(port)],
                                  env={**os.environ, **env}, stdout=log,
                                  stderr=subprocess.STDOUT, start_new_session=True)
    try:
        proxy = xmlrpc.client.ServerProxy(env["ROS_MASTER_URI"])
        deadline = time.monotonic() + 20
        while True:
            with contextlib.suppress(OSError):
                if proxy.getPid("/ros_bridge_benchmark")[0] == 1:
                    break
            if master.poll() is not None or time.monotonic() > deadline:
                sys.exit(f"ros_bridge: rosmaster on port {port} did not start "
                         f"(see {home}/master.log)")
            time.sleep(0.1)
        yield env
    finally:
        stop_process(master)


def run_row(python: str, worker: str, gen: str, args) -> dict:
    with tempfile.NamedTemporaryFile(suffix=".json", prefix="ros_bridge_") as result:
        cmd = [python, os.path.abspath(__file__), "--worker", worker, "--ros", gen,
               "--result", result.name, "--time-limit", str(args.time_limit),
               "--arena-seed", str(args.arena_seed)]
        print(f"ros_bridge: {worker} (ros {gen}, {python}) ...", file=sys.stderr, flush=True)
        try:
            code = subprocess.run(cmd, timeout=2 * args.time_limit + 300).returncode
        except subprocess.TimeoutExpired:
            return {"status": "failed", "error": "timed out"}
        text = Path(result.name).read_text()
    if not text:
        return {"status": "failed", "error": f"worker exited with code {code}"}
    return json.loads(text)


def fmt(value, spec: str, unit: str = "") -> str:
    return "-" if value is None or value != value else f"{value:{spec}}{unit}"


def summarize(name: str, runs: list[dict], base: dict | None) -> dict:
    good = [r for r in runs if r["status"] == "completed"]
    row = {"name": name, "runs": len(runs), "ok": len(good),
           "errors": sorted({r.get("error") or r["status"] for r in runs
                             if r["status"] != "completed"})}
    if not good:
        return row
    row["rtf"] = statistics.median(r["sim_time_s"] / r["contest_wall_s"] for r in good)
    row["rtf_all"] = statistics.median(r["realtime_factor"] for r in good)
    row["wall"] = statistics.median(r["contest_wall_s"] for r in good)
    starts = [r["startup_s"] for r in good if r.get("startup_s") is not None]
    row["startup"] = statistics.median(starts) if starts else None
    lat = [x for r in good for x in r.get("latencies_s", [])]
    if len(lat) >= 2:
        row["lat50"] = 1e3 * statistics.median(lat)
        row["lat95"] = 1e3 * statistics.quantiles(lat, n=100, method="inclusive")[94]
    if any("latencies_s" in r for r in good):
        row["misses"] = sum(r["steps"] - len(r["latencies_s"]) for r in good)
    if base is not None and base.get("rtf"):
        row["ratio"] = base["rtf"] / row["rtf"]
    return row


def print_table(rows: list[dict], pythons: dict[str, str], args) -> None:
    print(f"\nROS bridge cost: arena {args.arena_seed}, {MAPPER}, {args.time_limit:g} s sim "
          f"per contest, {args.repeats} repeat(s), {os.cpu_count()} CPUs")
    head = (f"{'row':<16}{'RTF':>8}{'RTF all':>9}{'wall s':>8}{'start-up s':>11}"
            f"{'lat p50':>9}{'lat p95':>9}{'misses':>8}"
            f"{'base/bridge':>13}  target")
    print(head)
    print("-" * len(head))
    for row in rows:
        baseline = row["name"].startswith("baseline")
        if "rtf" not in row:
            verdict = "" if baseline else "FAIL"
            print(f"{row['name']:<16}{'failed':>8}  {'; '.join(row['errors'])}  {verdict}")
            continue
        verdict = "" if baseline else ("PASS" if row["rtf"] >= TARGET_RTF else "FAIL")
        if row["ok"] < row["runs"]:
            verdict += f" ({row['runs'] - row['ok']} of {row['runs']} failed)"
        print(f"{row['name']:<16}{fmt(row['rtf'], '.1f', 'x'):>8}"
              f"{fmt(row['rtf_all'], '.1f', 'x'):>9}{fmt(row['wall'], '.1f'):>8}"
              f"{fmt(row.get('startup'), '.2f'):>11}{fmt(row.get('lat50'), '.3f'):>9}"
              f"{fmt(row.get('lat95'), '.3f'):>9}{fmt(row.get('misses'), 'd'):>8}"
              f"{fmt(row.get('ratio'), '.2f', 'x'):>13}  {verdict}")
    print("lat: ms from publishing a /scan to the node's next command (controller.latencies_s)")
    print(f"target >= {TARGET_RTF:.0f}x real time with a trivial node (PASS/FAIL on RTF, "
          "the contest without the node's start-up)")
    for gen, python in pythons.items():
        print(f"baseline (ros{gen}) and the ros{gen} rows ran with {python}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ros", choices=("1", "2", "both"), default="both")
    parser.add_argument("--time-limit", type=float, default=300.0, metavar="S")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--arena-seed", type=int, default=0)
    parser.add_argument("--no-drive", action="store_true",
                        help="skip the 'ros sim' + 'ros drive' rows")
    parser.add_argument("--ros1-python", default=None, metavar="PY",
                        help="interpreter with rospy (default: this one)")
    parser.add_argument("--ros2-python", default=None, metavar="PY",
                        help=f"interpreter with rclpy (default: ${ROS2_PYTHON_VAR}, else "
                             "this one)")
    parser.add_argument("--node", choices=("1", "2"), help=argparse.SUPPRESS)
    parser.add_argument("--worker", choices=("baseline", "node", "drive"),
                        help=argparse.SUPPRESS)
    parser.add_argument("--result", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.node:
        sys.exit(run_ros1_node() if args.node == "1" else run_ros2_node())
    if args.worker:
        run_worker(args)
        return
    gens = ["1", "2"] if args.ros == "both" else [args.ros]
    pythons = {gen: ros_python(gen, args) for gen in gens}
    os.environ["ROS_DOMAIN_ID"] = str(1 + os.getpid() % 100)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    workers = ["baseline", "node"] + ([] if args.no_drive else ["drive"])
    runs: dict[tuple[str, str], list[dict]] = {(g, w): [] for g in gens for w in workers}
    with tempfile.TemporaryDirectory(prefix="ros_bridge_home_") as home, \
            contextlib.ExitStack() as stack:
        if "1" in gens:
            os.environ.update(stack.enter_context(ros1_master(home)))
        for _ in range(args.repeats):
            for gen in gens:
                for worker in workers:
                    runs[gen, worker].append(run_row(pythons[gen], worker, gen, args))
    rows = []
    for gen in gens:
        base = summarize(f"baseline (ros{gen})", runs[gen, "baseline"], None)
        rows.append(base)
        rows.append(summarize(f"ros{gen} node", runs[gen, "node"], base))
        if not args.no_drive:
            rows.append(summarize(f"ros{gen} drive", runs[gen, "drive"], base))
    print_table(rows, pythons, args)


if __name__ == "__main__":
    main()
