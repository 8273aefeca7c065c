"""ROS bags of a run, written with the pure-Python ``rosbags`` library (no ROS needed).

:class:`RosbagRecorder` records a run as a ROS robot would have published it, in one
of two formats chosen by the path (:func:`bag_format`):

* ``run.bag``: a ROS 1 bag (format 2.0, lz4 chunks) with the real ROS 1 Noetic message
  definitions and md5sums, for ``rosbag play``, ``rqt_bag`` and RViz;
* ``run.rosbag2`` or a path without a suffix: a ROS 2 bag folder (``metadata.yaml`` and
  one MCAP file, zstd chunks; messages CDR-serialised, definitions ``ros2msg``), for
  ``ros2 bag play``.

Topics and frames are the TurtleBot 2's (:mod:`turtlescout.ros.topics`; ROS 1: the
MIE 443 contest's Gazebo, ROS 2: ``kobuki_ros``), see :data:`ROS_TYPES`:

============================  =====================================================
topic                         what
============================  =====================================================
``/clock``                    rosgraph_msgs/Clock, every control step (10 Hz)
``/scan``                     sensor_msgs/LaserScan, frame ``camera_depth_frame``,
                              one per new scan; beams without a return are NaN
``/odom``                     nav_msgs/Odometry, ``odom`` → ``base_footprint``, with
                              the pose covariance
``/tf``                       tf2_msgs/TFMessage: ``odom → base_footprint →
                              base_link → camera_depth_frame`` per odometry message,
                              and ``map → odom`` (the mapper's correction) when the
                              mapper's map is in a ``map`` frame (``gmapping``)
bumper (``/mobile_base/       kobuki_msgs/BumperEvent (ROS 2:
events/bumper``; ROS 2        kobuki_ros_interfaces/msg/BumperEvent), per event
``/events/bumper``)
command (``/cmd_vel_mux/      geometry_msgs/Twist, the governed command of each step
input/teleop``; ROS 2
``/cmd_vel``)
``/map``                      nav_msgs/OccupancyGrid, once per simulated second and
                              at the end (latched; ROS 2: transient local)
``/ground_truth/odom``        nav_msgs/Odometry in ``world``: ground truth
============================  =====================================================

A TurtleBot 4 run's ROS 2 bag has its robot's topics instead (:func:`ros_topics`,
:data:`~turtlescout.ros.topics.TURTLEBOT4_TOPICS`): ``/hazard_detection``
(``irobot_create_msgs/msg/HazardDetectionVector``, every step: a ``BUMP`` per pressed
zone, empty when nothing is hit) for the bumper events, the command as
``geometry_msgs/msg/TwistStamped`` on ``/cmd_vel``, ``/odom`` of ``base_link``, ``/tf``
``odom → base_link → rplidar_link``, and the scan and hazards offered best effort.
(Its ROS 1 bag keeps the TurtleBot 2's topics: the TurtleBot 4 is ROS 2 only.)

Time is simulated time: simulated second ``t`` is ROS time ``EPOCH_S + t`` in both the
header stamps and the bag's own timestamps, as ``use_sim_time`` nodes see it from
``/clock``. ROS time 0 means "no time yet" (``ros::Time::isValid``, tf's "latest"), so
the bag cannot start at 0; :data:`EPOCH_S` (10⁹ s, 2001-09-09 01:46:40 UTC) keeps the
simulated seconds readable in ``rosbag info``.

The bag is written by a thread of its own: a Ctrl-C (delivered to the main thread)
never lands in the middle of a message, and ``on_end``, which ``play`` calls even for
an interrupted or crashed run, closes the bag with its index. A run killed outright
keeps the chunks written so far (``rosbag reindex`` repairs a ROS 1 bag).
"""

from __future__ import annotations

