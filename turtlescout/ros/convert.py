"""Field conversions both ROS generations share: their LaserScan, Odometry and
TransformStamped messages have the same fields, only their stamps differ (the caller
converts those)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from turtlescout.descriptions import ScanSpec
from turtlescout.geometry import quaternion_to_yaw, yaw_to_quaternion
from turtlescout.msgs import LaserScan, Odometry
from turtlescout.ros.topics import Transform


def scan_from_ros(msg, stamp: float) -> LaserScan:
    """A ``sensor_msgs/LaserScan`` as turtlescout's, invalid ranges (inf too) as NaN."""
    ranges = np.asarray(msg.ranges, float)
    ranges[~np.isfinite(ranges)] = np.nan
    ranges.flags.writeable = False
    return LaserScan(stamp, msg.angle_min, msg.angle_max, msg.angle_increment,
                     msg.range_min, msg.range_max, ranges,
                     msg.header.frame_id or "camera_depth_frame")


def scan_as_published(scan: LaserScan, spec: ScanSpec) -> LaserScan:
    """``scan`` as the robot's driver publishes it: beams without a return (NaN here)
    say ``spec.no_return`` (+inf for the TurtleBot 4's lidar, NaN for the Kinect)."""
    if math.isnan(spec.no_return):
        return scan
    ranges = np.where(np.isnan(scan.ranges), spec.no_return, scan.ranges)
    ranges.flags.writeable = False
    return dataclasses.replace(scan, ranges=ranges)


def odometry_from_ros(msg, stamp: float) -> Odometry:
    """A ``nav_msgs/Odometry`` as turtlescout's (an all-zero covariance: unknown)."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    yaw = quaternion_to_yaw(q.x, q.y, q.z, q.w)
    cov = tuple(float(v) for v in msg.pose.covariance)
    return Odometry(stamp, p.x, p.y, yaw, msg.twist.twist.linear.x, msg.twist.twist.angular.z,
                    msg.header.frame_id or "odom", msg.child_frame_id or "base_footprint",
                    cov if len(cov) == 36 and any(cov) else None)


def fill_odometry(msg, odom: Odometry):
    """Set ``msg``'s child frame, pose and twist from ``odom`` (not its header, nor its
    covariance, whose sequence type each generation has its own)."""
    msg.child_frame_id = odom.child_frame_id
    p = msg.pose.pose
    p.position.x, p.position.y = float(odom.x), float(odom.y)
    _, _, p.orientation.z, p.orientation.w = yaw_to_quaternion(odom.yaw)
    msg.twist.twist.linear.x = float(odom.linear_x)
    msg.twist.twist.angular.z = float(odom.angular_z)
    return msg


def fill_transform(msg, transform: Transform):
    """Set a ``geometry_msgs/TransformStamped``'s child frame and transform from
    ``transform`` (not its header: the caller stamps it, in ``transform.parent``)."""
    msg.child_frame_id = transform.child
    t = msg.transform
    t.translation.x, t.translation.y = float(transform.x), float(transform.y)
    t.translation.z = float(transform.z)
    _, _, t.rotation.z, t.rotation.w = yaw_to_quaternion(transform.yaw)
    return msg


def transform_from_ros(msg, stamp: float) -> Transform:
    """A ``geometry_msgs/TransformStamped`` as turtlescout's planar :class:`Transform`
    (its rotation about z)."""
    t, q = msg.transform.translation, msg.transform.rotation
    return Transform(stamp, msg.header.frame_id, msg.child_frame_id, t.x, t.y,
                     quaternion_to_yaw(q.x, q.y, q.z, q.w), t.z)
