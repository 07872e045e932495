"""The one encoding of centroidal trajectories in standard messages (/planner/reference, /mpc/plan).

Imports message packages only (no rclpy), so it is tested without a graph.

``std_msgs/Float64MultiArray``, row-major knots × channels, self-describing:

* ``layout.dim[0]``: ``size`` = K knots, ``stride`` = K·C, ``label`` = the metadata as
  ``cdm_trajectory;version=1;key=value;…`` (jump name and id, ``t_start`` [s, sim
  time of knot 0], the jump spec, solver status);
* ``layout.dim[1]``: ``size`` = C values per knot, ``stride`` = C, ``label`` = the
  channels as ``name[width],…`` in order, e.g. ``t[1],stance[4],r[3],…``;
* ``layout.data_offset`` = 0; ``data`` has K·C finite values.

Channels of a planner trajectory (world frame ``odom``, SI units):
``t`` time from knot 0 [s]; ``stance`` 1/0 per contact point (l_heel, l_toe, r_heel,
r_toe); ``r``, ``rd``, ``rdd`` CoM position, velocity, acceleration; ``h``, ``hd``
centroidal angular momentum [N·m·s] and its rate; ``rho`` contact points (4 × xyz);
``f`` contact forces (4 × xyz) [N]; ``beta`` friction-pyramid coefficients (4 × 4,
jump frame); ``q`` Pinocchio configuration (17); ``v`` its velocity (16).
A decoder looks channels up by name, so producers may add channels (the MPC's
plan may carry fewer or other ones) without breaking consumers; a version
change means an incompatible layout.

``nav_msgs/Path`` of the CoM (orientation = planned base orientation) is the
viewing companion (Foxglove / RViz).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from cdm_planner.jumps import JumpSpec
from cdm_planner.kinodynamic import Trajectory

ENCODING = "cdm_trajectory"
VERSION = 1
TRAJECTORY_CHANNELS: tuple[tuple[str, int], ...] = (
    ("t", 1),
    ("stance", 4),
    ("r", 3),
    ("rd", 3),
    ("rdd", 3),
    ("h", 3),
    ("hd", 3),
    ("rho", 12),
    ("f", 12),
    ("beta", 16),
    ("q", 17),
    ("v", 16),
)
_CHANNEL = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\[(\d+)\]$")
_SAFE_VALUE = re.compile(r"^[^;=]*$")


class ReferenceRejected(ValueError):
    """A message is not a valid centroidal trajectory; the message says why."""


@dataclass(frozen=True)
class PlanHeader:
    """What a trajectory message says about itself besides its arrays."""

    jump_id: int
    t_start: float  # [s] sim time of knot 0
    meta: dict[str, str]


def encode_channels(channels: dict[str, np.ndarray], meta: dict[str, object]) -> Float64MultiArray:
    """Pack (K, …) arrays, one per channel, and string-able metadata into a Float64MultiArray."""
    if not channels:
        raise ReferenceRejected("no channels to encode")
    columns, labels, knots = [], [], None
    for name, values in channels.items():
        arr = np.asarray(values, dtype=float)
        arr = arr.reshape(arr.shape[0], -1)
        if knots is None:
            knots = arr.shape[0]
        if arr.shape[0] != knots:
            raise ReferenceRejected(f"channel {name} has {arr.shape[0]} knots, {next(iter(channels))} has {knots}")
        if not _CHANNEL.match(f"{name}[{arr.shape[1]}]"):
            raise ReferenceRejected(f"channel name {name!r} is not an identifier")
        columns.append(arr)
        labels.append(f"{name}[{arr.shape[1]}]")
    data = np.hstack(columns)
    if not np.isfinite(data).all():
        raise ReferenceRejected("refusing to encode non-finite values")
    items = [ENCODING, f"version={VERSION}"]
    for key, value in meta.items():
        text = repr(value) if isinstance(value, float) else str(value)
        if not (_SAFE_VALUE.match(str(key)) and _SAFE_VALUE.match(text)):
            raise ReferenceRejected(f"metadata {key}={text!r} may not contain ';' or '='")
        items.append(f"{key}={text}")
    msg = Float64MultiArray()
    width = data.shape[1]
    msg.layout.dim = [
        MultiArrayDimension(label=";".join(items), size=knots, stride=knots * width),
        MultiArrayDimension(label=",".join(labels), size=width, stride=width),
    ]
    msg.layout.data_offset = 0
    msg.data = data.ravel().tolist()
    return msg


def decode_channels(msg: Float64MultiArray) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Inverse of :func:`encode_channels`: channels as (K, width) arrays and the metadata strings.

    Raises:
        ReferenceRejected: wrong encoding, version or layout, or non-finite data.
    """
    dims = msg.layout.dim
    if len(dims) != 2:
        raise ReferenceRejected(f"expected 2 layout dimensions (knots, channels), got {len(dims)}")
    items = dims[0].label.split(";")
    if items[0] != ENCODING:
        raise ReferenceRejected(f"layout.dim[0].label starts with {items[0]!r}, not {ENCODING!r}")
    meta = {}
    for item in items[1:]:
        key, sep, value = item.partition("=")
        if not sep:
            raise ReferenceRejected(f"metadata item {item!r} is not key=value")
        meta[key] = value
    if meta.get("version") != str(VERSION):
        raise ReferenceRejected(f"{ENCODING} version {meta.get('version')}, this code reads {VERSION}")
    knots, width = dims[0].size, dims[1].size
    if dims[1].stride != width or dims[0].stride != knots * width or msg.layout.data_offset != 0:
        raise ReferenceRejected("inconsistent strides or a data_offset in the layout")
    data = np.asarray(msg.data, dtype=float)
    if data.size != knots * width:
        raise ReferenceRejected(f"{data.size} values for {knots} knots × {width} channels")
    if knots == 0:
        raise ReferenceRejected("empty trajectory (0 knots)")
    if not np.isfinite(data).all():
        raise ReferenceRejected("non-finite values in the trajectory")
    table = data.reshape(knots, width)
    channels, column = {}, 0
    for label in dims[1].label.split(","):
        match = _CHANNEL.match(label)
        if not match:
            raise ReferenceRejected(f"channel label {label!r} is not name[width]")
        name, size = match.group(1), int(match.group(2))
        channels[name] = table[:, column : column + size]
        column += size
    if column != width:
        raise ReferenceRejected(f"channel widths add up to {column}, the layout says {width}")
    return channels, meta