import contextlib
import queue
import struct
import threading
import weakref
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from turtlescout.descriptions import RobotDescription
from turtlescout.errors import InputError
from turtlescout.geometry import (
    NS_PER_S,
    Pose2D,
    split_nanoseconds,
    to_nanoseconds,
    yaw_to_quaternion,
)
from turtlescout.ros.convert import scan_as_published
from turtlescout.ros.kobuki import bumper_event_text
from turtlescout.ros.topics import (
    BASE_FOOTPRINT,
    ODOM_FRAME,
    TOPICS,
    RosGeneration,
    TopicMap,
    Transform,
    map_to_odom,
    robot_transforms,
    topics_for,
)

if TYPE_CHECKING:
    from turtlescout.contest.observers import StepFrame
    from turtlescout.contest.records import RunConfig, RunRecord
    from turtlescout.msgs import OccupancyGrid

ROS1, ROS2 = RosGeneration.ROS1, RosGeneration.ROS2  # a bag's generation
ROS1_SUFFIX, ROS2_SUFFIX = ".bag", ".rosbag2"
EPOCH_S = 1_000_000_000  # ROS time of simulated second 0
MAP_PERIOD_S = 1.0  # /map once per simulated second
WORLD_FRAME = "world"
GROUND_TRUTH_TOPIC = "/ground_truth/odom"
CALLER_ID = "/turtlescout"  # the publishing node named in a ROS 1 bag's connections
QUEUE_SIZE = 256  # steps waiting for the writer thread before on_step waits for it
ROS2_BAG_VERSION: Literal[8] = 8  # metadata.yaml v8: QoS as a string (v9 makes it a YAML list)
# The files a rosbag2 folder holds: one already there is replaced, anything else refused.
ROS2_BAG_FILES = (".mcap", ".db3", ".zstd")

BUMPER_TYPE = {ROS1: "kobuki_msgs/msg/BumperEvent",
               ROS2: "kobuki_ros_interfaces/msg/BumperEvent"}
ODOMETRY, TWIST = "nav_msgs/msg/Odometry", "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
HAZARD_VECTOR = "irobot_create_msgs/msg/HazardDetectionVector"


@dataclass(frozen=True)
class RosTopic:
    """One topic of a bag: its name, message type (rosbags' ``pkg/msg/Type``), latched."""

    name: str
    msgtype: str
    latched: bool = False
    best_effort: bool = False


def bag_topic_map(fmt: RosGeneration, robot: RobotDescription | None = None) -> TopicMap:
    """The topic names of a bag of ``robot`` (default the TurtleBot 2) in format ``fmt``:
    the robot's own on ROS 2, the TurtleBot 2's on ROS 1 (the TurtleBot 4 is ROS 2
    only)."""
    if robot is None or fmt == ROS1:
        return TOPICS[fmt]
    return topics_for(robot, fmt)


def ros_topics(fmt: RosGeneration,
               robot: RobotDescription | None = None) -> dict[str, RosTopic]:
    """The topics of a bag of format ``fmt`` (``ros1`` or ``ros2``), by kind, for
    ``robot`` (default the TurtleBot 2; see :func:`bag_topic_map`)."""
    names = bag_topic_map(fmt, robot)
    topics = {
        "clock": RosTopic(names.clock, "rosgraph_msgs/msg/Clock"),
        "tf": RosTopic(names.tf, "tf2_msgs/msg/TFMessage"),
        "odom": RosTopic(names.odom, ODOMETRY),
        "scan": RosTopic(names.scan, "sensor_msgs/msg/LaserScan",
                         best_effort=names.scan in names.best_effort),
    }
    if names.bumper is not None:
        topics["bumper"] = RosTopic(names.bumper, BUMPER_TYPE[fmt])
    if names.hazards is not None:
        topics["hazards"] = RosTopic(names.hazards, HAZARD_VECTOR,
                                     best_effort=names.hazards in names.best_effort)
    topics["twist"] = RosTopic(names.commands[0], TWIST_STAMPED
                               if names.command_kind == "twist_stamped" else TWIST)
    topics["truth"] = RosTopic(GROUND_TRUTH_TOPIC, ODOMETRY)
    topics["map"] = RosTopic(names.map, "nav_msgs/msg/OccupancyGrid", latched=True)
    return topics


