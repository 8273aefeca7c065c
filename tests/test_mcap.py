"""`turtlescout run --record`: an MCAP with every channel, readable even after Ctrl-C."""

import asyncio
import json
import signal
import subprocess
import sys
import time

import pytest
from mcap.reader import SeekingReader

from turtlescout.cli import main
from turtlescout.outputs.live import TOPICS
from turtlescout.outputs.mcap_record import read_recording_info

TIME_LIMIT = 20.0
SCHEMAS = {
    "/map": "foxglove.Grid", "/scan": "foxglove.LaserScan", "/tf": "foxglove.FrameTransform",
    "/tf_static": "foxglove.FrameTransforms", "/pose": "foxglove.PoseInFrame",
    "/path": "foxglove.PosesInFrame", "/truth/arena": "foxglove.SceneUpdate",
    "/truth/pose": "foxglove.PoseInFrame", "/truth/path": "foxglove.PosesInFrame",
    "/bumps": "foxglove.SceneUpdate", "/robot": "foxglove.SceneUpdate", "/log": "foxglove.Log",
    "/cmd_vel": "turtlescout.Twist", "/coverage": "turtlescout.Coverage",
}


def read_all(path):
    """(summary, [(topic, schema name, log_time, data)]) in file order."""
    with open(path, "rb") as f:
        reader = SeekingReader(f)
        summary = reader.get_summary()
        msgs = [(c.topic, s.name if s else "", m.log_time, m.data)
                for s, c, m in reader.iter_messages(log_time_order=False)]
    return summary, msgs


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("rec")
    path = tmp / "run.mcap"
    assert main(["run", "--arena-seed", "1", "--time-limit", str(TIME_LIMIT), "--out",
                 str(tmp / "run"), "--quiet", "--record", str(path)]) == 0
    return path