def _optional(value: float | None) -> float | str:
    return "none" if value is None else float(value)


def _read_optional(text: str) -> float | None:
    return None if text == "none" else float(text)


def trajectory_to_msg(trajectory: Trajectory, t_start: float, jump_id: int) -> Float64MultiArray:
    """Encode a planner trajectory (all of :data:`TRAJECTORY_CHANNELS`) starting at sim time ``t_start``."""
    spec = trajectory.spec
    for name in (spec.name, spec.start_from or "none", spec.guess_from or "none"):
        if not re.match(r"^[A-Za-z0-9_.+-]+$", name):
            raise ReferenceRejected(f"jump name {name!r} has characters the encoding does not carry")
    channels = {
        "t": trajectory.t,
        "stance": np.repeat(trajectory.stance.astype(float)[:, None], 4, axis=1),
        **{name: getattr(trajectory, name) for name, _ in TRAJECTORY_CHANNELS[2:]},
    }
    meta = {
        "jump_id": int(jump_id),
        "name": spec.name,
        "t_start": float(t_start),
        "takeoff_velocity_x": float(spec.takeoff_velocity_x),
        "apex_rise": _optional(spec.apex_rise),
        "launch_duration": float(spec.launch_duration),
        "flight_duration": float(spec.flight_duration),
        "horizon": float(spec.horizon),
        "dt": float(spec.dt),
        "max_tilt_deg": _optional(spec.max_tilt_deg),
        "max_angular_momentum": _optional(spec.max_angular_momentum),
        "joint_margin": float(spec.joint_margin),
        "sagittal": int(spec.sagittal),
        "start_from": "none" if spec.start_from is None else spec.start_from,
        "guess_from": "none" if spec.guess_from is None else spec.guess_from,
        "status": trajectory.stats.get("status", "unknown"),
    }
    return encode_channels(channels, meta)