ROS_TYPES = {fmt: {t.name: t.msgtype for t in ros_topics(fmt).values()} for fmt in (ROS1, ROS2)}


# -- paths -----------------------------------------------------------------------------------


def bag_format(path: Path) -> RosGeneration | None:
    """``ros1`` for a ``.bag`` path, ``ros2`` for ``.rosbag2`` or no suffix, else None."""
    suffix = Path(path).suffix.lower()
    if suffix == ROS1_SUFFIX:
        return ROS1
    if suffix in (ROS2_SUFFIX, ""):
        return ROS2
    return None


def _is_rosbag2_folder(path: Path) -> bool:
    """Whether a folder may be replaced: empty, or an earlier rosbag2 bag (its
    ``metadata.yaml`` and storage files, nothing else)."""
    entries = list(path.iterdir())
    if not entries:
        return True
    meta = path / "metadata.yaml"
    try:
        if "rosbag2_bagfile_information" not in meta.read_text(errors="replace"):
            return False
    except OSError:
        return False
    return all(p.is_file() and (p == meta or p.suffix in ROS2_BAG_FILES) for p in entries)


def check_rosbag_path(path: Path) -> Path:
    """A path a bag can be written to, or a one-line :class:`InputError` naming it.

    ``FILE.bag`` (a ROS 1 bag; an existing file is overwritten) or ``DIR.rosbag2`` or
    ``DIR`` without a suffix (a ROS 2 bag folder: new, empty, or an earlier bag, which
    is replaced). The parent folder must exist.
    """
    path = Path(path)
    fmt = bag_format(path)
    if fmt is None or path.name in ("", ".", ".."):
        raise InputError(f"{path}: expected a file name ending in {ROS1_SUFFIX}, "
                         f"or a {ROS2_SUFFIX} folder")
    if not path.parent.is_dir():
        raise InputError(f"{path}: directory {path.parent} does not exist")
    if fmt == ROS1:
        if path.is_dir():
            raise InputError(f"{path}: is a directory")
    elif path.is_dir():
        if not _is_rosbag2_folder(path):
            raise InputError(f"{path}: folder exists and is not a rosbag2 bag "
                             f"(a ROS 2 bag is written to a new folder)")
    elif path.exists():
        raise InputError(f"{path}: is a file, not a folder (a ROS 2 bag is a folder)")
    return path


def _clear(path: Path, fmt: RosGeneration) -> None:
    """Remove an earlier bag at ``path`` (checked by :func:`check_rosbag_path`)."""
    if fmt == ROS1:
        if path.is_file() or path.is_symlink():
            path.unlink()
    elif path.is_dir():
        for p in path.iterdir():
            p.unlink()
        path.rmdir()


# -- messages --------------------------------------------------------------------------------


def ros_ns(t: float) -> int:
    """Simulated seconds as ROS time in integer nanoseconds (``EPOCH_S + t``)."""
    return EPOCH_S * NS_PER_S + to_nanoseconds(t)


def _qos(latched: bool, best_effort: bool = False):
    """The QoS a ROS 2 publisher offers: reliable (best effort for a robot's sensor-data
    topics); transient local when latched."""
    from rosbags.interfaces import (
        Qos,
        QosDurability,
        QosHistory,
        QosLiveliness,
        QosReliability,
        QosTime,
    )

    infinite = QosTime(9223372036, 854775807)  # as ros2 bag record writes "infinite"
    durability = QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE
    reliability = QosReliability.BEST_EFFORT if best_effort else QosReliability.RELIABLE
    return Qos(QosHistory.KEEP_LAST, 1 if latched else 10, reliability, durability,
               infinite, infinite, QosLiveliness.AUTOMATIC, infinite, False)


