"""MCAP recordings of a run, and serving them again to Foxglove.

:class:`McapRecorder` writes the channels of :mod:`turtlescout.outputs.live` to an
MCAP file while the run plays. It finishes a chunk every few seconds of wall time,
so a run killed outright still leaves most of its data readable; ``on_end`` (which
``play`` calls even for an interrupted run) closes the file properly.
"""

from __future__ import annotations

import struct
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import foxglove
from foxglove.mcap import MCAPWriteOptions

from turtlescout.errors import InputError
from turtlescout.outputs.live import (
    LATCHED,
    FoxglovePublisher,
    Pacer,
    announce_link,
    start_live_server,
    stderr_line,
)

if TYPE_CHECKING:
    from turtlescout.contest.observers import StepFrame
    from turtlescout.contest.records import RunConfig, RunRecord

MCAP_MAGIC = b"\x89MCAP0\r\n"
# A chunk is finished every FLUSH_PERIOD_S of wall time, or at CHUNK_SIZE bytes before
# compression. Smaller chunks lose less to a hard kill but compress worse: a 900 s
# contest recorded at real time takes ~16 MB this way, ~50 MB flushing every second.
FLUSH_PERIOD_S = 5.0
CHUNK_SIZE = 8 << 20


def check_record_path(path: Path) -> Path:
    """A path ``--record`` can write to, or a one-line :class:`InputError`.

    By the suffix: ``.mcap`` (this module's Foxglove recording), ``.bag``, ``.rosbag2``
    or none (a ROS bag: :func:`turtlescout.outputs.rosbag_record.check_rosbag_path`).
    """
    path = Path(path)
    if path.suffix.lower() != ".mcap":
        from turtlescout.outputs.rosbag_record import bag_format, check_rosbag_path

        if bag_format(path) is not None:
            return check_rosbag_path(path)
        raise InputError(f"{path}: expected a file name ending in .mcap or .bag, "
                         f"or a folder DIR.rosbag2")
    return check_mcap_path(path)


def check_mcap_path(path: Path) -> Path:
    """A path an MCAP recording can be written to, or a one-line :class:`InputError`."""
    path = Path(path)
    if path.suffix.lower() != ".mcap":
        raise InputError(f"{path}: expected a file name ending in .mcap")
    if not path.parent.is_dir():
        raise InputError(f"{path}: directory {path.parent} does not exist")
    if path.is_dir():
        raise InputError(f"{path}: is a directory")
    return path


class McapRecorder:
    """Records a run to ``path`` (created, or overwritten) with the live view's channels."""

    def __init__(self, path: Path, flush_period_s: float = FLUSH_PERIOD_S):
        self.path = check_mcap_path(path)
        self.flush_period_s = flush_period_s
        self.context = foxglove.Context()
        options = MCAPWriteOptions(chunk_size=CHUNK_SIZE)
        try:
            self.writer = foxglove.open_mcap(self.path, allow_overwrite=True,
                                             context=self.context, writer_options=options)
        except OSError as exc:
            raise InputError(f"{path}: {exc.strerror or exc}") from None
        self.publisher = FoxglovePublisher(self.context)
        self._last_flush = time.perf_counter()
        self._closed = False

    def on_start(self, config: RunConfig) -> None:
        self.publisher.on_start(config)
        self.writer.write_metadata("turtlescout", {
            "controller": config.controller_name, "mapper": config.mapper_name,
            "world": config.world.source or config.world.name, "seed": str(config.seed),
            "odometry_noise": config.odometry_noise, "time_limit_s": str(config.time_limit_s),
        })

    def on_step(self, frame: StepFrame) -> None:
        self.publisher.on_step(frame)
        now = time.perf_counter()
        if now - self._last_flush >= self.flush_period_s:
            self.writer.flush()
            self._last_flush = now

    def on_end(self, record: RunRecord) -> None:
        try:
            self.publisher.on_end(record)
        finally:
            self.close()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.writer.close()


# -- reading and re-serving -----------------------------------------------------------------


@dataclass
class TopicInfo:
    """One topic of a recording: schema name ("" if none), message encoding, message count."""

    topic: str
    schema: str
    encoding: str
    count: int = 0


@dataclass
class RecordingInfo:
    """What a recording holds. ``complete`` is False for a file cut short."""

    path: Path
    topics: dict[str, TopicInfo] = field(default_factory=dict)
    start_ns: int | None = None
    end_ns: int | None = None
    complete: bool = True

    @property
    def duration_s(self) -> float:
        if self.start_ns is None or self.end_ns is None:
            return 0.0
        return (self.end_ns - self.start_ns) / 1e9


