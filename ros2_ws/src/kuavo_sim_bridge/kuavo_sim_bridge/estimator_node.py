"""``estimator_node``: /odom from /imu, /joint_states and the foot contact sensing.

Synchronises the three inputs by header stamp: when the joint states, the IMU
and both foot wrenches of one tick are in, it runs one Kalman step
(:mod:`kuavo_sim_bridge.estimator`) and publishes /odom with that stamp. It never
subscribes to /ground_truth/odom. /diagnostics (10 Hz): rejected and dropped ticks, and the
publishers its subscriptions have matched.
"""

from __future__ import annotations

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from sensor_msgs.msg import Imu, JointState

from kuavo_description.contact import sole_in_contact
from kuavo_description.ros_common import STREAM_QOS, GraphNode, ReasonLog, declare_config, diagnostic, run_node
from kuavo_sim_bridge import codec
from kuavo_sim_bridge.estimator import BaseEstimator, EstimatorConfig, EstimatorInputError

SOLES = ("l_sole", "r_sole")
INPUTS = ("joints", "imu", *SOLES)
MAX_PENDING = 50


class EstimatorNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("estimator_node")
        ro = ParameterDescriptor(read_only=True)
        self.contact_force_threshold = float(self.declare_parameter("contact_force_threshold", 20.0, ro).value)
        self.estimator = BaseEstimator(declare_config(self, EstimatorConfig))
        self.names = self.estimator.kuavo.joint_names
        self.pending: dict[int, dict] = {}
        self.last_stamp: int | None = None
        self.rejected = 0
        self.reasons = ReasonLog(self)
        self.dropped = 0
        self.pub = self.create_publisher(Odometry, "/odom", STREAM_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(0.1, self._diagnostics)
        self.create_subscription(JointState, "/joint_states", lambda m: self._add(m, "joints"), STREAM_QOS)
        self.create_subscription(Imu, "/imu", lambda m: self._add(m, "imu"), STREAM_QOS)
        for sole in SOLES:
            self.create_subscription(
                WrenchStamped, f"/foot_contact/{sole}", lambda m, s=sole: self._add(m, s), STREAM_QOS
            )

    def _diagnostics(self) -> None:
        level = DiagnosticStatus.WARN if self.rejected or self.dropped else DiagnosticStatus.OK
        message = "estimating" if self.last_stamp is not None else "waiting for inputs"
        values = {"rejected": self.rejected, "dropped": self.dropped, "pending": len(self.pending)}
        self.diag_pub.publish(diagnostic(self, level, message, values))

    def _add(self, msg, key: str) -> None:
        stamp = codec.to_ns(msg.header.stamp)
        if self.last_stamp is not None and stamp <= self.last_stamp:
            if stamp < self.last_stamp - 1_000_000_000:  # time went back by > 1 s: the sim was reset
                self.get_logger().info("time jumped back: resetting the estimator")
                self.estimator.initialized = False
                self.last_stamp = None
                self.pending.clear()
            else:
                self.dropped += 1
                return
        self.pending.setdefault(stamp, {})[key] = msg
        # Process ticks in stamp order; an incomplete oldest tick holds the newer ones back
        # until it completes or MAX_PENDING newer ticks have piled up (then it is dropped).
        while self.pending:
            oldest = min(self.pending)
            if len(self.pending[oldest]) == len(INPUTS):
                self._update(oldest, self.pending.pop(oldest))
            elif len(self.pending) > MAX_PENDING:
                del self.pending[oldest]
                self.dropped += 1
                self.get_logger().warning(
                    f"dropped incomplete inputs of t={oldest * 1e-9:.3f} s", throttle_duration_sec=1.0
                )
            else:
                break

    def _update(self, stamp: int, msgs: dict) -> None:
        dt = 0.002 if self.last_stamp is None else (stamp - self.last_stamp) / 1e9
        try:
            q, qd = codec.joint_positions_velocities(msgs["joints"], self.names)
            quat, gyro, accel = codec.imu_arrays(msgs["imu"])
            feet = [sole_in_contact(codec.wrench_arrays(msgs[s])[0], self.contact_force_threshold) for s in SOLES]
            state = self.estimator.update(dt, q, qd, quat, gyro, accel, np.repeat(feet, 2))
        except (codec.MessageRejected, EstimatorInputError) as exc:
            self.rejected += 1
            self.reasons.warn("inputs", f"{exc} (t={stamp * 1e-9:.3f} s)")
            return
        self.last_stamp = stamp
        self.pub.publish(
            codec.odometry(
                stamp * 1e-9,
                state.p_W_base,
                state.quat_WB_xyzw,
                state.v_B_base,
                state.omega_B,
                "odom",
                state.position_std,
            )
        )


def main(args: list[str] | None = None) -> None:
    run_node(EstimatorNode, args)


if __name__ == "__main__":
    main()