def msg_to_trajectory(msg: Float64MultiArray) -> tuple[Trajectory, PlanHeader]:
    """Decode a planner trajectory; raises :class:`ReferenceRejected` on anything malformed."""
    channels, meta = decode_channels(msg)
    missing = [name for name, _ in TRAJECTORY_CHANNELS if name not in channels]
    if missing:
        raise ReferenceRejected(f"trajectory lacks channels {missing}")
    wrong = [f"{n}[{channels[n].shape[1]}≠{w}]" for n, w in TRAJECTORY_CHANNELS if channels[n].shape[1] != w]
    if wrong:
        raise ReferenceRejected(f"channel widths {wrong}")
    try:
        spec = JumpSpec(
            name=meta["name"],
            takeoff_velocity_x=float(meta["takeoff_velocity_x"]),
            apex_rise=_read_optional(meta["apex_rise"]),
            launch_duration=float(meta["launch_duration"]),
            flight_duration=float(meta["flight_duration"]),
            horizon=float(meta["horizon"]),
            dt=float(meta["dt"]),
            # the planner's bounds, absent in bags recorded before the encoding carried them
            max_tilt_deg=_read_optional(meta.get("max_tilt_deg", "none")),
            max_angular_momentum=_read_optional(meta.get("max_angular_momentum", "none")),
            joint_margin=float(meta.get("joint_margin", 0.0)),
            sagittal=meta.get("sagittal", "0") == "1",
            start_from=None if meta.get("start_from", "none") == "none" else str(meta["start_from"]),
            guess_from=None if meta.get("guess_from", "none") == "none" else str(meta["guess_from"]),
        )
        header = PlanHeader(jump_id=int(meta["jump_id"]), t_start=float(meta["t_start"]), meta=meta)
    except (KeyError, ValueError) as exc:
        raise ReferenceRejected(f"bad or missing metadata: {exc}") from exc
    knots = channels["t"].shape[0]
    if knots != spec.n_intervals + 1:
        raise ReferenceRejected(f"{knots} knots, the jump spec has {spec.n_intervals + 1}")
    t = channels["t"][:, 0]
    if np.any(np.diff(t) <= 0):
        raise ReferenceRejected("knot times are not increasing")
    stance = channels["stance"]
    if not np.all((stance == 0.0) | (stance == 1.0)):
        raise ReferenceRejected("stance flags must be 0 or 1")
    trajectory = Trajectory(
        spec=spec,
        t=t.copy(),
        stance=stance[:, 0] == 1.0,
        rho=channels["rho"].reshape(knots, 4, 3).copy(),
        f=channels["f"].reshape(knots, 4, 3).copy(),
        beta=channels["beta"].reshape(knots, 4, 4).copy(),
        **{n: channels[n].copy() for n in ("q", "v", "r", "rd", "rdd", "h", "hd")},
        stats={"status": meta.get("status", "unknown")},
    )
    return trajectory, header


def _time(seconds: float) -> Time:
    sec = math.floor(seconds)
    return Time(sec=int(sec), nanosec=min(round((seconds - sec) * 1e9), 999_999_999))


def trajectory_to_path(trajectory: Trajectory, t_start: float, frame_id: str = "odom") -> Path:
    """The CoM as nav_msgs/Path (one pose per knot, stamped t_start + t, base orientation)."""
    path = Path()
    path.header.frame_id = frame_id
    path.header.stamp = _time(t_start)
    for k, t in enumerate(trajectory.t):
        pose = PoseStamped()
        pose.header.frame_id = frame_id
        pose.header.stamp = _time(t_start + float(t))
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(x) for x in trajectory.r[k])
        qx, qy, qz, qw = (float(x) for x in trajectory.q[k, 3:7])
        pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z, pose.pose.orientation.w = (
            qx,
            qy,
            qz,
            qw,
        )
        path.poses.append(pose)
    return path
