"""Shared test helpers, as fixtures: small hand-built arenas, a frame recorder, an
explore run and a Foxglove WebSocket client. Tests never import each other's modules."""

import asyncio
import importlib.util
import json
import os
import re
import signal
import struct
import subprocess
import sys
import threading
import time
from base64 import b64decode
from pathlib import Path
from types import SimpleNamespace

import pytest
import websockets
from ros_fixtures import (  # noqa: F401 - fixtures of the ROS tests
    contest_node,
    ros1_env,
    rospy_available,
    underlay_node,
)

from turtlescout.world.model import Obstacle

if importlib.util.find_spec("rclpy") is None:  # no ROS 2 here: test_ros2.py runs them
    collect_ignore = ["ros2"]

# A suite started in the background by a non-interactive shell inherits SIGINT as
# ignored, and so would every child process; the Ctrl-C tests need it live. A handler
# (unlike "ignored") is reset to the default in a child at exec.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)


def box(x, y, sx, sy, h=0.6, name=""):
    """A box obstacle, 0.6 m high (visible) unless ``h`` says otherwise."""
    return Obstacle("box", x, y, h, size_x=sx, size_y=sy, name=name)


def walls(w=6.0, h=6.0):
    """The four 0.15 m boundary walls of a w-by-h interior centred on the origin."""
    return (box(0, h / 2 + 0.075, w + 0.3, 0.15), box(0, -h / 2 - 0.075, w + 0.3, 0.15),
            box(w / 2 + 0.075, 0, 0.15, h + 0.3), box(-w / 2 - 0.075, 0, 0.15, h + 0.3))


class Recorder:
    """A run observer keeping every StepFrame."""

    def __init__(self):
        self.frames = []

    def on_start(self, config):
        pass

    def on_step(self, frame):
        self.frames.append(frame)

    def on_end(self, record):
        pass


def explore(world, seconds):
    """Play ``world`` with a fresh frontier explorer; the record, the frames and it."""
    from turtlescout import play
    from turtlescout.robot.controllers.frontier import Frontier

    controller = Frontier()
    rec = Recorder()
    record = play(world, controller, time_limit_s=seconds, observers=[rec]).record
    return record, rec.frames, controller


TESTS = Path(__file__).parent
RUN_OUTPUTS = ("metrics.json", "map.pgm", "map.yaml", "trajectory.csv", "report.png",
               "report.html")


@pytest.fixture
def sample_controllers(monkeypatch):
    """``sample_controllers:Class`` importable, here and in the controllers' processes."""
    monkeypatch.syspath_prepend(str(TESTS))


def outputs_parse(out) -> dict:
    """Check that every file of the run folder ``out`` exists and parses; its metrics."""
    import numpy as np

    for name in RUN_OUTPUTS:
        assert (out / name).stat().st_size > 0, name
    rows = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1, ndmin=2)
    assert rows.shape[1] >= 12
    assert (out / "report.html").read_text().rstrip().endswith("</html>")
    return json.loads((out / "metrics.json").read_text())


