"""The robot state from /odom + /joint_states, and pairing the two by stamp (no rclpy).

Used by every controller node (MPC, IK, WBC): one conversion, one set of checks. Imports
message packages only, so it is tested without a graph.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from kuavo_description.model import KuavoModel


class StateRejected(ValueError):
    """/odom or /joint_states is malformed; the reason is the exception text."""


def stamp_ns(msg) -> int:
    """header.stamp in integer nanoseconds (exact matching key)."""
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def seconds(stamp: int) -> float:
    """Integer nanoseconds → seconds, correctly rounded (every node converts stamps this one way)."""
    return stamp / 1e9


def configuration(kuavo: KuavoModel, odom: Odometry, joints: JointState) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio (q, v) from the estimated base (/odom, twist in base_link) and the encoders.

    Raises:
        StateRejected: a leg joint missing, inconsistent lengths, non-finite values or a
            quaternion far from unit norm.
    """
    names = kuavo.joint_names
    index = {n: i for i, n in enumerate(joints.name)}
    missing = [n for n in names if n not in index]
    if missing:
        raise StateRejected(f"/joint_states lacks {missing}")
    if len(joints.position) != len(joints.name) or len(joints.velocity) != len(joints.name):
        raise StateRejected(
            f"/joint_states has {len(joints.name)} names, {len(joints.position)} positions, "
            f"{len(joints.velocity)} velocities"
        )
    p, o = odom.pose.pose.position, odom.pose.pose.orientation
    lin, ang = odom.twist.twist.linear, odom.twist.twist.angular
    q = np.zeros(kuavo.pin_model.nq)
    v = np.zeros(kuavo.pin_model.nv)
    q[0:7] = (p.x, p.y, p.z, o.x, o.y, o.z, o.w)
    v[0:6] = (lin.x, lin.y, lin.z, ang.x, ang.y, ang.z)
    q[kuavo.pin_q_index] = [joints.position[index[n]] for n in names]
    v[kuavo.pin_v_index] = [joints.velocity[index[n]] for n in names]
    if not (np.isfinite(q).all() and np.isfinite(v).all()):
        raise StateRejected("state has non-finite values")
    norm = float(np.linalg.norm(q[3:7]))
    if abs(norm - 1.0) > 1e-3:
        raise StateRejected(f"/odom orientation is not a unit quaternion (norm {norm:.4f})")
    q[3:7] /= norm
    return q, v


class StampMatcher:
    """Collects messages of several streams and releases them when one stamp is complete.

    Ticks complete in any order; incomplete ones older than ``max_pending`` newer ticks are
    dropped (counted in ``dropped``).
    """

    def __init__(self, keys: tuple[str, ...], max_pending: int = 200) -> None:
        self.keys = tuple(keys)
        self.max_pending = max_pending
        self.pending: dict[int, dict] = {}
        self.dropped = 0

    def add(self, key: str, msg, stamp: int | None = None) -> tuple[int, dict] | None:
        """Add one message (stamped by its header, or ``stamp`` [ns] for a header-less payload);
        returns (stamp_ns, {key: msg}) when its tick became complete."""
        stamp = stamp_ns(msg) if stamp is None else int(stamp)
        slot = self.pending.setdefault(stamp, {})
        slot[key] = msg
        if len(slot) == len(self.keys):
            return stamp, self.pending.pop(stamp)
        while len(self.pending) > self.max_pending:
            del self.pending[min(self.pending)]
            self.dropped += 1
        return None


class PendingTicks:
    """Complete state ticks waiting, in stamp order, for what their consumer needs (lockstep).

    :meth:`add` pairs /odom and /joint_states through a :class:`StampMatcher` and queues a
    tick once both are in; :meth:`drain` hands queued ticks, oldest first, to ``handle`` as
    long as ``resolve`` says their input is ready.
    """

    def __init__(self, keys: tuple[str, ...] = ("odom", "joints"), max_pending: int = 200) -> None:
        self.matcher = StampMatcher(keys, max_pending)
        self.waiting: list[tuple[int, float, dict]] = []  # (stamp [ns], arrival [s, wall], messages)

    def add(self, key: str, msg, now: float, stamp: int | None = None) -> bool:
        """Add one message received at wall time ``now``; True when it completed a tick."""
        complete = self.matcher.add(key, msg, stamp)
        if complete is None:
            return False
        self.waiting.append((complete[0], now, complete[1]))
        self.waiting.sort(key=lambda item: item[0])
        return True

    def drain(
        self,
        resolve: Callable[[int, bool], tuple[Any, bool]],
        handle: Callable[[int, dict, Any], None],
        flush_before: float | None = None,
    ) -> None:
        """Handle ticks in order. ``resolve(stamp, late)`` → (input, ready); a tick that arrived
        before ``flush_before`` is *late* (its consumer should stop waiting)."""
        while self.waiting:
            stamp, arrived, msgs = self.waiting[0]
            value, ready = resolve(stamp, flush_before is not None and arrived < flush_before)
            if not ready:
                return
            self.waiting.pop(0)
            handle(stamp, msgs, value)
