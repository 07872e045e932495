"""``mpc_node``: /odom + /joint_states + /planner/reference → /mpc/plan at 100 Hz (first version).

Supervised (``supervised: true``, the jumping graph): the node also waits for the
/supervisor/phase of each MPC tick and solves only while a jump is current, on that jump's
plan (its ``jump_id`` on /planner/reference) re-aligned by the supervisor's shift, and from
the measured touchdown on toward standing where it landed
(:class:`cdm_mpc.jump_stage.JumpMpc`, the in-process loop's own stage). Unsupervised, it
tracks the newest /planner/reference at plan time t − t_start, or stands.

Lockstep-aware: the node acts on every state whose stamp is a multiple of ``period``
(10 ms), pairing /odom with the /joint_states of the same stamp, and stamps the plan
with that state's time (``state_stamp`` in the plan's metadata). Each solve is one
real-time SQP iteration (:class:`cdm_mpc.fast_solver.FastMpc`) from the previous solution
shifted by one knot; a new reference or no previous solution gets ``cold_iterations``.
Without a plan the reference is "stand where you are".

A failed solve, or one whose result is not finite, re-publishes the previous plan shifted
by one knot and counts it in /diagnostics; without a previous plan nothing is published.
With ``deadline`` > 0 (realtime use), a solve that took longer than that [s, wall] is
*late*: the previous plan shifted is published instead (``reused=1`` in the plan's
metadata, ``late`` and ``reused`` counted in /diagnostics), and the late solution stays the
warm start of the next tick. Lockstep runs leave ``deadline`` at 0: the sim waits.
/mpc/plan uses the encoding of :mod:`cdm_planner.reference_codec` with the channels
t, stance, r, rd, h, L, rho, f.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from cdm_mpc.fast_solver import FastMpc
from cdm_mpc.inertia_model import InertiaModelConfig
from cdm_mpc.jump_stage import JumpMpc, plan_channels
from cdm_mpc.problem import MpcConfig, MpcInputError, MpcReference, MpcSolution
from cdm_mpc.reference import PlanReference
from cdm_mpc.state_adapter import StateAdapter
from cdm_planner import phase_codec, reference_codec
from cdm_planner.kinodynamic import Trajectory
from kuavo_description.model import load_kuavo
from kuavo_description.ros_common import (
    LATCHED_QOS,
    STREAM_QOS,
    GraphNode,
    ReasonLog,
    declare_config,
    diagnostic,
    run_node,
)
from kuavo_description.state_codec import PendingTicks, configuration, seconds, stamp_ns

MAX_PENDING = 200
MAX_JUMPS = 10


def _stamp(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


class MpcNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("mpc_node")
        ro = ParameterDescriptor(read_only=True)
        model = str(self.declare_parameter("inertia_model", "cdm", ro).value)
        self.period = float(self.declare_parameter("period", 0.01, ro).value)
        self.iterations = int(self.declare_parameter("max_iterations", 1, ro).value)
        self.cold_iterations = int(self.declare_parameter("cold_iterations", 10, ro).value)
        self.deadline = float(self.declare_parameter("deadline", 0.0, ro).value)
        self.supervised = bool(self.declare_parameter("supervised", False, ro).value)
        if not (math.isfinite(self.deadline) and self.deadline >= 0.0):
            raise ValueError(f"deadline must be >= 0 s (0: none), got {self.deadline}")
        # Eq. (17)'s limits and weights as mpc.* parameters; the inertia model is inertia_model.
        self.config = replace(
            declare_config(self, MpcConfig, "mpc.", exclude=("inertia",)), inertia=InertiaModelConfig(model=model)
        )
        if abs(self.period - self.config.dt) > 1e-12:
            raise ValueError(f"period must equal the MPC knot spacing {self.config.dt} s, got {self.period}")
        self.kuavo = load_kuavo()
        self.mpc = FastMpc(self.config, self.kuavo)
        self.adapter = StateAdapter(self.kuavo)
        self.names = self.kuavo.joint_names
        self.reasons = ReasonLog(self)
        self.joints: dict[int, JointState] = {}
        self.plan: PlanReference | None = None
        self.plan_id = None
        self.previous: MpcSolution | None = None
        self.previous_plan_id = None
        self.standing: MpcReference | None = None
        self.counts = {"solves": 0, "failed": 0, "late": 0, "reused": 0, "rejected": 0}
        self.last_solve_ms = float("nan")
        self.jumps: dict[int, Trajectory] = {}  # supervised: the plans by jump_id
        self.stage = JumpMpc(self.mpc, self.iterations, self.cold_iterations)
        self.ticks = PendingTicks(("odom", "joints", "phase"))
        self.phase = "stance"
        self.pub = self.create_publisher(Float64MultiArray, "/mpc/plan", STREAM_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        if self.supervised:
            self.create_subscription(JointState, "/joint_states", lambda m: self._on_tick("joints", m), STREAM_QOS)
            self.create_subscription(Odometry, "/odom", lambda m: self._on_tick("odom", m), STREAM_QOS)
            self.create_subscription(Float64MultiArray, "/supervisor/phase", self._on_phase, STREAM_QOS)
        else:
            self.create_subscription(JointState, "/joint_states", self._on_joints, STREAM_QOS)
            self.create_subscription(Odometry, "/odom", self._on_odom, STREAM_QOS)
        self.create_subscription(Float64MultiArray, "/planner/reference", self._on_reference, LATCHED_QOS)
        self.create_timer(0.1, self._diagnostics)
        self.get_logger().info(f"{model.upper()} MPC ready: N={self.config.knots}, dt={self.config.dt} s")

    def _on_reference(self, msg: Float64MultiArray) -> None:
        try:
            trajectory, header = reference_codec.msg_to_trajectory(msg)
            if self.supervised:  # the supervisor says when it runs; keep it by id
                if header.jump_id not in self.jumps:
                    self.get_logger().info(f"received jump {header.jump_id} ({trajectory.spec.name})")
                self.jumps[header.jump_id] = trajectory
                while len(self.jumps) > MAX_JUMPS:
                    del self.jumps[min(self.jumps)]
                return
            self.plan = PlanReference(trajectory, header.t_start, self.config, self.mpc.dynamics.inertia)
            self.plan_id = header.jump_id
        except (reference_codec.ReferenceRejected, MpcInputError) as exc:
            self.counts["rejected"] += 1
            self.reasons.warn("/planner/reference", str(exc))

    # -- supervised ---------------------------------------------------------------------
    def _is_mpc_tick(self, stamp: int) -> bool:
        period = round(self.period * 1e9)
        return stamp % period == 0

    def _on_tick(self, key: str, msg) -> None:
        if self._is_mpc_tick(stamp_ns(msg)) and self.ticks.add(key, msg, 0.0):
            self.ticks.drain(lambda stamp, late: (None, True), self._supervised_tick)

    def _on_phase(self, msg: Float64MultiArray) -> None:
        try:
            stamp, state = phase_codec.msg_to_phase(msg)
        except reference_codec.ReferenceRejected as exc:
            self.counts["rejected"] += 1
            self.reasons.warn("/supervisor/phase", str(exc))
            return
        if self._is_mpc_tick(stamp) and self.ticks.add("phase", state, 0.0, stamp):
            self.ticks.drain(lambda stamp, late: (None, True), self._supervised_tick)

    def _supervised_tick(self, stamp: int, msgs: dict, _unused) -> None:
        t, phase = seconds(stamp), msgs["phase"]
        self.phase = phase.phase
        if not phase.active:
            return
        plan = self.jumps.get(phase.jump_id)
        try:
            if plan is None:
                raise MpcInputError(f"the supervisor runs jump {phase.jump_id}, which /planner/reference never sent")
            q, v = configuration(self.kuavo, msgs["odom"], msgs["joints"])
            state = self.adapter.state(q, v)
            window = self.stage.window(t, state, phase, plan)
        except (MpcInputError, ValueError) as exc:
            self.counts["rejected"] += 1
            self.reasons.warn("state", str(exc))
            return
        self.plan_id = phase.jump_id
        try:
            solution = self.stage.solve_window(t, state, window)
            self.counts["solves"] += 1
            self.last_solve_ms = solution.stats["wall_time_s"] * 1e3
        except Exception as exc:  # any solver failure (incl. crocoddyl's own exception type): reuse, count, log
            self.counts["failed"] += 1
            self.reasons.warn("solve", str(exc))
            if self.stage.previous is not None:
                self.previous = self.stage.previous
                self._publish_reused(t, window)
                self.stage.previous = self.previous
            return
        late = self.deadline > 0.0 and solution.stats["wall_time_s"] > self.deadline
        if late and self.previous is not None and self.previous_plan_id == self.plan_id:
            self.counts["late"] += 1
            self.reasons.warn("solve", f"late: {self.last_solve_ms:.1f} ms > deadline {self.deadline * 1e3:.1f} ms")
            self._publish_reused(t, window)
            return
        self.previous, self.previous_plan_id = solution, self.plan_id
        self.pub.publish(self._encode(t, solution, window, reused=False))

    # -- unsupervised ---------------------------------------------------------------------
    def _on_joints(self, msg: JointState) -> None:
        self.joints[round(_stamp(msg) * 1e6)] = msg
        if len(self.joints) > MAX_PENDING:
            del self.joints[min(self.joints)]

    def _on_odom(self, msg: Odometry) -> None:
        t = _stamp(msg)
        if abs(t / self.period - round(t / self.period)) > 1e-6:
            return  # not an MPC tick
        joints = self.joints.pop(round(t * 1e6), None)
        if joints is None:
            self.counts["rejected"] += 1
            self.reasons.warn("/odom", f"no /joint_states with the stamp t={t:.3f} s")
            return
        try:
            q, v = configuration(self.kuavo, msg, joints)
            state = self.adapter.state(q, v)
            reference = self._reference(t, state)
        except (MpcInputError, ValueError) as exc:
            self.counts["rejected"] += 1
            self.reasons.warn("state", str(exc))
            return
        self._solve_and_publish(t, state, reference)

    def _reference(self, t: float, state) -> MpcReference:
        if self.plan is not None:
            return self.plan.window(t)
        if self.standing is None:
            n = self.config.knots + 1
            yaw = float(state.L[2])
            self.standing = MpcReference(
                r=np.tile(state.r, (n, 1)),
                rd=np.zeros((n, 3)),
                h=np.zeros((n, 3)),
                rho=np.tile(state.rho, (n, 1, 1)),
                contact=np.ones((n, 4), dtype=bool),
                L_final=np.array([0.0, 0.0, yaw]),
            )
        return self.standing

    def _solve_and_publish(self, t: float, state, reference: MpcReference) -> None:
        warm = self.previous is not None and self.previous_plan_id == self.plan_id
        initial = self.previous.shifted() if warm else None
        try:
            solution = self.mpc.solve(
                state, reference, initial=initial, max_iterations=self.iterations if warm else self.cold_iterations
            )
            if not (np.isfinite(solution.x).all() and np.isfinite(solution.u).all()):
                raise MpcInputError("non-finite solution")
            self.counts["solves"] += 1
            self.last_solve_ms = solution.stats["wall_time_s"] * 1e3
        except Exception as exc:  # any solver failure (incl. crocoddyl's own exception type): reuse, count, log
            self.counts["failed"] += 1
            self.reasons.warn("solve", str(exc))
            if self.previous is None:
                return
            self._publish_reused(t, reference)
            return
        if warm and self.deadline > 0.0 and solution.stats["wall_time_s"] > self.deadline:
            # Late: the consumers get the previous plan shifted (its timing is known); the new
            # solution, from the newer state, is still the next tick's warm start.
            self.counts["late"] += 1
            self.reasons.warn("solve", f"late: {self.last_solve_ms:.1f} ms > deadline {self.deadline * 1e3:.1f} ms")
            self._publish_reused(t, reference)
            self.previous = solution
            return
        self.previous, self.previous_plan_id = solution, self.plan_id
        self.pub.publish(self._encode(t, solution, reference, reused=False))

    def _publish_reused(self, t: float, reference: MpcReference) -> None:
        self.previous = self.previous.shifted()
        self.counts["reused"] += 1
        self.pub.publish(self._encode(t, self.previous, reference, reused=True))

    def _encode(self, t: float, solution: MpcSolution, reference: MpcReference, reused: bool) -> Float64MultiArray:
        channels, meta = plan_channels(
            self.mpc,
            solution,
            reference.contact,
            t,
            quat_WB=reference.quat_WB,
            jump_id=self.plan_id if self.plan_id is not None else 0,
            inertia_model=self.config.inertia.model,
            iterations=solution.stats.get("iterations", 0),
            reused=int(reused),
        )
        return reference_codec.encode_channels(channels, meta)

    def _diagnostics(self) -> None:
        values = {
            **self.counts,
            "last_solve_ms": self.last_solve_ms,
            "inertia_model": self.config.inertia.model,
            "reference": ("supervised: " + self.phase) if self.supervised else ("plan" if self.plan else "standing"),
        }
        level = DiagnosticStatus.WARN if self.counts["failed"] else DiagnosticStatus.OK
        message = "running" if math.isfinite(self.last_solve_ms) else "waiting for state"
        self.diag_pub.publish(diagnostic(self, level, message, values))


def main(args: list[str] | None = None) -> None:
    run_node(MpcNode, args)


if __name__ == "__main__":
    main()
