"""Conversions between the sim bridge's core types and standard ROS 2 messages.

The one place where sensor frames, commands, disturbances and estimates meet
message fields. Imports message packages only (no rclpy), so it is tested
without a running graph. Every decoder validates and raises
:class:`MessageRejected` with the reason a node logs.

Topics and encodings (ARCHITECTURE.md, node graph):

* ``/joint_states`` sensor_msgs/JointState: name, position [rad], velocity
  [rad/s], effort = torque applied during the previous tick [N·m];
  header.stamp = sim time of the tick.
* ``/imu`` sensor_msgs/Imu (frame ``imu_link``): orientation (world←IMU),
  angular_velocity [rad/s], linear_acceleration = specific force [m/s²].
* ``/foot_contact/l_sole``, ``/foot_contact/r_sole`` geometry_msgs/WrenchStamped:
  ground-truth contact wrench on the foot in its sole frame, about the sole origin.
* ``/ground_truth/odom``, ``/odom`` nav_msgs/Odometry: pose of base_link in
  ``world``/``odom``; twist in base_link (REP 105).
* ``/joint_commands`` sensor_msgs/JointState: effort by joint name;
  header.stamp = stamp of the /joint_states it answers.
* ``/disturbance`` geometry_msgs/WrenchStamped: force/torque on the torso in the
  world frame (frame_id ``world``); header.stamp = start time (0: as soon as it
  arrives); the duration is the sim node's ``disturbance_duration`` parameter.
"""

from __future__ import annotations

import math

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState

from kuavo_sim_bridge.simulation import Disturbance, SensorFrame


class MessageRejected(ValueError):
    """A message is malformed or out of range; the reason is the exception text."""


# -- time ----------------------------------------------------------------------