def interrupt_run(*args: str, sig: int = signal.SIGINT, settle_s: float = 0.5):
    """Start ``turtlescout ARGS`` (``sample_controllers`` importable), wait until the
    contest runs (the progress bar shows coverage), send ``sig``; (rc, stdout, stderr)."""
    import time

    env = {**os.environ, "PYTHONPATH": str(TESTS)}
    proc = subprocess.Popen([sys.executable, "-m", "turtlescout.cli", *args], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    buf = ""
    while time.monotonic() < deadline and "coverage" not in buf and proc.poll() is None:
        buf += proc.stderr.read(1)
    time.sleep(settle_s)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    return proc.returncode, stdout, buf + stderr


@pytest.fixture
def interrupted():
    """``interrupted(*args, sig=..., settle_s=...)``: see :func:`interrupt_run`."""
    return interrupt_run


@pytest.fixture
def contained():
    """Skip (or fail, under TURTLESCOUT_REQUIRE_SANDBOX=1) where no sandbox can be made."""
    from turtlescout.sandbox import bwrap

    reason = bwrap.unusable_reason()
    if reason is not None:
        if os.environ.get("TURTLESCOUT_REQUIRE_SANDBOX") == "1":
            pytest.fail(f"no sandbox here: {reason} (TURTLESCOUT_REQUIRE_SANDBOX=1)",
                        pytrace=False)
        pytest.skip(f"no sandbox here: {reason}")


@pytest.fixture
def outputs():
    """``outputs(folder)``: every output of a run folder exists and parses; its metrics."""
    return outputs_parse


@pytest.fixture
def brick_world(tmp_path):
    """A world file: a 4 x 4 m room with a low brick wall (invisible to the scan) 1 m
    ahead of the start."""
    from turtlescout.world.files import save_world
    from turtlescout.world.model import Pose2D, World

    world = World(name="brick", obstacles=(*walls(4, 4), box(1.3, 0, 0.2, 2.0, h=0.1,
                                                             name="bricks")),
                  start=Pose2D(0, 0, 0))
    save_world(world, tmp_path / "brick.yaml")
    return tmp_path / "brick.yaml"


@pytest.fixture
def rooms():
    """``box``, ``walls``, ``Recorder`` and ``explore``: hand-built arenas and runs."""
    return SimpleNamespace(box=box, walls=walls, Recorder=Recorder, explore=explore)


# -- a Foxglove WebSocket client, for the live view and the replay ---------------------------

SUBPROTOCOL = "foxglove.sdk.v1"
WANTED = ("/map", "/scan", "/tf", "/tf_static")
# Protobuf field types of fixed size: double, float, fixed64, fixed32, sfixed32, sfixed64.
FIXED = {1: "d", 2: "f", 6: "Q", 7: "I", 15: "i", 16: "q"}


# -- a minimal protobuf reader, driven by the FileDescriptorSet a channel advertises ---------


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    shift = value = 0
    while True:
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << shift
        if not b & 0x80:
            return value, i
        shift += 7


def wire_fields(buf: bytes):
    """(field number, wire type, raw value) of every field in a protobuf message."""
    i = 0
    while i < len(buf):
        key, i = _varint(buf, i)
        num, wt = key >> 3, key & 7
        if wt == 0:
            v, i = _varint(buf, i)
        elif wt == 1:
            v, i = buf[i:i + 8], i + 8
        elif wt == 2:
            n, i = _varint(buf, i)
            v, i = buf[i:i + n], i + n
        elif wt == 5:
            v, i = buf[i:i + 4], i + 4
        else:
            raise ValueError(f"wire type {wt}")
        yield num, wt, v


class ProtoSchema:
    """Decodes messages of a ``protobuf`` channel into dicts, by field name."""

    def __init__(self, descriptor_set: bytes):
        self.messages: dict[str, dict[int, tuple[str, int, str, bool]]] = {}
        for num, _, file_bytes in wire_fields(descriptor_set):
            if num != 1:
                continue
            f = list(wire_fields(file_bytes))
            package = next((v.decode() for n, _, v in f if n == 2), "")
            for n, _, msg in f:
                if n == 4:
                    self._add(package, msg)

    def _add(self, scope: str, msg: bytes) -> None:
        fields = list(wire_fields(msg))
        name = next(v.decode() for n, _, v in fields if n == 1)
        full = f"{scope}.{name}" if scope else name
        table = self.messages[full] = {}
        for n, _, fd in fields:
            if n == 2:
                d = {k: v for k, _, v in wire_fields(fd)}
                table[d[3]] = (d[1].decode(), d[5], d.get(6, b"").decode().lstrip("."),
                               d.get(4) == 3)
            elif n == 3:
                self._add(full, fd)

    def decode(self, type_name: str, buf: bytes) -> dict:
        table = self.messages.get(type_name, {})
        out: dict = {}
        for num, wt, raw in wire_fields(buf):
            if num not in table:
                continue
            name, ftype, sub, repeated = table[num]
            if ftype in FIXED and wt == 2:  # packed fixed-size numbers
                fmt = FIXED[ftype]
                values = list(struct.unpack(f"<{len(raw) // struct.calcsize(fmt)}{fmt}", raw))
            else:
                values = [self._scalar(ftype, sub, raw)]
            if repeated:
                out.setdefault(name, []).extend(values)
            else:
                out[name] = values[0]
        return out

    def _scalar(self, ftype: int, sub: str, raw):
        if ftype in FIXED:
            return struct.unpack(f"<{FIXED[ftype]}", raw)[0]
        if ftype == 9:
            return raw.decode()
        if ftype == 11:
            return self.decode(sub, raw)
        if ftype == 12:
            return bytes(raw)
        return raw  # varints: ints, enums, bools


# -- a Foxglove WebSocket client -------------------------------------------------------------


async def collect(url: str, topics=WANTED, until=None, timeout: float = 60.0) -> dict:
    """Subscribe to ``topics``; return {topic: [decoded messages]} once ``until`` says so."""
    got: dict[str, list] = {t: [] for t in topics}
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None,
                                  close_timeout=0.5) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        subs: dict[int, tuple[str, str, ProtoSchema]] = {}

        async def run():
            while True:
                msg = await ws.recv()
                if isinstance(msg, str):
                    m = json.loads(msg)
                    if m["op"] == "advertise":
                        new = []
                        for ch in m["channels"]:
                            if ch["topic"] in topics and ch["encoding"] == "protobuf":
                                sid = len(subs) + 1
                                subs[sid] = (ch["topic"], ch["schemaName"],
                                             ProtoSchema(b64decode(ch["schema"])))
                                new.append({"id": sid, "channelId": ch["id"]})
                        if new:
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
                    continue
                if msg[0] != 1:  # 1: message data
                    continue
                sid, log_time = struct.unpack_from("<IQ", msg, 1)
                topic, schema_name, schema = subs[sid]
                decoded = schema.decode(schema_name, msg[13:])
                decoded["_log_time"] = log_time
                got[topic].append(decoded)
                if until(got):
                    return

        await asyncio.wait_for(run(), timeout)
    return got