def find_recording(source: Path) -> Path:
    """The MCAP file named, or the one inside a run folder."""
    source = Path(source)
    if source.is_dir():
        found = sorted(source.glob("*.mcap"), key=lambda p: p.stat().st_mtime)
        if not found:
            raise InputError(f"{source}: no .mcap recording in this folder "
                             f"(record one with: turtlescout run --record FILE.mcap)")
        return found[-1]
    if not source.is_file():
        raise InputError(f"{source}: file not found")
    return source


def iter_recording(path: Path, info: RecordingInfo | None = None) -> Iterator[tuple]:
    """``(schema, channel, message)`` in log-time order; a cut-short file up to its cut.

    A complete file is read through its index; one without a summary (killed while
    recording) is read record by record until the data ends.
    """
    from mcap.exceptions import McapError
    from mcap.reader import NonSeekingReader, SeekingReader

    with open(path, "rb") as f:
        if f.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            raise InputError(f"{path}: not an MCAP file")
        f.seek(0)
        try:
            reader = SeekingReader(f)
            reader.get_summary()
        except (McapError, ValueError, EOFError, OSError):
            reader = None
        if reader is not None:
            yield from reader.iter_messages(log_time_order=True)
            return
        if info is not None:
            info.complete = False
        f.seek(0)
        try:
            yield from NonSeekingReader(f).iter_messages(log_time_order=False)
        except (McapError, ValueError, EOFError, struct.error):
            return  # the file ends mid-record


def recording_channels(path: Path) -> dict[int, tuple]:
    """``{channel id: (channel, schema)}`` of a recording, from its summary if it has one."""
    from mcap.reader import SeekingReader

    try:
        with open(path, "rb") as f:
            summary = SeekingReader(f).get_summary()
        if summary is not None:
            return {cid: (ch, summary.schemas.get(ch.schema_id))
                    for cid, ch in summary.channels.items()}
    except Exception:
        pass
    found: dict[int, tuple] = {}
    for schema, channel, _ in iter_recording(path):
        found.setdefault(channel.id, (channel, schema))
    return found


def read_recording_info(path: Path) -> RecordingInfo:
    """Read a whole recording for its topics, message counts and log-time span.

    A file cut short is read up to the cut and has ``complete=False``; one that cannot be
    read raises :class:`~turtlescout.errors.InputError`.
    """
    info = RecordingInfo(Path(path))
    try:
        for schema, channel, message in iter_recording(path, info):
            ti = info.topics.get(channel.topic)
            if ti is None:
                ti = info.topics[channel.topic] = TopicInfo(
                    channel.topic, schema.name if schema else "", channel.message_encoding)
            ti.count += 1
            if info.start_ns is None:
                info.start_ns = message.log_time
            info.end_ns = message.log_time
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"{path}: cannot read the recording ({exc})") from None
    return info


def serve_recording(
    path: Path,
    host: str = "127.0.0.1",
    port: int = 8765,
    speed: float | None = 1.0,
    hold: bool = True,
    announce: Callable[[str], None] = stderr_line,
) -> int:
    """Re-serve a recording to Foxglove at ``speed`` (None: as fast as possible).

    Playback starts when the first client subscribes. The last message of every
    latched topic (map, paths, arena, static transforms) is sent again whenever a
    client subscribes. With ``hold`` the server stays up after the last message,
    until Ctrl-C. Returns the number of messages sent.
    """

    context = foxglove.Context()
    channels: dict[int, foxglove.Channel] = {}
    for cid, (channel, schema) in recording_channels(path).items():
        fschema = (foxglove.Schema(name=schema.name, encoding=schema.encoding, data=schema.data)
                   if schema else None)
        channels[cid] = foxglove.Channel(channel.topic, schema=fschema,
                                         message_encoding=channel.message_encoding,
                                         context=context)
    subscribed = threading.Event()
    server = start_live_server(host, port, context, subscribed)
    announce(announce_link(server, host))
    latched: dict[str, tuple[foxglove.Channel, bytes, int]] = {}
    pacer = Pacer(speed) if speed else None
    sent = 0

    def resend() -> None:
        if subscribed.is_set():
            subscribed.clear()
            for ch, data, t_ns in list(latched.values()):
                ch.log(data, log_time=t_ns)

    try:
        announce("waiting for a Foxglove client to subscribe")
        while not subscribed.wait(0.5):
            pass
        for _, channel, message in iter_recording(path):
            ch = channels[channel.id]
            if pacer is not None:
                pacer.wait_until(message.log_time / 1e9)
            resend()
            ch.log(message.data, log_time=message.log_time)
            if channel.topic in LATCHED:
                latched[channel.topic] = (ch, message.data, message.log_time)
            server.broadcast_time(message.log_time)
            sent += 1
        if hold:
            announce("replay finished: serving the last state until Ctrl-C")
            while True:
                subscribed.wait(0.5)
                resend()
    finally:
        server.stop()
    return sent