def make_typestore(fmt: RosGeneration):
    """The rosbags typestore of ``fmt``: ROS 1 Noetic or ROS 2 Jazzy, plus BumperEvent and
    ``tf2_msgs/msg/TFMessage`` (Noetic's store lacks it; Jazzy's has it); ROS 2's also has
    the TurtleBot 4's ``irobot_create_msgs/msg/HazardDetection`` and
    ``HazardDetectionVector`` and ``geometry_msgs/msg/TwistStamped`` (its ``/cmd_vel`` on
    Jazzy). The shipped packages' types come from their .msg texts (those ``turtlescout ros
    build-msgs`` builds), so their RIHS01 hashes are those rcl gives the built messages."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from turtlescout.ros.create_msgs import CREATE_MSGS, TF2_MSGS

    store = get_typestore(Stores.ROS1_NOETIC if fmt == ROS1 else Stores.ROS2_JAZZY)
    types = get_types_from_msg(bumper_event_text(), BUMPER_TYPE[fmt])
    shipped = (TF2_MSGS, CREATE_MSGS) if fmt == ROS2 else (TF2_MSGS,)  # Create 3: ROS 2 only
    for package in shipped:
        for name, text in package.texts().items():
            if name not in store.fielddefs:
                types.update(get_types_from_msg(text, name))
    if fmt == ROS2 and "geometry_msgs/msg/TwistStamped" not in store.fielddefs:
        types.update(get_types_from_msg("std_msgs/Header header\ngeometry_msgs/Twist twist\n",
                                        "geometry_msgs/msg/TwistStamped"))  # (Jazzy's has it)
    store.register(types)
    return store


class RosMessages:
    """Builds and serialises ROS messages of one generation from turtlescout values."""

    def __init__(self, fmt: RosGeneration):
        self.fmt = fmt
        self.store = make_typestore(fmt)
        self.types = self.store.types
        self._seq: dict[str, int] = {}
        self._serialize = (self.store.serialize_ros1 if fmt == ROS1
                           else self.store.serialize_cdr)

    def serialize(self, msg) -> memoryview:
        """The wire bytes of ``msg``: ROS 1 serialisation, or CDR for ROS 2."""
        return self._serialize(msg, msg.__msgtype__)

    def msgdef(self, msgtype: str) -> tuple[str, str]:
        """``(definition, md5sum)`` of a ROS 1 type; BumperEvent's is the verbatim .msg."""
        text, md5 = self.store.generate_msgdef(msgtype)
        return (bumper_event_text() if msgtype == BUMPER_TYPE[ROS1] else text), md5

    def time(self, t: float):
        sec, nanosec = split_nanoseconds(ros_ns(t))
        return self.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)

    def header(self, t: float, frame: str, counter: str | None = None):
        """A ``std_msgs/Header``; ROS 1's ``seq`` counts up per ``counter`` (a topic)."""
        Header = self.types["std_msgs/msg/Header"]
        if self.fmt == ROS2:
            return Header(stamp=self.time(t), frame_id=frame)
        seq = 0
        if counter is not None:
            seq = self._seq.get(counter, 0)
            self._seq[counter] = seq + 1
        return Header(seq=seq, stamp=self.time(t), frame_id=frame)

    def _pose(self, x: float, y: float, yaw: float, z: float = 0.0):
        T = self.types
        return T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=x, y=y, z=z),
            orientation=self._quat(yaw))

    def _quat(self, yaw: float):
        x, y, z, w = yaw_to_quaternion(yaw)
        return self.types["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)

    def _vector(self, x: float = 0.0, y: float = 0.0, z: float = 0.0):
        return self.types["geometry_msgs/msg/Vector3"](x=x, y=y, z=z)

    def twist(self, linear_x: float, angular_z: float):
        """A ``geometry_msgs/Twist``."""
        return self.types[TWIST](linear=self._vector(x=linear_x),
                                 angular=self._vector(z=angular_z))

    def twist_stamped(self, t: float, linear_x: float, angular_z: float):
        """A ``geometry_msgs/TwistStamped`` in ``base_link`` (the TurtleBot 4's
        command)."""
        return self.types[TWIST_STAMPED](header=self.header(t, "base_link"),
                                         twist=self.twist(linear_x, angular_z))

    def hazards(self, t: float, detections):
        """An ``irobot_create_msgs/HazardDetectionVector`` in ``base_link`` of turtlescout
        :class:`~turtlescout.msgs.HazardDetection` values."""
        T = self.types
        return T[HAZARD_VECTOR](header=self.header(t, "base_link"), detections=[
            T["irobot_create_msgs/msg/HazardDetection"](
                header=self.header(d.stamp, d.frame_id), type=int(d.type))
            for d in detections])

    def clock(self, t: float):
        """A ``rosgraph_msgs/Clock`` at simulated time ``t``."""
        return self.types["rosgraph_msgs/msg/Clock"](clock=self.time(t))

    def odometry(self, topic: str, t: float, frame: str, child: str, x: float, y: float,
                 yaw: float, v: float, omega: float, covariance=None):
        """A ``nav_msgs/Odometry``: pose in ``frame``, body-frame velocity of ``child``."""
        T = self.types
        cov = np.zeros(36) if covariance is None else np.asarray(covariance, np.float64)
        return T[ODOMETRY](
            header=self.header(t, frame, topic), child_frame_id=child,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=self._pose(x, y, yaw),
                                                           covariance=cov),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=self.twist(v, omega),
                                                             covariance=np.zeros(36)))

    def scan(self, topic: str, scan, scan_time: float):
        """A ``sensor_msgs/LaserScan`` of a turtlescout scan (its ranges kept), taken
        every ``scan_time`` s."""
        return self.types["sensor_msgs/msg/LaserScan"](
            header=self.header(scan.stamp, scan.frame_id, topic),
            angle_min=scan.angle_min, angle_max=scan.angle_max,
            angle_increment=scan.angle_increment, time_increment=0.0,
            scan_time=scan_time, range_min=scan.range_min,
            range_max=scan.range_max, ranges=np.asarray(scan.ranges, np.float32),
            intensities=np.zeros(0, np.float32))

    def bumper(self, event):
        """A BumperEvent (kobuki_msgs or kobuki_ros_interfaces)."""
        return self.types[BUMPER_TYPE[self.fmt]](bumper=int(event.bumper),
                                                 state=int(event.state))

    def tf(self, transforms: list[Transform]):
        """A ``tf2_msgs/TFMessage`` of planar transforms."""
        T = self.types
        return T["tf2_msgs/msg/TFMessage"](transforms=[
            T["geometry_msgs/msg/TransformStamped"](
                header=self.header(tr.stamp, tr.parent), child_frame_id=tr.child,
                transform=T["geometry_msgs/msg/Transform"](
                    translation=self._vector(tr.x, tr.y, tr.z), rotation=self._quat(tr.yaw)))
            for tr in transforms])

    def occupancy_grid(self, topic: str, grid: OccupancyGrid, t: float):
        """A ``nav_msgs/OccupancyGrid`` (row ``i`` along y, as turtlescout's)."""
        T = self.types
        rows, cols = grid.data.shape
        info = T["nav_msgs/msg/MapMetaData"](
            map_load_time=self.time(t), resolution=grid.resolution, width=cols, height=rows,
            origin=self._pose(grid.origin_x, grid.origin_y, 0.0))
        return T["nav_msgs/msg/OccupancyGrid"](
            header=self.header(t, grid.frame_id, topic), info=info,
            data=np.ascontiguousarray(grid.data, np.int8).ravel())


