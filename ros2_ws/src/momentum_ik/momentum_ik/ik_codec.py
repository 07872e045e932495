"""/ik/reference: the whole-body reference as sensor_msgs/JointState (the one codec; no rclpy).

Self-describing by name (any order; decoders look names up), ``header.stamp`` = the state
tick the reference answers, ``header.frame_id`` = ``odom;version=1``:

* the 10 leg joints by their URDF names: position [rad], velocity [rad/s];
* ``base/x``, ``base/y``, ``base/z``: base_link position in odom [m] and its linear
  velocity in odom [m/s];
* ``base/rx``, ``base/ry``, ``base/rz``: base_link orientation as a rotation vector
  (log of R_WB) [rad] and its angular velocity in odom [rad/s];
* ``contact/l_heel`` … ``contact/r_toe``: position 1.0 in stance, 0.0 in flight; velocity 0.

``effort`` is empty. Round trip is exact to rounding of the rotation vector (1e-15).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from sensor_msgs.msg import JointState

from kuavo_description.model import KuavoModel
from kuavo_description.parameters import CONTACT_POINTS

FRAME = "odom;version=1"
BASE_NAMES = ("base/x", "base/y", "base/z", "base/rx", "base/ry", "base/rz")
CONTACT_NAMES = tuple(f"contact/{n}" for n in CONTACT_POINTS)


class ReferenceRejected(ValueError):
    """A /ik/reference message is malformed; the reason is the exception text."""


def _time(t: float):
    ns = round(t * 1e9)
    msg = JointState().header.stamp
    msg.sec, msg.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
    return msg


def reference_to_msg(kuavo: KuavoModel, t: float, q: np.ndarray, v: np.ndarray, stance: np.ndarray) -> JointState:
    """Encode (q, v) (Pinocchio order) and the stance flags, stamped t [s]."""
    R_WB = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
    msg = JointState()
    msg.header.stamp = _time(t)
    msg.header.frame_id = FRAME
    msg.name = [*kuavo.joint_names, *BASE_NAMES, *CONTACT_NAMES]
    position = np.concatenate([q[kuavo.pin_q_index], q[0:3], pin.log3(R_WB), np.asarray(stance, dtype=float)])
    velocity = np.concatenate([v[kuavo.pin_v_index], R_WB @ v[0:3], R_WB @ v[3:6], np.zeros(len(CONTACT_NAMES))])
    msg.position = position.tolist()
    msg.velocity = velocity.tolist()
    return msg


def msg_to_reference(kuavo: KuavoModel, msg: JointState) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """(t, q, v, stance) from a message; raises :class:`ReferenceRejected` with the reason."""
    if msg.header.frame_id != FRAME:
        raise ReferenceRejected(f"frame_id must be {FRAME!r}, got {msg.header.frame_id!r}")
    if len(msg.position) != len(msg.name) or len(msg.velocity) != len(msg.name):
        raise ReferenceRejected(
            f"{len(msg.name)} names but {len(msg.position)} positions and {len(msg.velocity)} velocities"
        )
    index = {n: i for i, n in enumerate(msg.name)}
    wanted = (*kuavo.joint_names, *BASE_NAMES, *CONTACT_NAMES)
    missing = [n for n in wanted if n not in index]
    if missing:
        raise ReferenceRejected(f"reference lacks {missing}")
    rows = [index[n] for n in wanted]
    position, velocity = np.asarray(msg.position)[rows], np.asarray(msg.velocity)[rows]
    if not (np.all(np.isfinite(position)) and np.all(np.isfinite(velocity))):
        raise ReferenceRejected("reference has non-finite values")
    nj = len(kuavo.joint_names)
    R_WB = pin.exp3(position[nj + 3 : nj + 6])
    q = np.zeros(kuavo.pin_model.nq)
    v = np.zeros(kuavo.pin_model.nv)
    q[0:3] = position[nj : nj + 3]
    q[3:7] = pin.Quaternion(R_WB).coeffs()
    q[kuavo.pin_q_index] = position[:nj]
    v[0:3] = R_WB.T @ velocity[nj : nj + 3]
    v[3:6] = R_WB.T @ velocity[nj + 3 : nj + 6]
    v[kuavo.pin_v_index] = velocity[:nj]
    stance = position[nj + 6 :] > 0.5
    t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    return t, q, v, stance