def test_recording_holds_every_channel_with_plausible_counts_in_time_order(recording, foxglove):
    summary, msgs = read_all(recording)
    topics = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert topics == SCHEMAS
    assert set(SCHEMAS) == {t.name for t in TOPICS}
    counts = {t: 0 for t in SCHEMAS}
    for topic, *_ in msgs:
        counts[topic] += 1
    steps = round(TIME_LIMIT * 10)
    assert summary.statistics.message_count == len(msgs)
    assert counts["/scan"] == counts["/pose"] == counts["/truth/pose"] == steps
    assert counts["/tf"] == 2 * steps  # map -> odom and odom -> base_footprint
    assert counts["/tf_static"] == counts["/truth/arena"] == counts["/robot"] == 1
    assert TIME_LIMIT / 0.5 / 2 <= counts["/map"] <= TIME_LIMIT / 0.5 + 2
    assert TIME_LIMIT <= counts["/path"] <= TIME_LIMIT + 2
    assert counts["/coverage"] == TIME_LIMIT and counts["/log"] >= 2
    times = [t for _, _, t, _ in msgs]
    assert times == sorted(times)
    assert times[0] == 0 and times[-1] <= TIME_LIMIT * 1e9

    schemas = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
    grid_schema = foxglove.ProtoSchema(schemas["/map"].data)
    last_grid = [d for topic, _, _, d in msgs if topic == "/map"][-1]
    grid = grid_schema.decode("foxglove.Grid", last_grid)
    assert grid["frame_id"] == "map" and len(grid["data"]) == grid["row_stride"] * (
        len(grid["data"]) // grid["row_stride"])
    logs = [foxglove.ProtoSchema(schemas["/log"].data).decode("foxglove.Log", d)["message"]
            for topic, _, _, d in msgs if topic == "/log"]
    assert logs[0].startswith("start: frontier") and logs[-1].startswith("end: completed")
    cmd = json.loads(next(d for topic, _, _, d in msgs if topic == "/cmd_vel"))
    assert set(cmd) == {"linear_x", "angular_z"}


def has_scans(path) -> bool:
    """Whether a recording being written already holds a readable chunk of scans."""
    if not path.exists() or path.stat().st_size < 20_000:
        return False
    topics = read_recording_info(path).topics
    return "/scan" in topics and topics["/scan"].count > 10


def record_until_a_chunk_is_written(path, out, sig) -> subprocess.Popen:
    """Record a long paced run, and send ``sig`` once the first chunk is on disk."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "turtlescout.cli", "run", "--record", str(path), "--speed", "20",
         "--time-limit", "900", "--out", str(out), "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60
        while not has_scans(path) and proc.poll() is None:
            assert time.monotonic() < deadline, "the recording never grew"
            time.sleep(0.2)  # waiting for the first flushed chunk, not timing anything
        proc.send_signal(sig)
        proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc


def test_interrupted_run_leaves_a_complete_recording(tmp_path):
    path, out = tmp_path / "cut.mcap", tmp_path / "run"
    proc = record_until_a_chunk_is_written(path, out, signal.SIGINT)
    assert proc.returncode == 130
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "interrupted"
    assert (out / "report.html").is_file()
    summary, msgs = read_all(path)  # the summary is there: the file was closed properly
    assert summary.statistics.message_count == len(msgs) > 0
    times = [t for _, _, t, _ in msgs]
    assert times == sorted(times)
    assert times[-1] <= (metrics["sim_time_s"] + 0.2) * 1e9
    topics = {topic for topic, *_ in msgs}
    assert {"/map", "/scan", "/tf", "/tf_static", "/truth/arena", "/log"} <= topics
    assert any(topic == "/log" for topic, *_ in msgs[-20:])  # the "end: interrupted" line


def test_a_killed_run_leaves_the_chunks_written_so_far(tmp_path):
    path = tmp_path / "killed.mcap"
    proc = record_until_a_chunk_is_written(path, tmp_path / "run", signal.SIGKILL)
    assert proc.returncode == -signal.SIGKILL
    info = read_recording_info(path)
    assert not info.complete
    assert info.topics["/tf_static"].count == 1 and info.topics["/scan"].count > 10
    assert info.duration_s > 1.0


def test_a_recording_cut_short_is_read_up_to_the_cut(recording, tmp_path):
    data = recording.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    full, part = read_recording_info(recording), read_recording_info(cut)
    assert full.complete and not part.complete
    n_full = sum(t.count for t in full.topics.values())
    n_part = sum(t.count for t in part.topics.values())
    assert 0 < n_part < n_full
    assert part.topics["/tf_static"].count == 1


def test_replay_serves_a_recording_to_foxglove(recording, tmp_path, foxglove):
    proc, url = foxglove.start_cli(tmp_path, "replay", str(recording.parent), "--live",
                                   "--port", "0", "--speed", "5")
    try:
        got = asyncio.run(foxglove.collect(url, until=foxglove.enough))
    finally:
        code = foxglove.stop(proc)
    assert code == 130
    assert got["/map"][-1]["frame_id"] == "map"
    assert len(got["/scan"][-1]["ranges"]) == 640


def test_replay_without_live_summarises(recording, capsys):
    assert main(["replay", str(recording)]) == 0
    out = capsys.readouterr().out
    assert f"{recording}: " in out and "14 topics" in out
    assert "/scan" in out and "foxglove.LaserScan" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["replay", "missing.mcap", "--live"], "missing.mcap: file not found"),
        (["replay", "empty", "--live"], "empty: no .mcap recording in this folder"),
        (["replay", "notes.mcap"], "notes.mcap: not an MCAP file"),
        (["replay", "notes.mcap", "--live", "--speed", "fast"], "--speed: expected"),
        (["run", "--record", "nodir/run.mcap"], "--record: nodir/run.mcap: directory nodir"),
        (["run", "--record", "run.txt"], "--record: run.txt: expected a file name ending in"),
    ],
)
def test_bad_recording_input_exits_2_with_one_line(argv, message, tmp_path, monkeypatch,
                                                   capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "notes.mcap").write_text("not a recording\n")
    (tmp_path / "empty").mkdir()
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err