# -- the bag ---------------------------------------------------------------------------------


def _roslz4_compress(data: bytes) -> bytes:
    """An lz4 chunk ROS 1 can read.

    ROS 1's ``roslz4`` (``rosbag`` C++ and Python) reads only LZ4 frames of independent
    blocks with a content checksum and no stored size; rosbags' own lz4 chunks (linked
    blocks, no checksum) fail there with "malformed data to decompress".
    """
    from lz4.frame import compress

    return compress(data, 0, block_linked=False, content_checksum=True, store_size=False)


BAG_MAGIC = b"#ROSBAG V2.0\n"
BAG_HEADER_PAD = 4096  # ROS 1 pads the file header record's data to 4096 - its fields


def ros1_bag_header(index_pos: int, conn_count: int, chunk_count: int) -> bytes:
    """A ROS 1 bag's file header record, padded exactly as ROS 1's ``rosbag`` pads it."""
    fields = b"".join(struct.pack("<I", len(kv)) + kv for kv in (
        b"op=\x03", b"index_pos=" + struct.pack("<Q", index_pos),
        b"conn_count=" + struct.pack("<I", conn_count),
        b"chunk_count=" + struct.pack("<I", chunk_count)))
    pad = BAG_HEADER_PAD - len(fields)
    return struct.pack("<I", len(fields)) + fields + struct.pack("<I", pad) + b" " * pad


