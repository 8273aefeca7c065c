"""The live view's hardening: quiet client disconnects, a bounded --port and --speed."""

import asyncio
import json
import logging
import os
import re
import subprocess
import sys
import time

import pytest
import websockets

from turtlescout.cli import main
from turtlescout.commands.common import port
from turtlescout.outputs.live import MIN_SPEED, LiveObserver, parse_speed


def test_a_client_that_subscribes_and_leaves_leaves_no_callback_failures(foxglove, capfd,
                                                                        caplog):
    # The SDK reports a failed listener callback through logging (foxglove_py.websocket),
    # which reaches stderr when nothing else handles it.
    caplog.set_level(logging.WARNING)
    live = LiveObserver(port=0, announce=lambda line: None)
    url = f"ws://127.0.0.1:{live.port}"

    async def client():
        async with websockets.connect(url, subprotocols=[foxglove.SUBPROTOCOL],
                                      max_size=None, close_timeout=0.5) as ws:
            json.loads(await ws.recv())  # serverInfo
            adv = json.loads(await ws.recv())
            subs = [{"id": k + 1, "channelId": c["id"]} for k, c in enumerate(adv["channels"])]
            await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
            await ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": [1]}))
            await asyncio.sleep(0.3)
        # and one that vanishes without a close
        ws = await websockets.connect(url, subprotocols=[foxglove.SUBPROTOCOL], max_size=None)
        await ws.recv()
        adv = json.loads(await ws.recv())
        subs = [{"id": k + 1, "channelId": c["id"]} for k, c in enumerate(adv["channels"])]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        await asyncio.sleep(0.3)
        ws.transport.abort()
        return len(subs)

    try:
        channels = asyncio.run(client())
        assert channels >= 14
        assert live._subscribed.is_set()  # on_subscribe still does its job
        time.sleep(0.5)  # the server's callbacks for the leaving clients
    finally:
        live.server.stop()
    logged = [r.getMessage() for r in caplog.records]
    assert not [m for m in logged if "Callback failed" in m or "AttributeError" in m], logged
    err = capfd.readouterr().err
    assert "Callback failed" not in err and "AttributeError" not in err, err


def test_run_live_stderr_stays_clean_when_a_client_leaves(tmp_path, foxglove):
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "turtlescout.cli", "run", "--live", "--port", "0", "--speed", "1",
         "--arena-seed", "0", "--time-limit", "30", "--out", str(tmp_path / "run"), "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        head = []
        for line in proc.stderr:
            head.append(line)
            url = re.search(r"ws://127\.0\.0\.1:\d+", line)
            if url:
                break
        assert url, head
        # subscribes to /map, /scan, /tf, /tf_static; leaves once it has a scan
        got = asyncio.run(foxglove.collect(url.group(0), until=lambda got: got["/scan"]))
        assert got["/scan"]
        time.sleep(1.0)  # the server's callbacks for the client that left
    finally:
        foxglove.stop(proc)
    err = "".join(head) + proc.stderr.read()
    assert "Callback failed" not in err and "Traceback" not in err, err


def test_port_type_takes_0_to_65535():
    assert port("0") == 0 and port("8765") == 8765 and port("65535") == 65535


@pytest.mark.parametrize("command", [["run", "--time-limit", "1", "--quiet"],
                                     ["replay", "nowhere.mcap"]])
@pytest.mark.parametrize(("value", "message"), [
    ("70000", "argument --port: must be a port number from 0 to 65535, got 70000"),
    ("65536", "argument --port: must be a port number from 0 to 65535, got 65536"),
    ("-1", "argument --port: must be a port number from 0 to 65535, got -1"),
    ("http", "argument --port: invalid port value: 'http'"),
])
def test_a_port_out_of_range_exits_2_with_one_error_line(command, value, message, tmp_path,
                                                          monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        main([*command, "--live", f"--port={value}"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "OverflowError" not in err
    assert err.strip().splitlines()[-1] == f"turtlescout {command[0]}: error: {message}"
    assert not list(tmp_path.iterdir())


def test_parse_speed_bounds():
    assert parse_speed(str(MIN_SPEED)) == MIN_SPEED == 1e-3
    assert parse_speed("1e6") == 1e6
    for text in ("1e-300", "5e-324", "0.0009"):
        with pytest.raises(Exception, match=r"must be at least 0\.001"):
            parse_speed(text)


@pytest.mark.parametrize("command", [["run", "--time-limit", "1", "--quiet", "--out", "r"],
                                     ["replay", "nowhere.mcap"]])
@pytest.mark.parametrize("speed", ["1e-300", "0.0001"])
def test_a_speed_too_small_to_pace_exits_2_with_one_line(command, speed, tmp_path, monkeypatch,
                                                          capsys):
    monkeypatch.chdir(tmp_path)
    assert main([*command, "--speed", speed]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"turtlescout: error: --speed: must be at least 0.001 (times real time) "
                   f"or 'max', got '{speed}'"], err
    assert not (tmp_path / "r" / "metrics.json").exists()  # no contest
