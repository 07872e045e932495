"""``supervisor_node``: /foot_contact/* + /planner/reference → /supervisor/phase at the control rate.

Owns the jump sequence and the phases (:class:`cdm_planner.supervisor.JumpSupervisor`):
each published plan (a new ``jump_id`` on /planner/reference) is queued to start at its
``t_start``; every state tick (both /foot_contact wrenches of one stamp) advances the
phase on measured contact (:func:`kuavo_description.contact.sole_in_contact`) and is
answered by one /supervisor/phase message with that stamp (:mod:`cdm_planner.phase_codec`),
which the MPC, IK and WBC nodes act on. The ticks where the phase changes (a jump starts,
takes off, touches down, ends) are also published on /supervisor/transition (latched): a
few messages per jump, for nodes that need the events, not the 500 Hz stream (the planner's
``keep_jumping``). /diagnostics carries the phase, the jump counters
and the measured takeoff and touchdown of the last jump.

Invalid inputs are logged with the reason and skipped; a tick whose wrenches are
malformed is not answered (its consumers fall back on their own timeouts).
"""

from __future__ import annotations

import math

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor
from std_msgs.msg import Float64MultiArray

from cdm_planner import phase_codec, reference_codec
from cdm_planner.supervisor import JumpSupervisor
from kuavo_description.contact import CONTACT_FORCE_THRESHOLD, sole_in_contact
from kuavo_description.ros_common import LATCHED_QOS, STREAM_QOS, GraphNode, ReasonLog, diagnostic, run_node
from kuavo_description.state_codec import StampMatcher, seconds

SOLES = ("l_sole", "r_sole")


class SupervisorNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("supervisor_node")
        ro = ParameterDescriptor(read_only=True)
        debounce = float(self.declare_parameter("debounce", 0.006, ro).value)
        early = float(self.declare_parameter("early", 0.05, ro).value)
        min_flight = float(self.declare_parameter("min_flight", 0.1, ro).value)
        self.threshold = float(self.declare_parameter("contact_force_threshold", CONTACT_FORCE_THRESHOLD, ro).value)
        period = 1.0 / float(self.declare_parameter("diagnostics_rate_hz", 10.0, ro).value)
        if not all(math.isfinite(x) and x >= 0.0 for x in (debounce, early, min_flight, self.threshold)):
            raise ValueError("debounce, early, min_flight and contact_force_threshold must be finite and >= 0")
        self.supervisor = JumpSupervisor(debounce=debounce, early=early, min_flight=min_flight)
        self.matcher = StampMatcher(SOLES)
        self.reasons = ReasonLog(self)
        self.counts = {"ticks": 0, "jumps_queued": 0, "rejected": 0}
        self.last_stamp: int | None = None
        self.pub = self.create_publisher(Float64MultiArray, "/supervisor/phase", STREAM_QOS)
        self.transition_pub = self.create_publisher(Float64MultiArray, "/supervisor/transition", LATCHED_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        for sole in SOLES:
            self.create_subscription(
                WrenchStamped, f"/foot_contact/{sole}", lambda m, s=sole: self._on_foot(s, m), STREAM_QOS
            )
        self.create_subscription(Float64MultiArray, "/planner/reference", self._on_reference, LATCHED_QOS)
        self.create_timer(period, self._diagnostics)
        self.get_logger().info("jump supervisor ready")

    def _on_reference(self, msg: Float64MultiArray) -> None:
        try:
            trajectory, header = reference_codec.msg_to_trajectory(msg)
            if self.supervisor.knows(header.jump_id):
                return  # the latched copy of a jump already queued
            if self.last_stamp is not None and header.t_start < self.last_stamp * 1e-9:
                raise reference_codec.ReferenceRejected(
                    f"jump {header.jump_id} starts at t={header.t_start:.3f} s, before now "
                    f"(t={self.last_stamp * 1e-9:.3f} s)"
                )
            self.supervisor.add(trajectory.spec.name, trajectory, header.t_start, header.jump_id)
        except (reference_codec.ReferenceRejected, ValueError) as exc:
            self.counts["rejected"] += 1
            self.reasons.warn("/planner/reference", str(exc))
            return
        self.counts["jumps_queued"] += 1
        self.get_logger().info(f"jump {header.jump_id} ({trajectory.spec.name}) queued for t={header.t_start:.3f} s")

    def _on_foot(self, sole: str, msg: WrenchStamped) -> None:
        complete = self.matcher.add(sole, msg)
        if complete is None:
            return
        stamp, msgs = complete
        forces = []
        for s in SOLES:
            f = msgs[s].wrench.force
            forces.append(np.array([f.x, f.y, f.z]))
        if not all(np.isfinite(f).all() for f in forces):
            self.counts["rejected"] += 1
            self.reasons.warn("/foot_contact", f"non-finite force (t={stamp * 1e-9:.3f} s)")
            return
        if self.last_stamp is not None and stamp <= self.last_stamp:
            self.counts["rejected"] += 1
            self.reasons.warn("/foot_contact", f"stamp t={stamp * 1e-9:.3f} s is not newer than the last tick")
            return
        t = seconds(stamp)
        contact = np.array([sole_in_contact(f, self.threshold) for f in forces])
        previous = self.supervisor.phase
        self.supervisor.update(t, contact)
        state = self.supervisor.state(t, contact)
        self.last_stamp = stamp
        self.counts["ticks"] += 1
        msg = phase_codec.phase_to_msg(state)
        self.pub.publish(msg)
        if state.phase != previous:
            self.transition_pub.publish(msg)
            self.get_logger().info(f"t={t:.3f} s: {previous} → {state.phase} (jump {state.jump_id})")

    def _diagnostics(self) -> None:
        s = self.supervisor
        values: dict[str, object] = {"phase": s.phase, "jumps": len(s.records), "queued": len(s.queue), **self.counts}
        if s.records:
            last = s.records[-1]
            values.update(
                jump_id=last.jump_id,
                takeoff=math.nan if last.takeoff is None else last.takeoff,
                touchdown=math.nan if last.touchdown is None else last.touchdown,
            )
        self.diag_pub.publish(diagnostic(self, DiagnosticStatus.OK, s.phase, values))


def main(args: list[str] | None = None) -> None:
    run_node(SupervisorNode, args)


if __name__ == "__main__":
    main()