def _header_fields(f) -> dict[str, bytes]:
    """The fields of the record header at ``f``'s position."""
    (size,) = struct.unpack("<I", f.read(4))
    data, fields, i = f.read(size), {}, 0
    while i < size:
        (n,) = struct.unpack_from("<I", data, i)
        key, _, value = data[i + 4:i + 4 + n].partition(b"=")
        fields[key.decode()] = value
        i += 4 + n
    return fields


def _ros1_writer(path: Path):
    """rosbags' ROS 1 writer, with a bag header of ROS 1's own size and lz4 it reads.

    rosbags pads the file header record to 4096 bytes in all; ROS 1 pads its data to
    4096 bytes minus the fields, 8 bytes more. ``rosbag reindex`` (any ``Bag(.., 'a')``)
    rewrites the header in place in its size, so over the first 8 bytes of a rosbags
    bag's first chunk: this writer leaves ROS 1's room for it.
    """
    from rosbags.rosbag1 import Writer

    class Ros1Writer(Writer):
        def open(self) -> None:
            super().open()
            assert self.bio is not None  # open() opened it
            self.bio.seek(len(BAG_MAGIC))
            self.bio.write(ros1_bag_header(0, 0, 0))  # the chunks start after ROS 1's header

        def close(self) -> None:
            super().close()  # writes the index, and its own (shorter) header: redo that
            with self.path.open("r+b") as f:
                f.seek(len(BAG_MAGIC))
                fields = _header_fields(f)
                (index_pos,) = struct.unpack("<Q", fields["index_pos"])
                (conns,) = struct.unpack("<I", fields["conn_count"])
                (chunks,) = struct.unpack("<I", fields["chunk_count"])
                f.seek(len(BAG_MAGIC))
                f.write(ros1_bag_header(index_pos, conns, chunks))

    writer = Ros1Writer(path)
    writer.set_compression(Writer.CompressionFormat.LZ4)
    writer.compressor = _roslz4_compress
    return writer


