"""`turtlescout run --live`: a Foxglove WebSocket client sees the map, scan and transforms."""

import asyncio
import json
import math
import socket
import threading

import pytest
import websockets

from turtlescout import play
from turtlescout.cli import main
from turtlescout.outputs import live as live_mod
from turtlescout.outputs.live import LiveObserver, Pacer, parse_speed
from turtlescout.world.model import Pose2D, World


def test_live_view_streams_map_scan_and_transforms(tmp_path, foxglove):
    out = tmp_path / "run"
    proc, url = foxglove.start_cli(tmp_path, "run", "--live", "--port", "0", "--speed", "2",
                          "--arena-seed", "3", "--time-limit", "30", "--out", str(out),
                          "--quiet")
    try:
        got = asyncio.run(foxglove.collect(url, until=foxglove.enough))
    finally:
        code = foxglove.stop(proc)
    assert code in (0, 130)
    assert (out / "report.html").is_file()

    grid = got["/map"][-1]
    assert grid["frame_id"] in ("odom", "map")
    assert grid["cell_size"]["x"] == pytest.approx(0.05)
    assert grid["cell_stride"] == 4 and grid["row_stride"] == 4 * grid["column_count"]
    assert [f["name"] for f in grid["fields"]] == ["red", "green", "blue", "alpha"]
    data = grid["data"]
    assert len(data) % grid["row_stride"] == 0 and len(data) > 4 * 100
    colours = {data[k:k + 4] for k in range(0, len(data), 4)}
    assert len(colours) == 3  # unknown, free, occupied

    scan = got["/scan"][-1]
    assert scan["frame_id"] == "camera_depth_frame"
    assert scan["start_angle"] == pytest.approx(-0.5216)
    assert scan["end_angle"] == pytest.approx(0.5243)
    ranges = scan["ranges"]
    assert len(ranges) == 640 and not any(math.isnan(r) for r in ranges)
    finite = [r for r in ranges if math.isfinite(r)]
    assert finite and all(0.4 < r < 5.0 / math.cos(0.53) for r in finite)

    tf = {(m["parent_frame_id"], m["child_frame_id"]): m for m in got["/tf"]}
    base = tf[("odom", "base_footprint")]
    q = base["rotation"]
    assert math.hypot(q.get("x", 0), q.get("y", 0), q.get("z", 0), q.get("w", 0)) == \
        pytest.approx(1.0)
    t = base.get("translation", {})
    assert math.hypot(t.get("x", 0.0), t.get("y", 0.0)) < 6.0
    static = got["/tf_static"][-1]["transforms"]
    assert {(s["parent_frame_id"], s["child_frame_id"]) for s in static} >= {("world", "map")}
    times = [m["_log_time"] for m in got["/scan"]]
    assert times == sorted(times) and times[-1] <= 30e9


def test_slow_and_vanished_clients_never_stall_the_run(foxglove):
    live = LiveObserver(port=0, announce=lambda line: None)
    url = f"ws://127.0.0.1:{live.port}"
    ready = threading.Event()
    done = threading.Event()

    async def clients():
        # A slow client: subscribes to everything, then never reads again.
        slow = await websockets.connect(url, subprotocols=[foxglove.SUBPROTOCOL], max_queue=1,
                                        max_size=None)
        await slow.recv()  # serverInfo
        adv = json.loads(await slow.recv())
        subs = [{"id": k + 1, "channelId": c["id"]} for k, c in enumerate(adv["channels"])]
        await slow.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        # A client that vanishes mid-run without closing.
        gone = await websockets.connect(url, subprotocols=[foxglove.SUBPROTOCOL], max_size=None)
        await gone.recv()
        await gone.recv()
        await gone.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        ready.set()
        while not isinstance(await gone.recv(), bytes):
            pass
        gone.transport.abort()
        while not done.is_set():
            await asyncio.sleep(0.05)
        slow.transport.abort()

    thread = threading.Thread(target=lambda: asyncio.run(clients()), daemon=True)
    thread.start()
    assert ready.wait(30)
    while not live.publisher.channels["/scan"].has_sinks():
        threading.Event().wait(0.01)
    try:
        rec = play(2, time_limit_s=20.0, observers=[live]).record
    finally:
        done.set()
        thread.join(10)
    assert rec.status == "completed"
    assert rec.sim_time_s == pytest.approx(20.0)


def test_pacer_sleeps_so_sim_time_runs_at_speed(monkeypatch):
    clock = [100.0]
    sleeps = []
    monkeypatch.setattr(live_mod.time, "perf_counter", lambda: clock[0])

    def sleep(s):
        sleeps.append(s)
        clock[0] += s

    monkeypatch.setattr(live_mod.time, "sleep", sleep)
    pacer = Pacer(2.0)
    for k in range(5):
        pacer.wait_until(0.1 * k)
    assert sleeps == pytest.approx([0.05] * 4)
    clock[0] += 10.0  # the run stalled: no sprint to catch up afterwards
    pacer.wait_until(0.5)
    pacer.wait_until(0.6)
    assert sleeps[4:] == pytest.approx([0.05])


def test_parse_speed():
    assert parse_speed("max") is None
    assert parse_speed("2.5") == 2.5


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--speed", "abc"], "--speed: expected a positive number or 'max', got 'abc'"),
        (["--speed", "0"], "--speed: expected a positive number or 'max'"),
        (["--live", "--host", "no.such.host.invalid"], "--live: cannot serve on"),
    ],
)
def test_bad_live_flags_exit_2_with_one_line(extra, message, tmp_path, capsys):
    assert main(["run", "--time-limit", "1", "--out", str(tmp_path / "r"), "--quiet",
                 *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
    assert not (tmp_path / "r").exists()


def test_port_in_use_exits_2_with_one_line(tmp_path, capsys):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main(["run", "--live", "--port", str(port), "--time-limit", "1",
                     "--out", str(tmp_path / "r"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--live: cannot serve on 127.0.0.1:{port}" in err[0], err


def test_live_bumps_are_the_referees_contact_episodes(foxglove, rooms):
    import foxglove as fg
    from foxglove.messages import SceneUpdate

    from turtlescout.msgs import Twist
    from turtlescout.outputs.live import FoxglovePublisher

    class Rammer:
        """Into the wall ahead, back off, and again; a low brick on the way."""

        def reset(self, info):
            pass

        def step(self, obs):
            return Twist(0.25 if obs.time % 10.0 < 4.0 else -0.25, 0.0)

    brick = rooms.box(0.9, 0.0, 0.1, 1.0, h=0.1, name="brick")  # ahead; a wall behind
    world = World((*rooms.walls(2.0, 3.0), brick), Pose2D(0.0, 0.0, 0.0), name="ram")
    publisher = FoxglovePublisher(fg.Context())
    result = play(world, Rammer(), "odometry", governor="off", time_limit_s=30.0,
                  observers=[publisher])
    data, _ = publisher.latched["/bumps"]
    update = foxglove.ProtoSchema(SceneUpdate.get_schema().data).decode(
        "foxglove.SceneUpdate", data)
    (entity,) = update["entities"]
    bumps = result.metrics["bumps"]
    assert len(bumps) >= 3 and {b["visible"] for b in bumps} == {True, False}
    assert len(entity["spheres"]) == len(bumps)
