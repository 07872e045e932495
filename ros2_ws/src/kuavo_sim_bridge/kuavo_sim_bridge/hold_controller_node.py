"""``hold_controller_node``: FALLBACK / TEST controller, holds the ``home`` posture with joint PD.

Not the paper's controller: it closes the loop (sim -> /joint_states -> this ->
/joint_commands -> sim) before the whole-body controller exists, and it is the
safe mode other controllers fall back to. Each command carries the stamp of the
/joint_states it answers, as lockstep requires.
"""

from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor
from sensor_msgs.msg import JointState

from kuavo_description.model import load_kuavo
from kuavo_description.ros_common import STREAM_QOS, GraphNode, ReasonLog, run_node
from kuavo_sim_bridge import codec
from kuavo_sim_bridge.hold_controller import HoldGains, JointPdHold

JOINT_TYPES = ("hip_yaw", "hip_roll", "hip_pitch", "knee_pitch", "ankle_pitch")


class HoldControllerNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("hold_controller_node")
        kuavo = load_kuavo()
        defaults = HoldGains()
        ro = ParameterDescriptor(read_only=True)
        kp = {j: float(self.declare_parameter(f"kp.{j}", defaults.kp[j], ro).value) for j in JOINT_TYPES}
        kd = {j: float(self.declare_parameter(f"kd.{j}", defaults.kd[j], ro).value) for j in JOINT_TYPES}
        self.names = kuavo.joint_names
        self.law = JointPdHold(self.names, kuavo.torque_limits, HoldGains(kp=kp, kd=kd))
        home = kuavo.params.home_joint_positions
        self.q_ref = [home[n] for n in self.names]
        self.pub = self.create_publisher(JointState, "/joint_commands", STREAM_QOS)
        self.create_subscription(JointState, "/joint_states", self._on_state, STREAM_QOS)
        self.rejected = 0
        self.reasons = ReasonLog(self)
        self.get_logger().info("holding 'home' with joint PD (fallback/test controller)")

    def _on_state(self, msg: JointState) -> None:
        try:
            q, qd = codec.joint_positions_velocities(msg, self.names)
            tau = self.law.torques(self.q_ref, q, qd)
        except (codec.MessageRejected, ValueError) as exc:
            self.rejected += 1
            self.reasons.warn("/joint_states", str(exc))
            return
        out = JointState()
        out.header.stamp = msg.header.stamp
        out.name = list(self.names)
        out.effort = tau.tolist()
        self.pub.publish(out)


def main(args: list[str] | None = None) -> None:
    run_node(HoldControllerNode, args)


if __name__ == "__main__":
    main()