class _Bag:
    """An open rosbags writer with one connection per topic (ROS 1 or ROS 2)."""

    def __init__(self, path: Path, fmt: RosGeneration):
        self.fmt = fmt
        self.messages = RosMessages(fmt)
        self.topics = ros_topics(fmt)  # the TurtleBot 2's until connect() names the robot
        if fmt == ROS1:
            self.writer = _ros1_writer(path)
        else:
            from rosbags.rosbag2 import StoragePlugin, Writer
            from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

            self.writer = Writer(path, version=ROS2_BAG_VERSION,
                                 storage_plugin=StoragePlugin.MCAP)
            self.writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self.writer.open()
        self.connections: dict = {}

    def connect(self, robot: RobotDescription | None = None) -> None:
        """Add a connection per topic of ``robot``'s bag (once; the first call wins)."""
        if self.connections:
            return
        self.topics = ros_topics(self.fmt, robot)
        try:
            for topic in self.topics.values():
                self.connections[topic.name] = self._connect(topic)
        except BaseException:
            self.connections.clear()
            self.writer.abort()
            raise

    def _connect(self, topic: RosTopic):
        if self.fmt == ROS1:
            msgdef, md5 = self.messages.msgdef(topic.msgtype)
            return self.writer.add_connection(topic.name, topic.msgtype, msgdef=msgdef,
                                              md5sum=md5, callerid=CALLER_ID,
                                              latching=1 if topic.latched else None)
        return self.writer.add_connection(topic.name, topic.msgtype,
                                          typestore=self.messages.store,
                                          offered_qos_profiles=[_qos(topic.latched,
                                                                     topic.best_effort)])

    def write(self, topic: str, t: float, msg) -> None:
        """Write ``msg`` on ``topic`` at simulated time ``t``."""
        if not self.connections:
            self.connect()
        self.writer.write(self.connections[topic], ros_ns(t), self.messages.serialize(msg))

    def close(self) -> None:
        if not self.connections:
            self.connect()  # a bag that was never started: the TurtleBot 2's topics
        try:
            self.writer.close()
        except BaseException:
            with contextlib.suppress(Exception):
                self.writer.abort()
            raise


_STOP = object()


