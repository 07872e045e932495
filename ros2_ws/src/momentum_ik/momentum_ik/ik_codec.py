"""/ik/reference: the whole-body reference as sensor_msgs/JointState (the one codec; no rclpy).

Self-describing by name (any order; decoders look names up), ``header.stamp`` = the state
tick the reference answers, ``header.frame_id`` = ``odom;version=2``:

* the 10 leg joints by their URDF names: position [rad], velocity [rad/s], effort =
  reference acceleration [rad/s²];
* ``base/x``, ``base/y``, ``base/z``: base_link position in odom [m], its linear
  velocity in odom [m/s], effort = R_WB a_lin (Pinocchio's free-flyer acceleration in
  odom axes) [m/s²];
* ``base/rx``, ``base/ry``, ``base/rz``: base_link orientation as a rotation vector
  (log of R_WB) [rad], its angular velocity in odom [rad/s], effort = R_WB a_ang [rad/s²];
* ``contact/l_heel`` … ``contact/r_toe``: position 1.0 in stance, 0.0 in flight;
* optional ``force/<point>/x|y|z``: the MPC's contact force for the WBC to track, in odom
  [N] (position); present only when the WBC should track it;
* optional ``momentum/x|y|z``: the centroidal angular momentum for the WBC to track
  [N·m·s] (position); present only when the WBC should track it;
* optional ``phase/landing``: position 1.0 when the reference is the landing phase's (the
  WBC weighs its torso task for it); absent otherwise.

Velocity and effort are 0 where the table gives no meaning. ``effort`` is empty when the
sender has no acceleration (the receiver then differences velocities). Round trip is
exact to rounding of the rotation vector and of the base frame change (1e-15).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sensor_msgs.msg import JointState

from kuavo_description.model import KuavoModel
from kuavo_description.parameters import CONTACT_POINTS
from momentum_ik.reference_wire import base_from_wire, base_to_wire

FRAME = "odom;version=2"
BASE_NAMES = ("base/x", "base/y", "base/z", "base/rx", "base/ry", "base/rz")
CONTACT_NAMES = tuple(f"contact/{n}" for n in CONTACT_POINTS)
FORCE_NAMES = tuple(f"force/{n}/{axis}" for n in CONTACT_POINTS for axis in "xyz")
MOMENTUM_NAMES = ("momentum/x", "momentum/y", "momentum/z")
LANDING_NAME = "phase/landing"


@dataclass(frozen=True)
class IkReference:
    """A decoded /ik/reference (Pinocchio order; None where the message has none)."""

    t: float
    q: np.ndarray
    v: np.ndarray
    stance: np.ndarray
    a: np.ndarray | None = None
    f_W: np.ndarray | None = None  # (4, 3) [N]
    h: np.ndarray | None = None  # (3,) [N·m·s]
    landing: bool = False


class ReferenceRejected(ValueError):
    """A /ik/reference message is malformed; the reason is the exception text."""


def _time(t: float):
    ns = round(t * 1e9)
    msg = JointState().header.stamp
    msg.sec, msg.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    return msg


def reference_to_msg(
    kuavo: KuavoModel,
    t: float,
    q: np.ndarray,
    v: np.ndarray,
    stance: np.ndarray,
    a: np.ndarray | None = None,
    f_W: np.ndarray | None = None,
    h: np.ndarray | None = None,
    landing: bool = False,
) -> JointState:
    """Encode (q, v, a) (Pinocchio order), the stance flags, the optional force and momentum
    targets and the landing flag at t [s]."""
    base_q, base_v, base_a = base_to_wire(q, v, a)
    msg = JointState()
    msg.header.stamp = _time(t)
    msg.header.frame_id = FRAME
    names = [*kuavo.joint_names, *BASE_NAMES, *CONTACT_NAMES]
    position = [q[kuavo.pin_q_index], base_q, np.asarray(stance, dtype=float)]
    velocity = [v[kuavo.pin_v_index], base_v, np.zeros(len(CONTACT_NAMES))]
    effort = None if a is None else [a[kuavo.pin_v_index], base_a, np.zeros(len(CONTACT_NAMES))]
    flag = np.ones(1) if landing else None
    for extra_names, values in ((FORCE_NAMES, f_W), (MOMENTUM_NAMES, h), ((LANDING_NAME,), flag)):
        if values is not None:
            names += extra_names
            position.append(np.asarray(values, dtype=float).reshape(len(extra_names)))
            velocity.append(np.zeros(len(extra_names)))
            if effort is not None:
                effort.append(np.zeros(len(extra_names)))
    msg.name = names
    msg.position = np.concatenate(position).tolist()
    msg.velocity = np.concatenate(velocity).tolist()
    msg.effort = [] if effort is None else np.concatenate(effort).tolist()
    return msg


def msg_to_reference(kuavo: KuavoModel, msg: JointState) -> IkReference:
    """The reference in a message; raises :class:`ReferenceRejected` with the reason."""
    if msg.header.frame_id != FRAME:
        raise ReferenceRejected(f"frame_id must be {FRAME!r}, got {msg.header.frame_id!r}")
    n = len(msg.name)
    if len(msg.position) != n or len(msg.velocity) != n or len(msg.effort) not in (0, n):
        raise ReferenceRejected(
            f"{n} names but {len(msg.position)} positions, {len(msg.velocity)} velocities "
            f"and {len(msg.effort)} efforts (0 or one per name)"
        )
    index = {name: i for i, name in enumerate(msg.name)}
    wanted = (*kuavo.joint_names, *BASE_NAMES, *CONTACT_NAMES)
    missing = [name for name in wanted if name not in index]
    if missing:
        raise ReferenceRejected(f"reference lacks {missing}")
    all_position, all_velocity = np.asarray(msg.position, dtype=float), np.asarray(msg.velocity, dtype=float)
    all_effort = np.asarray(msg.effort, dtype=float)
    if not all(np.isfinite(x).all() for x in (all_position, all_velocity, all_effort)):
        raise ReferenceRejected("reference has non-finite values")
    rows = [index[name] for name in wanted]
    position, velocity = all_position[rows], all_velocity[rows]
    nj = len(kuavo.joint_names)
    q = np.zeros(kuavo.pin_model.nq)
    v = np.zeros(kuavo.pin_model.nv)
    a = np.zeros(kuavo.pin_model.nv) if all_effort.size else None
    effort = all_effort[rows][nj : nj + 6] if a is not None else None
    base_from_wire(position[nj : nj + 6], velocity[nj : nj + 6], effort, q, v, a)
    q[kuavo.pin_q_index] = position[:nj]
    v[kuavo.pin_v_index] = velocity[:nj]
    if a is not None:
        a[kuavo.pin_v_index] = all_effort[rows][:nj]
    optional = {}
    for key, names in (("f_W", FORCE_NAMES), ("h", MOMENTUM_NAMES)):
        present = [name in index for name in names]
        if any(present) and not all(present):
            raise ReferenceRejected(f"reference has some but not all of {names}")
        optional[key] = all_position[[index[name] for name in names]].copy() if all(present) else None
    f_W = None if optional["f_W"] is None else optional["f_W"].reshape(4, 3)
    stance = position[nj + 6 :] > 0.5
    t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    landing = LANDING_NAME in index and all_position[index[LANDING_NAME]] > 0.5
    return IkReference(t, q, v, stance, a, f_W, optional["h"], bool(landing))
