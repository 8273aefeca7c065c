"""`turtlescout run --live`: a Foxglove WebSocket client sees the map, scan and transforms."""

import asyncio
import json
import math
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import threading
from base64 import b64decode

import pytest
import websockets
from procs import sigint_default

from turtlescout.cli import main
from turtlescout.contest.runner import RunConfig, play
from turtlescout.outputs import live as live_mod
from turtlescout.outputs.live import LiveObserver, Pacer, parse_speed
from turtlescout.world.generator import generate_arena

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
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=sigint_default)
    for line in proc.stderr:
        m = re.search(r"(ws://127\.0\.0\.1:\d+)", line)
        if m:
            threading.Thread(target=proc.stderr.read, daemon=True).start()  # keep draining
            return proc, m.group(1)
    proc.wait()
    raise AssertionError(f"no live-view link announced (exit {proc.returncode})")


def stop(proc: subprocess.Popen) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()


def test_live_view_streams_map_scan_and_transforms(tmp_path):
    out = tmp_path / "run"
    proc, url = start_cli(tmp_path, "run", "--live", "--port", "0", "--speed", "2",
                          "--arena-seed", "3", "--time-limit", "30", "--out", str(out),
                          "--quiet")
    try:
        got = asyncio.run(collect(url, until=enough))
    finally:
        code = stop(proc)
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


def test_slow_and_vanished_clients_never_stall_the_run():
    live = LiveObserver(port=0, announce=lambda line: None)
    url = f"ws://127.0.0.1:{live.port}"
    ready = threading.Event()
    done = threading.Event()

    async def clients():
        # A slow client: subscribes to everything, then never reads again.
        slow = await websockets.connect(url, subprotocols=[SUBPROTOCOL], max_queue=1,
                                        max_size=None)
        await slow.recv()  # serverInfo
        adv = json.loads(await slow.recv())
        subs = [{"id": k + 1, "channelId": c["id"]} for k, c in enumerate(adv["channels"])]
        await slow.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        # A client that vanishes mid-run without closing.
        gone = await websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None)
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
        rec = play(RunConfig(world=generate_arena(2), time_limit_s=20.0), observers=[live])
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
