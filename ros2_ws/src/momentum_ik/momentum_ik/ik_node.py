"""``ik_node``: /odom + /joint_states + /mpc/plan → /ik/reference at the control rate (CMIK + landing).

Each state tick (an /odom and the /joint_states of the same stamp) gets one reference with
that stamp (:mod:`momentum_ik.ik_codec`), computed by
:class:`momentum_ik.ik_controller.CentroidalIkController` (Eq. 19 or 18, landing Eq. 22).

Lockstep (:class:`momentum_ik.lockstep_plans.LockstepPlans`, the rule): the reference of
tick t uses the plan the MPC computed from the state of the last MPC tick at least
``plan_delay`` before t (its ``state_stamp``). Once the MPC has published, the node waits
for exactly that plan, so the same seed gives the same trace; if it has not come
``plan_wait`` seconds of wall time later, the newest plan is used and counted. Without any
plan (or with one older than ``plan_timeout``) the IK holds the standing posture. Invalid
inputs are logged with the reason and skipped.

Supervised (``supervised: true``, the jumping graph): each tick also waits for its
/supervisor/phase; while no jump is current the IK holds the standing posture (no plan is
awaited), while one is, it waits for the plan of the last MPC tick since jumping began (the
jump became current from standing; a chained jump's first ticks before its first MPC tick
keep the plan of the jump it lands from, as in the in-process loop), and
:class:`momentum_ik.jump_stage.JumpIk` (the in-process loop's own stage) turns the phase
into the stance, the resyncs at takeoff and touchdown and the WBC's force and momentum
targets (in the phases ``force_feedforward_phases`` / ``momentum_task_phases``), and the IK
follows the measured configuration in ``follow_measured_phases``.
Every reference carries the IK's acceleration.
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from cdm_planner import phase_codec, reference_codec
from kuavo_description.model import load_kuavo
from kuavo_description.ros_common import STREAM_QOS, GraphNode, ReasonLog, declare_config, diagnostic, run_node
from kuavo_description.state_codec import PendingTicks, StateRejected, configuration, seconds
from kuavo_description.typed_config import ConfigError
from momentum_ik import ik_codec
from momentum_ik.cmik import CmikFailed, TargetRejected
from momentum_ik.config import CmikConfig, LandingGains
from momentum_ik.ik_controller import CentroidalIkController
from momentum_ik.jump_stage import FEEDFORWARD_PHASES, FOLLOW_PHASES, JumpIk
from momentum_ik.lockstep_plans import LockstepPlans
from momentum_ik.plan_sampling import MpcPlan, PlanRejected

MAX_PHASES = 400


class IkNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("ik_node")
        ro = ParameterDescriptor(read_only=True)
        form = str(self.declare_parameter("form", "simplified", ro).value)
        self.control_period = float(self.declare_parameter("control_period", 0.002, ro).value)
        self.mpc_period = float(self.declare_parameter("mpc_period", 0.01, ro).value)
        self.plan_delay = float(self.declare_parameter("plan_delay", 0.01, ro).value)
        self.plan_wait = float(self.declare_parameter("plan_wait", 1.0, ro).value)
        plan_timeout = float(self.declare_parameter("plan_timeout", 0.05, ro).value)
        self.supervised = bool(self.declare_parameter("supervised", False, ro).value)
        force_phases = list(self.declare_parameter("force_feedforward_phases", list(FEEDFORWARD_PHASES), ro).value)
        momentum_phases = list(self.declare_parameter("momentum_task_phases", list(FEEDFORWARD_PHASES), ro).value)
        follow_phases = list(self.declare_parameter("follow_measured_phases", list(FOLLOW_PHASES), ro).value)
        if not (self.control_period > 0 and self.mpc_period > 0 and self.plan_delay >= 0):
            raise ConfigError("control_period and mpc_period must be positive, plan_delay non-negative")
        self.kuavo = load_kuavo()
        self.controller = CentroidalIkController(
            self.kuavo,
            declare_config(self, CmikConfig, "cmik."),
            declare_config(self, LandingGains, "landing."),
            form=form,
            plan_timeout=plan_timeout + self.plan_delay,
        )
        self.jump = JumpIk(
            self.controller,
            tuple(p for p in force_phases if p),
            tuple(p for p in momentum_phases if p),
            tuple(p for p in follow_phases if p),
        )
        self.ticks = PendingTicks(("odom", "joints", "phase") if self.supervised else ("odom", "joints"))
        self.phases: dict[int, object] = {}  # supervised: the PhaseState of each waiting tick
        self.plans = LockstepPlans(self.mpc_period, self.plan_delay, self.supervised)
        self.last_stamp: int | None = None
        self.counts = {"references": 0, "rejected": 0, "failed": 0}
        self.last_ms = math.nan
        self.reasons = ReasonLog(self)
        self.pub = self.create_publisher(JointState, "/ik/reference", STREAM_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(Odometry, "/odom", lambda m: self._on_state("odom", m), STREAM_QOS)
        self.create_subscription(JointState, "/joint_states", lambda m: self._on_state("joints", m), STREAM_QOS)
        self.create_subscription(Float64MultiArray, "/mpc/plan", self._on_plan, STREAM_QOS)
        if self.supervised:
            self.create_subscription(Float64MultiArray, "/supervisor/phase", self._on_phase, STREAM_QOS)
        self.create_timer(0.1, self._diagnostics)
        self.create_timer(0.05, self._flush_late)
        self.get_logger().info(f"CMIK ({form}) ready")

    # -- inputs -----------------------------------------------------------------------
    def _on_plan(self, msg: Float64MultiArray) -> None:
        try:
            channels, meta = reference_codec.decode_channels(msg)
            plan = MpcPlan.from_channels(channels, meta)
        except (reference_codec.ReferenceRejected, PlanRejected) as exc:
            self.counts["rejected"] += 1
            self.reasons.warn("/mpc/plan", str(exc))
            return
        self.plans.add(plan)
        self._drain()

    def _on_state(self, key: str, msg) -> None:
        if self.ticks.add(key, msg, time.monotonic()):
            self._drain()

    def _on_phase(self, msg: Float64MultiArray) -> None:
        try:
            stamp, state = phase_codec.msg_to_phase(msg)
        except reference_codec.ReferenceRejected as exc:
            self.counts["rejected"] += 1
            self.reasons.warn("/supervisor/phase", str(exc))
            return
        self.phases[stamp] = state
        while len(self.phases) > MAX_PHASES:
            del self.phases[min(self.phases)]
        if self.ticks.add("phase", state, time.monotonic(), stamp):
            self._drain()

    # -- lockstep plan selection ------------------------------------------------------
    def _plan_for(self, stamp: int, late: bool) -> tuple[MpcPlan | None, bool]:
        """(plan, ready): ready is False while the wanted plan may still come."""
        return self.plans.select(stamp, self.phases.get(stamp) if self.supervised else None, late)

    def _drain(self, flush_before: float | None = None) -> None:
        self.ticks.drain(self._plan_for, self._compute, flush_before)

    def _flush_late(self) -> None:
        self._drain(flush_before=time.monotonic() - self.plan_wait)

    # -- one tick ---------------------------------------------------------------------------
    def _compute(self, stamp: int, msgs: dict, plan: MpcPlan | None) -> None:
        t = seconds(stamp)
        dt = self.control_period
        if self.last_stamp is not None and 0 < stamp - self.last_stamp <= round(0.05 * 1e9):
            dt = seconds(stamp - self.last_stamp)
        phase = self.phases.pop(stamp, None)
        if self.supervised:
            self.plans.advance(phase)
        started = time.perf_counter()
        try:
            q, v = configuration(self.kuavo, msgs["odom"], msgs["joints"])
            if self.supervised:
                _, ref = self.jump.step(t, q, v, plan, dt, phase.phase, phase.stance_feet)
                msg = ik_codec.reference_to_msg(
                    self.kuavo, t, ref.q, ref.v, ref.stance, ref.a, ref.f_W, ref.h_ref, ref.landing
                )
            else:
                step = self.controller.step(t, q, v, plan, dt)
                msg = ik_codec.reference_to_msg(self.kuavo, t, step.q, step.v, step.stance, step.a)
        except (StateRejected, TargetRejected, CmikFailed, ValueError) as exc:
            self.counts["rejected" if not isinstance(exc, CmikFailed) else "failed"] += 1
            self.reasons.warn("tick", f"{exc} (t={t:.3f} s)")
            return
        self.last_ms = (time.perf_counter() - started) * 1e3
        self.last_stamp = stamp
        self.counts["references"] += 1
        self.pub.publish(msg)

    def _diagnostics(self) -> None:
        values = {**self.counts, "mode": self.controller.mode, "last_ms": self.last_ms, "form": self.controller.form}
        values["plan_late"], values["dropped_states"] = self.plans.late, self.ticks.matcher.dropped
        level = DiagnosticStatus.WARN if self.counts["failed"] or self.plans.late else DiagnosticStatus.OK
        message = self.controller.mode if self.controller.initialised else "waiting for state"
        self.diag_pub.publish(diagnostic(self, level, message, values))


def main(args: list[str] | None = None) -> None:
    run_node(IkNode, args)


if __name__ == "__main__":
    main()
