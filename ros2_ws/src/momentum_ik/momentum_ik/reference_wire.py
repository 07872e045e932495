"""The base's part of /ik/reference as numbers (ROS-free; :mod:`momentum_ik.ik_codec` writes and
reads the message with these).

The message carries the base position, its orientation as a rotation vector (log of R_WB)
and its velocity and acceleration in odom axes; Pinocchio's q, v, a carry a quaternion and
base_link axes. The round trip rounds at 1e-16.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def base_to_wire(
    q: np.ndarray, v: np.ndarray, a: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The base's six positions (x, y, z, rotation vector), velocities and accelerations (odom
    axes) as the message carries them."""
    R_WB = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
    position = np.concatenate([q[0:3], pin.log3(R_WB)])
    velocity = np.concatenate([R_WB @ v[0:3], R_WB @ v[3:6]])
    accel = None if a is None else np.concatenate([R_WB @ a[0:3], R_WB @ a[3:6]])
    return position, velocity, accel


def base_from_wire(position, velocity, accel, q: np.ndarray, v: np.ndarray, a: np.ndarray | None) -> None:
    """Inverse of :func:`base_to_wire`, into the base rows of q, v (and a)."""
    R_WB = pin.exp3(np.asarray(position[3:6], dtype=float))
    q[0:3] = position[0:3]
    q[3:7] = pin.Quaternion(R_WB).coeffs()
    v[0:3] = R_WB.T @ velocity[0:3]
    v[3:6] = R_WB.T @ velocity[3:6]
    if a is not None:
        a[0:3] = R_WB.T @ accel[0:3]
        a[3:6] = R_WB.T @ accel[3:6]


def through_the_wire(
    q: np.ndarray, v: np.ndarray, a: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(q, v, a) as a receiver of /ik/reference decodes them (ROS-free): the base orientation
    through its rotation vector and the base rates through odom axes, which rounds them at
    1e-16. The in-process loop gives its WBC this, so that it computes what the node graph's
    wbc_node does."""
    position, velocity, accel = base_to_wire(q, v, a)
    q_out, v_out = np.array(q, dtype=float), np.array(v, dtype=float)
    a_out = None if a is None else np.array(a, dtype=float)
    base_from_wire(position, velocity, accel, q_out, v_out, a_out)
    return q_out, v_out, a_out