def to_time(t: float) -> Time:
    """Seconds -> builtin_interfaces/Time (exact for multiples of 1 ns)."""
    ns = round(t * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def to_ns(stamp: Time) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def clock(t: float) -> Clock:
    return Clock(clock=to_time(t))


# -- sim -> messages -------------------------------------------------------------


def joint_state(frame: SensorFrame, names: tuple[str, ...]) -> JointState:
    msg = JointState()
    msg.header.stamp = to_time(frame.time)
    msg.name = list(names)
    msg.position = frame.joints.position.tolist()
    msg.velocity = frame.joints.velocity.tolist()
    msg.effort = frame.joints.effort.tolist()
    return msg


def imu(frame: SensorFrame) -> Imu:
    msg = Imu()
    msg.header.stamp = to_time(frame.time)
    msg.header.frame_id = "imu_link"
    x, y, z, w = frame.imu.quat_WI_xyzw.tolist()
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = x, y, z, w
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = frame.imu.gyro_I.tolist()
    (msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z) = frame.imu.accel_I.tolist()
    return msg


def foot_wrench(frame: SensorFrame, sole: str) -> WrenchStamped:
    w = frame.feet[sole]
    msg = WrenchStamped()
    msg.header.stamp = to_time(frame.time)
    msg.header.frame_id = sole
    msg.wrench.force.x, msg.wrench.force.y, msg.wrench.force.z = w.force_S.tolist()
    msg.wrench.torque.x, msg.wrench.torque.y, msg.wrench.torque.z = w.torque_S.tolist()
    return msg


def odometry(
    t: float,
    p_W: np.ndarray,
    quat_xyzw: np.ndarray,
    v_B: np.ndarray,
    omega_B: np.ndarray,
    frame_id: str,
    position_std: np.ndarray | None = None,
) -> Odometry:
    msg = Odometry()
    msg.header.stamp = to_time(t)
    msg.header.frame_id = frame_id
    msg.child_frame_id = "base_link"
    pose, twist = msg.pose.pose, msg.twist.twist
    pose.position.x, pose.position.y, pose.position.z = np.asarray(p_W, dtype=float).tolist()
    (pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w) = np.asarray(
        quat_xyzw, dtype=float
    ).tolist()
    twist.linear.x, twist.linear.y, twist.linear.z = np.asarray(v_B, dtype=float).tolist()
    twist.angular.x, twist.angular.y, twist.angular.z = np.asarray(omega_B, dtype=float).tolist()
    if position_std is not None:
        cov = np.zeros(36)
        cov[[0, 7, 14]] = np.square(position_std)
        msg.pose.covariance = cov.tolist()
    return msg


def ground_truth_odometry(frame: SensorFrame) -> Odometry:
    gt = frame.truth
    return odometry(frame.time, gt.p_W_base, gt.quat_WB_xyzw, gt.v_B_base, gt.omega_B, "world")


# -- messages -> arrays ------------------------------------------------------------


def _finite(values: list[float], what: str) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if not np.isfinite(arr).all():
        raise MessageRejected(f"{what} contains non-finite values")
    return arr


def joint_efforts(msg: JointState, names: tuple[str, ...]) -> np.ndarray:
    """Efforts ordered as ``names``; every joint must be present exactly once."""
    if len(msg.effort) != len(msg.name):
        raise MessageRejected(f"{len(msg.name)} names but {len(msg.effort)} efforts")
    unknown = sorted(set(msg.name) - set(names))
    if unknown:
        raise MessageRejected(f"unknown joint names {unknown}; expected {list(names)}")
    if len(set(msg.name)) != len(msg.name):
        raise MessageRejected("duplicate joint names")
    missing = sorted(set(names) - set(msg.name))
    if missing:
        raise MessageRejected(f"missing joints {missing}")
    by_name = dict(zip(msg.name, _finite(msg.effort, "effort"), strict=True))
    return np.array([by_name[n] for n in names])


def joint_positions_velocities(msg: JointState, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(position, velocity) ordered as ``names`` from a /joint_states message."""
    if len(msg.position) != len(msg.name) or len(msg.velocity) != len(msg.name):
        raise MessageRejected(f"{len(msg.name)} names, {len(msg.position)} positions, {len(msg.velocity)} velocities")
    index = {n: i for i, n in enumerate(msg.name)}
    missing = [n for n in names if n not in index]
    if missing:
        raise MessageRejected(f"missing joints {missing}")
    position = _finite(msg.position, "position")
    velocity = _finite(msg.velocity, "velocity")
    order = [index[n] for n in names]
    return position[order], velocity[order]


def imu_arrays(msg: Imu) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(quat_xyzw, gyro, accel) from sensor_msgs/Imu."""
    o, w, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
    quat = _finite([o.x, o.y, o.z, o.w], "orientation")
    if not abs(np.linalg.norm(quat) - 1.0) < 1e-3:
        raise MessageRejected(f"orientation is not a unit quaternion (norm {np.linalg.norm(quat):.4f})")
    return quat, _finite([w.x, w.y, w.z], "angular_velocity"), _finite([a.x, a.y, a.z], "linear_acceleration")


def wrench_arrays(msg: WrenchStamped) -> tuple[np.ndarray, np.ndarray]:
    f, t = msg.wrench.force, msg.wrench.torque
    return _finite([f.x, f.y, f.z], "force"), _finite([t.x, t.y, t.z], "torque")


def disturbance(msg: WrenchStamped, now: float, duration: float) -> Disturbance:
    """A /disturbance message -> core Disturbance (range checks happen in the sim core)."""
    if msg.header.frame_id not in ("", "world"):
        raise MessageRejected(f"disturbance frame_id must be 'world' (or empty), got {msg.header.frame_id!r}")
    force, torque = wrench_arrays(msg)
    start = to_ns(msg.header.stamp) * 1e-9
    if start == 0.0:
        start = now
    elif start < now:
        raise MessageRejected(f"disturbance start {start:.3f} s is in the past (sim time {now:.3f} s)")
    if not (math.isfinite(duration) and duration > 0):
        raise MessageRejected(f"disturbance duration must be positive, got {duration}")
    return Disturbance(start, duration, tuple(force.tolist()), tuple(torque.tolist()))