def enough(got: dict) -> bool:
    pairs = {(m.get("parent_frame_id"), m.get("child_frame_id")) for m in got["/tf"]}
    return (bool(got["/map"]) and bool(got["/scan"]) and bool(got["/tf_static"])
            and {("map", "odom"), ("odom", "base_footprint")} <= pairs)


def start_cli(tmp_path, *args) -> tuple[subprocess.Popen, str]:
    """Start ``turtlescout`` in a child process; return it and the ws:// URL it announced."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "turtlescout.cli", *args], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    for line in proc.stderr:
        m = re.search(r"(ws://127\.0\.0\.1:\d+)", line)
        if m:
            threading.Thread(target=proc.stderr.read, daemon=True).start()  # keep draining
            return proc, m.group(1)
    proc.wait()
    raise AssertionError(f"no live-view link announced (exit {proc.returncode})")


def wait_for_a_line(path: Path, timeout_s: float = 120.0) -> None:
    """Wait until the file ``path`` holds something (a sweep's first result), at most
    ``timeout_s``; the caller asserts what it needs."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not (path.is_file() and path.read_text()):
        time.sleep(0.05)


def stop(proc: subprocess.Popen) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()




@pytest.fixture
def foxglove():
    """A minimal Foxglove WebSocket client: ``collect``, ``enough``, ``ProtoSchema``, and
    ``start_cli``/``stop`` for a ``turtlescout`` child process serving one."""
    return SimpleNamespace(SUBPROTOCOL=SUBPROTOCOL, WANTED=WANTED, ProtoSchema=ProtoSchema,
                           collect=collect, enough=enough, start_cli=start_cli, stop=stop)


# -- the fast subset: `python3 -m pytest -m "not slow"` (docs/testing.md) ---------------------

# Whole files marked slow: they build or start ROS nodes (where ROS is there to run them).
SLOW_FILES = ("test_ros1.py", "test_ros2.py", "test_kobuki_msgs.py", "ros2/",
              "test_grade_ros.py")
# The tests that took 6 s or more on 2 busy cores (every case of a parametrized one), and
# those whose long module fixture only slow tests share otherwise.
SLOW_TESTS = {
    "test_grade.py": (
        "test_a_class_is_graded_ranked_and_resumed",
        "test_an_edited_submission_is_built_and_played_anew",
        "test_limits_and_leftover_processes",
        "test_a_wall_clock_limit_ends_a_hung_run",
        "test_the_leaderboard_sorts_and_its_links_open",
        "test_a_dask_cluster_grades_as_local_workers_do",
        "test_a_stopped_grading_resumes",
    ),
    "test_api.py": (
        "test_same_seed_same_run",
    ),
    "test_bench.py": (
        "test_dask_local_cluster_gives_the_same_results_as_local_processes",
        "test_failing_and_hung_controllers_are_recorded_and_the_others_complete",
        "test_rerun_skips_done_jobs_and_report_rebuilds_the_summary",
        "test_sigterm_midway_then_rerun_finishes_the_rest",
        "test_small_sweep_writes_every_file_with_consistent_counts",
    ),
    "test_bench_hardening.py": (
        "test_a_killed_bench_leaves_no_lock_behind",
        "test_a_resumed_sweep_with_another_governor_or_scan_noise_plays_again",
        "test_a_second_bench_into_the_same_folder_exits_2_naming_the_first",
        "test_a_stopped_worker_is_caught_by_the_job_timeout",
        "test_a_stopped_worker_is_caught_without_a_job_timeout",
        "test_one_bad_world_in_a_folder_is_that_jobs_error_and_the_others_play",
    ),
    "test_cli.py": (
        "test_ctrl_c_ends_cleanly_with_all_outputs",
        "test_faulty_controller_still_yields_all_outputs",
        "test_run_writes_every_output_and_json_last_line",
        "test_same_seed_same_run",
    ),
    "test_controller_reference.py": (
        "test_a_controller_written_from_the_reference_plays",
    ),
    "test_families.py": (
        "test_blind_start",
        "test_cluttered",
        "test_corridors",
        "test_deterministic_named_and_round_trips",
        "test_lowwall_heavy",
        "test_rounding_start_and_reach",
        "test_small",
        "test_thin_walls",
    ),
    "test_frontier.py": (
        "test_does_not_chase_a_frontier_behind_a_gap_narrower_than_the_robot",
        "test_explores_what_is_behind_a_narrow_field_of_view_start",
        "test_goal_does_not_flip_flop_between_two_equal_frontiers",
        "test_low_wall_across_a_passage_is_bumped_marked_and_planned_around",
    ),
    "test_frontier_starts.py": (
        "test_explores_from_a_corner_facing_it",
        "test_explores_from_a_start_facing_an_obstacle_in_the_blind_zone",
        "test_explores_from_a_start_touching_a_low_wall",
        "test_explores_from_the_end_of_a_narrow_dead_end",
    ),
    "test_gazebo.py": (
        "test_frontier_explores_a_saved_room",
    ),
    "test_gmapping_corridor.py": (
        "test_a_gyro_covariance_holds_the_heading_through_a_u_turn",
    ),
    "test_gmapping_faithful.py": (
        "test_a_faithful_run_names_its_mapper_and_profile",
        "test_optimize_is_gmappings_hill_climb",
    ),
    "test_gym.py": (
        "test_async_vector_env_of_two_steps_in_batches",
    ),
    "test_hardening.py": (
        "test_a_controller_that_exits_or_misbehaves_is_a_controller_error",
        "test_sigterm_is_an_interruption_with_every_output_and_a_closed_mcap",
    ),
    "test_html_report.py": (
        "test_replay_in_headless_chromium",
        "test_report_is_one_self_contained_file",
    ),
    "test_isolated.py": (
        "test_a_controller_cannot_print_on_the_contests_stdout",
        "test_the_frontier_explorer_plays_the_same_in_its_own_process",
    ),
    "test_isolated_mapper.py": (
        "test_a_user_mapper_plays_the_same_in_its_own_process",
        "test_a_user_mapper_that_dies_hangs_or_answers_nonsense_is_a_controller_error",
        "test_a_user_mapper_that_raises_is_a_controller_error",
    ),
    "test_live.py": (
        "test_live_view_streams_map_scan_and_transforms",
    ),
    "test_live_hardening.py": (
        "test_run_live_stderr_stays_clean_when_a_client_leaves",
    ),
    "test_mcap.py": (
        "test_a_killed_run_leaves_the_chunks_written_so_far",
        "test_interrupted_run_leaves_a_complete_recording",
        "test_recording_holds_every_channel_with_plausible_counts_in_time_order",
    ),
    "test_readme.py": (
        "test_readme_python_api_example_runs",
    ),
    "test_referee_tamper.py": (
        "test_honest_bumping_and_scraping_is_not_tampering",
    ),
    "test_rosbag_record.py": (
        "test_a_killed_run_leaves_a_bag_that_rosbag_reindex_repairs",
        "test_an_interrupted_run_leaves_a_closed_bag",
        "test_cli_records_a_ros1_bag_and_a_ros2_bag_inside_out",
    ),
    "test_run_safety.py": (
        "test_a_controller_outside_the_sandbox_that_signals_the_contest_loses_nothing",
        "test_a_recording_inside_the_run_folder_survives_a_rerun",
        "test_a_reused_out_folder_keeps_no_stale_output_but_keeps_the_users_files",
        "test_a_signal_while_the_outputs_are_written_waits_for_them",
        "test_a_terminal_that_hangs_up_ends_the_run_with_129_and_every_output",
        "test_only_a_time_within_the_contest_is_recorded_as_explored_at",
        "test_sighup_ends_a_cli_run_with_129_and_every_output",
        "test_signals_whose_default_kills_end_the_contest_as_interrupted",
    ),
    "test_sandbox.py": (
        "test_5_signals_cannot_touch_the_contest",
        "test_a_cpu_hog_hits_the_cpu_time_limit",
    ),
    "test_sim.py": (
        "test_odometry_realistic_drifts_at_least_one_percent",
    ),
    "test_team7.py": (
        "test_dead_end_leaves_the_way_it_came",
    ),
    "test_world_hardening.py": (
        "test_a_deeply_nested_collada_mesh_is_skipped",
        "test_devices_and_pipes_are_refused",
        "test_too_many_obstacles_in_yaml",
        "test_user_text_is_drawn_as_it_is",
    ),
    "test_world_limits.py": (
        "test_fuzzed_world_files_load_or_fail_in_one_line",
    ),
}


def pytest_collection_modifyitems(config, items):
    """Mark the tests of SLOW_FILES and SLOW_TESTS ``slow``, and put their files first."""
    for item in items:
        if not item.path.is_relative_to(TESTS):
            continue
        where = item.path.relative_to(TESTS).as_posix()
        name = getattr(item, "originalname", item.name)
        if where.startswith(SLOW_FILES) or name in SLOW_TESTS.get(where, ()):
            item.add_marker(pytest.mark.slow)
    # SLOW_FILES first, then the other files with slow tests: the workers (``-n 2 --dist
    # loadfile``) take files in this order, and a long file left for last keeps one worker
    # busy alone.
    def order(item: pytest.Item) -> tuple[bool, bool]:
        where = item.path.relative_to(TESTS).as_posix() if item.path.is_relative_to(TESTS) else ""
        return not where.startswith(SLOW_FILES), item.path not in long_files

    long_files = {item.path for item in items if item.get_closest_marker("slow")}
    items.sort(key=order)