class RosbagRecorder:
    """Records a run to the ROS bag ``path``: ``FILE.bag`` (ROS 1), ``DIR.rosbag2`` or
    ``DIR`` (ROS 2, MCAP storage). An earlier bag there is replaced.

    A run observer: the bag is complete and indexed once :meth:`on_end` (or
    :meth:`close`) returned. Errors opening the bag raise a one-line
    :class:`~turtlescout.errors.InputError`.
    """

    def __init__(self, path: Path):
        self.path = check_rosbag_path(path)
        fmt = bag_format(self.path)
        assert fmt is not None  # check_rosbag_path refused any other path
        self.format = fmt
        try:
            _clear(self.path, self.format)
            self.bag = _Bag(self.path, self.format)
        except OSError as exc:
            raise InputError(f"{path}: {exc.strerror or exc}") from None
        self.topics = self.bag.topics
        # Closes the bag once: from close(), or at exit for a run that never started.
        self._finish = weakref.finalize(self, self.bag.close)
        self._queue: queue.Queue = queue.Queue(maxsize=QUEUE_SIZE)
        self._thread: threading.Thread | None = None
        self._robot: RobotDescription  # the run's, from on_start
        self._error: BaseException | None = None
        self._closed = False
        self._last_scan: float | None = None
        self._next_map = 0.0
        self._last_map_t: float | None = None
        self._map_frame = ODOM_FRAME

    # -- RunObserver ----------------------------------------------------------------------

    def on_start(self, config: RunConfig) -> None:
        self._robot = config.robot
        self.bag.connect(config.robot)
        self.topics = self.bag.topics
        if self.format == ROS2:
            for key, value in {
                "turtlescout.controller": config.controller_name,
                "turtlescout.mapper": config.mapper_name,
                "turtlescout.world": str(config.world.source or config.world.name),
                "turtlescout.seed": str(config.seed),
                "turtlescout.odometry_noise": str(config.odometry_noise),
                "turtlescout.time_limit_s": str(config.time_limit_s),
                "turtlescout.epoch_s": str(EPOCH_S),
            }.items():
                self.bag.writer.set_custom_data(key, value)
        self._start_thread()

    def on_step(self, frame: StepFrame) -> None:
        if self._error is not None:
            self.close()  # raises the writer's error: the observer group switches us off
        self._start_thread()  # (started by on_start; here for a caller that skipped it)
        scan = frame.observation.scan
        if scan is not None and scan.stamp == self._last_scan:
            scan = None
        elif scan is not None:
            self._last_scan = scan.stamp
        grid = frame.observation.map
        if grid is not None and frame.time >= self._next_map - 1e-9:
            self._next_map = frame.time + MAP_PERIOD_S
            self._last_map_t = frame.time
            self._map_frame = grid.frame_id
        else:
            grid = None
        self._queue.put(("step", frame, scan, grid, self._map_frame))

    def on_end(self, record: RunRecord) -> None:
        try:
            t = record.sim_time_s
            if (record.final_map is not None and self._error is None
                    and (self._last_map_t is None or t > self._last_map_t + 1e-9)):
                self._queue.put(("end", t, record.final_map))
        finally:
            self.close()

    def close(self) -> None:
        """Finish the bag (idempotent); raises the writer thread's error, if it had one."""
        if self._closed:
            return
        self._closed = True
        if self._thread is not None:
            self._queue.put(_STOP)
            self._thread.join()
        try:
            self._finish()
        finally:
            if self._error is not None:
                raise self._error

    # -- the writer thread ------------------------------------------------------------------

    def _start_thread(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._drain, name="rosbag-writer",
                                            daemon=True)
            self._thread.start()

    def _drain(self) -> None:
        """Write what the steps queued, until :data:`_STOP` (after an error: discard)."""
        while True:
            item = self._queue.get()
            if item is _STOP:
                return
            if self._error is not None:
                continue
            try:
                kind, *args = item
                (self._write_end if kind == "end" else self._write_step)(*args)
            except BaseException as exc:
                self._error = exc

    def _write_step(self, frame: StepFrame, scan, grid, map_frame: str) -> None:
        bag, m, topics = self.bag, self.bag.messages, self.topics
        t, obs, truth = frame.time, frame.observation, frame.truth
        odom = obs.odom
        bag.write(topics["clock"].name, t, m.clock(t))
        base_frame = bag_topic_map(self.format, self._robot).base_frame
        # The TurtleBot 2's odometry is of its own child frame; the TurtleBot 4's of base_link.
        child = odom.child_frame_id if base_frame == BASE_FOOTPRINT else base_frame
        transforms = robot_transforms(odom.stamp, odom.x, odom.y, odom.yaw, self._robot,
                                      base_frame)
        if map_frame != ODOM_FRAME:  # a SLAM mapper's map: its map -> odom correction
            transforms.insert(0, map_to_odom(odom.stamp, map_frame, obs.best_pose(),
                                             Pose2D(odom.x, odom.y, odom.yaw)))
        bag.write(topics["tf"].name, t, m.tf(transforms))
        name = topics["odom"].name
        bag.write(name, t, m.odometry(name, odom.stamp, odom.frame_id, child,
                                      odom.x, odom.y, odom.yaw, odom.linear_x, odom.angular_z,
                                      odom.pose_covariance))
        if scan is not None:
            name = topics["scan"].name
            bag.write(name, t, m.scan(name, scan_as_published(scan, self._robot.scan),
                                      1.0 / self._robot.scan.rate_hz))
        if "bumper" in topics:
            for event in obs.bumpers.events:
                bag.write(topics["bumper"].name, t, m.bumper(event))
        if "hazards" in topics:  # every step, as the Create 3 sends it
            bag.write(topics["hazards"].name, t, m.hazards(t, obs.bumpers.hazards))
        command = frame.command
        bag.write(topics["twist"].name, t,
                  m.twist_stamped(t, command.linear_x, command.angular_z)
                  if topics["twist"].msgtype == TWIST_STAMPED
                  else m.twist(command.linear_x, command.angular_z))
        name = topics["truth"].name
        bag.write(name, t, m.odometry(name, truth.time, WORLD_FRAME, child,
                                      truth.x, truth.y, truth.yaw, truth.v_forward,
                                      truth.omega))
        if grid is not None:
            self._write_map(t, grid)

    def _write_end(self, t: float, grid: OccupancyGrid) -> None:
        self.bag.write(self.topics["clock"].name, t, self.bag.messages.clock(t))
        self._write_map(t, grid)

    def _write_map(self, t: float, grid: OccupancyGrid) -> None:
        name = self.topics["map"].name
        self.bag.write(name, t, self.bag.messages.occupancy_grid(name, grid, t))
