"""``wbc_node``: /odom + /joint_states + /ik/reference → /joint_commands (the whole-body QP).

Each state tick (an /odom and the /joint_states of the same stamp) is answered by exactly
one /joint_commands message with that stamp (lockstep: the sim steps when it has it).

* In lockstep (``lockstep: true``) tick t waits for the /ik/reference of stamp t. If a
  newer reference arrives first (the IK skipped t), or none within ``reference_wait``
  seconds of wall time (the IK is gone), the newest older reference is used.
* In realtime the newest reference is used.
* A reference older than ``wbc.reference_timeout`` (sim time), none at all, or a failed QP
  switches this tick to the safe mode, joint damping; /diagnostics says why and counts it.

The reference acceleration is the one the IK sends with its reference (the difference of
consecutive reference velocities if it sends none); the MPC's contact forces and the
angular-momentum target are tracked when the reference carries them (the supervised IK
sends them in the phases it is configured for).
"""

from __future__ import annotations

import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from sensor_msgs.msg import JointState

from kuavo_description.model import load_kuavo
from kuavo_description.ros_common import STREAM_QOS, GraphNode, ReasonLog, declare_config, diagnostic, run_node
from kuavo_description.state_codec import PendingTicks, StateRejected, configuration, seconds, stamp_ns
from momentum_ik import ik_codec
from momentum_ik.config import WbcConfig
from momentum_ik.wbc import WbcFailed, WbcReference, WholeBodyController

MAX_REFERENCES = 100


class WbcNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("wbc_node")
        ro = ParameterDescriptor(read_only=True)
        self.lockstep = bool(self.declare_parameter("lockstep", True, ro).value)
        self.reference_wait = float(self.declare_parameter("reference_wait", 1.0, ro).value)
        self.kuavo = load_kuavo()
        self.config = declare_config(self, WbcConfig, "wbc.")
        self.wbc = WholeBodyController(self.kuavo, self.config)
        self.ticks = PendingTicks()  # state ticks held for their reference
        self.references: dict[int, ik_codec.IkReference] = {}
        self.previous_ref: tuple[int, np.ndarray] | None = None
        self.counts = {"commands": 0, "qp": 0, "damping": 0, "qp_failed": 0, "rejected": 0}
        self.mode, self.reason = "waiting", "no state yet"
        self.last_ms = math.nan
        self.reasons = ReasonLog(self)
        self.pub = self.create_publisher(JointState, "/joint_commands", STREAM_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(Odometry, "/odom", lambda m: self._on_state("odom", m), STREAM_QOS)
        self.create_subscription(JointState, "/joint_states", lambda m: self._on_state("joints", m), STREAM_QOS)
        self.create_subscription(JointState, "/ik/reference", self._on_reference, STREAM_QOS)
        self.create_timer(0.1, self._diagnostics)
        self.create_timer(0.05, lambda: self._drain(flush_before=time.monotonic() - self.reference_wait))
        self.get_logger().info(f"WBC ready ({'lockstep' if self.lockstep else 'realtime'})")

    def _on_reference(self, msg: JointState) -> None:
        try:
            reference = ik_codec.msg_to_reference(self.kuavo, msg)
        except ik_codec.ReferenceRejected as exc:
            self.counts["rejected"] += 1
            self.reasons.warn("/ik/reference", str(exc))
            return
        self.references[stamp_ns(msg)] = reference
        while len(self.references) > MAX_REFERENCES:
            del self.references[min(self.references)]
        self._drain()

    def _on_state(self, key: str, msg) -> None:
        if self.ticks.add(key, msg, time.monotonic()):
            self._drain()

    def _reference_for(self, stamp: int, late: bool) -> tuple[int | None, bool]:
        """(stamp of the reference to use or None, ready)."""
        if stamp in self.references:
            return stamp, True
        older = [s for s in self.references if s < stamp]
        newer = any(s > stamp for s in self.references)
        if not self.lockstep or newer or late:
            return (max(older) if older else None), True
        return None, False

    def _drain(self, flush_before: float | None = None) -> None:
        self.ticks.drain(self._reference_for, self._command, flush_before)

    def _command(self, stamp: int, msgs: dict, ref_stamp: int | None) -> None:
        try:
            q, v = configuration(self.kuavo, msgs["odom"], msgs["joints"])
        except StateRejected as exc:
            self.counts["rejected"] += 1
            self.reasons.warn("state", f"{exc} (t={stamp * 1e-9:.3f} s)")
            # Still answer the tick: damping from the encoders alone if they are usable.
            v = np.zeros(self.kuavo.pin_model.nv)
            velocities = dict(zip(msgs["joints"].name, msgs["joints"].velocity, strict=False))
            v[self.kuavo.pin_v_index] = [velocities.get(n, 0.0) for n in self.kuavo.joint_names]
            self._publish(stamp, self.wbc.damping_torques(v), "damping", f"state rejected: {exc}")
            return
        age = math.inf if ref_stamp is None else (stamp - ref_stamp) * 1e-9
        if age > self.config.reference_timeout:
            why = "no reference yet" if ref_stamp is None else f"reference {age * 1e3:.0f} ms old"
            self._publish(stamp, self.wbc.damping_torques(v), "damping", why)
            return
        ref = self.references[ref_stamp]
        a_ref = ref.a
        if a_ref is None:
            a_ref = np.zeros_like(ref.v)
            if self.previous_ref is not None and 0 < ref_stamp - self.previous_ref[0] <= round(0.02 * 1e9):
                a_ref = (ref.v - self.previous_ref[1]) / seconds(ref_stamp - self.previous_ref[0])
        self.previous_ref = (ref_stamp, ref.v)
        started = time.perf_counter()
        try:
            out = self.wbc.solve(q, v, WbcReference(ref.q, ref.v, a_ref, ref.stance, ref.f_W, ref.h, ref.landing))
        except (WbcFailed, ValueError) as exc:
            self.counts["qp_failed"] += 1
            self.reasons.warn("QP", f"{exc} (t={stamp * 1e-9:.3f} s)")
            self._publish(stamp, self.wbc.damping_torques(v), "damping", f"QP failed: {exc}")
            return
        self.last_ms = (time.perf_counter() - started) * 1e3
        self._publish(stamp, out.tau, "qp", "tracking")

    def _publish(self, stamp: int, tau: np.ndarray, mode: str, reason: str) -> None:
        if mode != self.mode:  # rclpy wants one severity per call site
            if mode == "damping":
                self.get_logger().warning(f"damping: {reason} (t={stamp * 1e-9:.3f} s)")
            else:
                self.get_logger().info(f"{mode}: {reason} (t={stamp * 1e-9:.3f} s)")
        self.mode, self.reason = mode, reason
        self.counts[mode] += 1
        self.counts["commands"] += 1
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        msg.name = list(self.kuavo.joint_names)
        msg.effort = [float(x) for x in tau]
        self.pub.publish(msg)

    def _diagnostics(self) -> None:
        values = {**self.counts, "mode": self.mode, "reason": self.reason, "last_qp_ms": self.last_ms}
        level = DiagnosticStatus.OK if self.mode == "qp" else DiagnosticStatus.WARN
        self.diag_pub.publish(diagnostic(self, level, f"{self.mode}: {self.reason}", values))


def main(args: list[str] | None = None) -> None:
    run_node(WbcNode, args)


if __name__ == "__main__":
    main()
