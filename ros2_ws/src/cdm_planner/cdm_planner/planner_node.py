"""``planner_node``: /cmd_jump → a re-solved jump on /planner/reference (+ /planner/path for viewing).

Inputs: ``/cmd_jump`` geometry_msgs/Twist (linear.x: forward takeoff velocity [m/s],
0 = in place; linear.y must be 0; linear.z: an in-place jump's CoM apex rise above
standing [m], within the library's in-place range, 0.10–0.20 m, or 0 for the default
``in_place``, and 0 for a forward jump; other fields ignored) and ``/odom``
nav_msgs/Odometry (where the robot stands, and the sim time).

Each valid command is solved in a worker thread (:class:`cdm_planner.online.OnlinePlanner`:
nearest library entry → warm-started IPOPT), so diagnostics keep flowing during a
solve. A converged plan is placed at the robot's pose and published once through
:mod:`cdm_planner.reference_codec` with ``t_start`` = sim time of the latest /odom +
``start_delay``. A failed or non-converged solve publishes nothing and says why
(log + /diagnostics).

Commands while busy (documented policy):

* while solving or warming up, the newest command waits and replaces an older waiting one;
* while a jump executes (sim time < t_start + horizon of the last plan), one command is
  queued: it is solved at once and published with ``t_start`` = the end of the current
  jump, starting from that plan's final pose; further commands are refused until the
  queued jump has started.
* with ``chain_jumps`` (continuous jumping), a forward command solved before the executing
  plan's (planned) touchdown is a chained jump instead (:meth:`OnlinePlanner.plan_chained`):
  it starts from that plan's touchdown state, placed where that plan was, with ``t_start``
  = that touchdown; the supervisor starts it at the measured touchdown and drops it if it
  arrives after. An in-place command, one solved after the touchdown, or a chained solve
  that fails is queued from standing as above (logged; ``chain_fallbacks`` and the last
  ``chain_fallback`` reason in /diagnostics).
* with ``keep_jumping`` (implies ``chain_jumps``), a command stays in force: once the last
  plan published has started (the supervisor runs it: /supervisor/transition, read only in
  this mode), the next jump at the command in force is planned after it, chained to its
  touchdown if forward, queued from standing after it if in place (or as a fallback). A
  command while jumping replaces the one in force from the next jump planned, so it takes
  effect one or two jumps later; a command while standing starts jumping. ``~/stop``
  (std_srvs/Trigger) ends it: nothing is planned after the plans already published (and the
  one being planned, if any), and the robot lands and stands. A plan that cannot be made at
  all ends it too (logged). /diagnostics carries ``in_force``.
* ``chained_plans``: ``solve`` re-solves each chained jump from the touchdown it follows
  (:meth:`OnlinePlanner.plan_chained`, 2–5 s here: in real time only a command early in a
  jump is solved before its touchdown); ``library`` takes the library's chained entry of
  the nearest velocity as it is (:meth:`OnlinePlanner.library_chained`, no solve: real-time
  continuous jumping, at the library's velocities). Either way the entry is the nearest in
  velocity, then in start speed to the touchdown it follows, then the finer knots: with
  ``library_dir`` pointing at a library holding ``jumps.CHAINED_25MS``, the 2.0 m/s jumps
  are those on 25 ms knots.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rcl_interfaces.msg import ParameterDescriptor
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger

from cdm_planner import phase_codec, reference_codec
from cdm_planner.joint_torques import inverse_dynamics_torques
from cdm_planner.kinodynamic import KinodynamicPlanner, PlanningFailed, Trajectory
from cdm_planner.library import LibraryError, TrajectoryLibrary
from cdm_planner.online import CommandRejected, OnlinePlanner, place_in_world
from kuavo_description.ros_common import LATCHED_QOS, STREAM_QOS, GraphNode, ReasonLog, diagnostic, run_node

CHAINED_PLANS = ("solve", "library")


def _yaw(x: float, y: float, z: float, w: float) -> float:
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


@dataclass(frozen=True)
class _Published:
    """The last plan published: its jump-frame solution and placement, for what follows it."""

    jump_id: int
    t_start: float  # [s] sim time
    trajectory: Trajectory  # in its jump frame
    p_W_start: np.ndarray  # place_in_world's ground point and heading
    yaw: float

    @property
    def end(self) -> float:
        return self.t_start + float(self.trajectory.t[-1])

    @property
    def touchdown(self) -> float:
        """Planned touchdown [s] (inf: no flight)."""
        if self.trajectory.stance.all():
            return math.inf
        return self.t_start + float(self.trajectory.t[self.trajectory.spec.touchdown_knot])

    def end_pose(self) -> tuple[np.ndarray, float]:
        placed_end = place_in_world(self.trajectory, self.p_W_start, self.yaw).q[-1]
        return placed_end[0:3], _yaw(*placed_end[3:7])


class PlannerNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("planner_node")
        ro = ParameterDescriptor(read_only=True)
        self.start_delay = float(self.declare_parameter("start_delay", 0.2, ro).value)
        max_velocity = float(self.declare_parameter("max_velocity", 2.0, ro).value)
        library_dir = str(self.declare_parameter("library_dir", "", ro).value)
        warm_up = bool(self.declare_parameter("warm_up", True, ro).value)
        period = 1.0 / float(self.declare_parameter("diagnostics_rate_hz", 10.0, ro).value)
        self.keep_jumping = bool(self.declare_parameter("keep_jumping", False, ro).value)
        self.chain_jumps = bool(self.declare_parameter("chain_jumps", False, ro).value) or self.keep_jumping
        self.chained_plans = str(self.declare_parameter("chained_plans", "solve", ro).value)
        if not 0.0 <= self.start_delay <= 5.0:
            raise ValueError(f"start_delay must be in [0, 5] s, got {self.start_delay}")
        if self.chained_plans not in CHAINED_PLANS:
            raise ValueError(f"chained_plans must be one of {CHAINED_PLANS}, got {self.chained_plans!r}")

        library = TrajectoryLibrary.load(Path(library_dir) if library_dir else None)
        self.online = OnlinePlanner(library, KinodynamicPlanner(), max_velocity=max_velocity)
        self.reasons = ReasonLog(self)
        self.lock = threading.Lock()
        self.wake = threading.Condition(self.lock)
        self.pending: tuple[float, float, float] | None = None  # (v_x, v_y, apex rise) waiting for the worker
        self.odom: tuple[float, np.ndarray, float] | None = None  # (stamp [s], p_W_base, yaw)
        self.state = "warming up" if warm_up else "idle"
        self.current: _Published | None = None
        self.queued_start: float | None = None
        self.jump_id = 0
        self.in_force: tuple[float, float, float] | None = None  # keep_jumping: the command repeated
        self.followed = 0  # keep_jumping: the last jump whose next jump has been planned
        self.started = 0  # keep_jumping: the last jump the supervisor has started (/supervisor/transition)
        self.counts = {"commands": 0, "rejected": 0, "superseded": 0, "failed": 0, "published": 0, "chain_fallbacks": 0}
        self.last: dict[str, object] = {}
        self.stopping = False

        self.reference_pub = self.create_publisher(Float64MultiArray, "/planner/reference", LATCHED_QOS)
        self.path_pub = self.create_publisher(PathMsg, "/planner/path", LATCHED_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(Twist, "/cmd_jump", self._on_command, 10)
        self.create_subscription(Odometry, "/odom", self._on_odom, STREAM_QOS)
        self.create_service(Trigger, "~/stop", self._on_stop)
        if self.keep_jumping:
            self.create_subscription(Float64MultiArray, "/supervisor/transition", self._on_transition, LATCHED_QOS)
        self.create_timer(period, self._publish_diagnostics)
        self.worker = threading.Thread(target=self._work, args=(warm_up,), name="planner", daemon=True)
        self.worker.start()
        self.get_logger().info(
            f"library {library.directory}: {', '.join(library.names)}"
            + ("; commands during a jump chain to its touchdown" if self.chain_jumps else "")
            + ("; a command stays in force until ~/stop" if self.keep_jumping else "")
            + (f"; chained jumps: {self.chained_plans}" if self.chain_jumps else "")
        )

    # -- inputs ------------------------------------------------------------------------
    def _on_odom(self, msg: Odometry) -> None:
        p, o = msg.pose.pose.position, msg.pose.pose.orientation
        values = [p.x, p.y, p.z, o.x, o.y, o.z, o.w]
        if not all(math.isfinite(v) for v in values):
            self.reasons.warn("/odom", "non-finite pose")
            return
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        with self.lock:
            self.odom = (stamp, np.array([p.x, p.y, p.z]), _yaw(o.x, o.y, o.z, o.w))

    def _on_transition(self, msg: Float64MultiArray) -> None:
        try:
            _, phase = phase_codec.msg_to_phase(msg)
        except reference_codec.ReferenceRejected as exc:
            self.reasons.warn("/supervisor/transition", str(exc))
            return
        with self.lock:
            if phase.jump_id > self.started:
                self.started = phase.jump_id
                current = self.current
                if current is not None and current.jump_id == phase.jump_id and math.isfinite(phase.t_start):
                    # the supervisor's start (a chained jump's: the measured touchdown before it),
                    # so that the planned touchdown the next jump chains to does not drift
                    self.current = dataclasses.replace(current, t_start=phase.t_start)
                if self._repeat_due():
                    self.wake.notify()

    def _on_command(self, msg: Twist) -> None:
        command = (msg.linear.x, msg.linear.y, msg.linear.z)
        said = _describe(*command)
        with self.lock:
            self.counts["commands"] += 1
            try:
                self.online.spec_for(*command)  # validation only
                if self.odom is None:
                    raise CommandRejected("no /odom received yet: the planner does not know where the robot is")
                now = self.odom[0]
                if self.keep_jumping and self._jumping(now):
                    self.in_force = command
                    self.get_logger().info(f"{said} in force from the next jump planned")
                    return
                if self.queued_start is not None and now < self.queued_start:
                    raise CommandRejected(
                        f"a jump is already queued to start at t={self.queued_start:.2f} s; "
                        "command again after it starts"
                    )
            except CommandRejected as exc:
                self.counts["rejected"] += 1
                self.last["rejection"] = str(exc)
                self.reasons.warn("/cmd_jump", str(exc))
                return
            if self.pending is not None:
                self.counts["superseded"] += 1
            self.pending = command
            if self.keep_jumping:
                self.in_force = command
            self.wake.notify()
        self.get_logger().info(f"jump command {said} accepted")

    # -- the worker --------------------------------------------------------------------
    def _work(self, warm_up: bool) -> None:
        if warm_up:
            started = time.perf_counter()
            try:
                self.online.warm_up(chained=self.chain_jumps and self.chained_plans == "solve")
            except (PlanningFailed, CommandRejected) as exc:  # the library does not re-solve: say so, keep serving
                self.get_logger().error(f"warm-up failed: {exc}")
            with self.lock:
                self.state = "idle"
                self.last["warm_up_s"] = time.perf_counter() - started
            self.get_logger().info(f"solvers ready after {time.perf_counter() - started:.1f} s")
        while True:
            with self.lock:
                while self.pending is None and not self._repeat_due() and not self.stopping:
                    self.wake.wait(timeout=0.5)
                if self.stopping:
                    return
                if self.pending is not None:
                    command, self.pending = self.pending, None
                else:  # keep_jumping: the jump after the one that has started
                    command, self.followed = self.in_force, self.current.jump_id
                self.state = "solving"
            self._solve_and_publish(*command)

    def _jumping(self, now: float) -> bool:
        """A plan is being made, or one published has not ended (lock held)."""
        return self.state == "solving" or (self.current is not None and now < self.current.end)

    def _repeat_due(self) -> bool:
        """keep_jumping: the supervisor has started the last plan published, and nothing has been
        planned after it yet (lock held)."""
        return (
            self.keep_jumping
            and self.in_force is not None
            and self.current is not None
            and self.current.jump_id != self.followed
            and self.started >= self.current.jump_id
        )

    def _on_stop(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self.lock:
            self.in_force, self.pending = None, None
            last = self.current.jump_id if self.current is not None else None
            solving = self.state == "solving"
        response.success = True
        response.message = "nothing planned after " + (f"jump {last}" if last else "now")
        if solving:
            response.message += " and the one being planned now"
        self.get_logger().info(f"stop: {response.message}")
        return response

    def _solve_and_publish(self, vx: float, vy: float, apex_rise: float) -> None:
        started = time.perf_counter()
        with self.lock:
            before = self.current if self._chains(vx) else None
        trajectory = None if before is None else self._solve_chained(vx, vy, before)
        if trajectory is None:
            before = None
            try:
                trajectory = self.online.plan(vx, vy, apex_rise)
            except (PlanningFailed, CommandRejected) as exc:
                with self.lock:
                    self.counts["failed"] += 1
                    self.last["failure"] = str(exc)
                    self.state = "idle"
                    ends = self.in_force is not None
                    self.in_force = None
                self.get_logger().error(
                    f"no plan for {_describe(vx, vy, apex_rise)}, nothing published: {exc}"
                    + ("; jumping stops" if ends else "")
                )
                return
        self._publish(trajectory, before, time.perf_counter() - started)

    def _chains(self, vx: float) -> bool:
        """Whether a command solved now follows the executing jump's landing (lock held).
        keep_jumping queues in-place jumps from standing by design, not as a chain fallback."""
        return (
            self.chain_jumps
            and not (self.keep_jumping and vx == 0.0)
            and self.current is not None
            and self.odom is not None
            and self.odom[0] < self.current.touchdown
        )

    def _solve_chained(self, vx: float, vy: float, before: _Published) -> Trajectory | None:
        """The jump chained to ``before``'s touchdown, or None (logged) to queue it from standing."""
        chained = self.online.library_chained if self.chained_plans == "library" else self.online.plan_chained
        try:
            trajectory = chained(vx, before.trajectory, vy)
        except (PlanningFailed, CommandRejected) as exc:
            reason = f"no chained jump after jump {before.jump_id}: {exc}"
        else:
            with self.lock:
                if self.odom[0] < before.touchdown:
                    return trajectory
            # the solve outlasted the flight: the supervisor would drop it
            reason = f"the chained solve ended after jump {before.jump_id}'s touchdown (t={before.touchdown:.2f} s)"
        with self.lock:
            self.counts["chain_fallbacks"] += 1
            self.last["chain_fallback"] = reason
        self.get_logger().warn(f"{reason}; queued from standing instead")
        return None

    def _publish(self, trajectory: Trajectory, before: _Published | None, wall: float) -> None:
        """Place and publish a solved jump: chained after ``before``, or from standing (queued
        behind the executing jump, or ``start_delay`` from now)."""
        torques = inverse_dynamics_torques(
            self.online.planner.kuavo, trajectory.q, trajectory.v, trajectory.f, trajectory.spec.dt
        )
        with self.lock:
            now, p_W_base, yaw = self.odom
            t_start = now + self.start_delay
            if before is not None:  # starts at the touchdown of the jump before, in its frame
                t_start, p_W_base, yaw = before.touchdown, before.p_W_start, before.yaw
                self.queued_start = t_start
            elif self.current is not None and now < self.current.end:  # queue behind the executing jump
                t_start = self.current.end
                p_W_base, yaw = self.current.end_pose()
                self.queued_start = t_start
            placed = place_in_world(trajectory, p_W_base, yaw)
            self.jump_id += 1
            msg = reference_codec.trajectory_to_msg(placed, t_start, self.jump_id)
            path = reference_codec.trajectory_to_path(placed, t_start)
            self.current = _Published(self.jump_id, t_start, trajectory, np.asarray(p_W_base, dtype=float), yaw)
            self.counts["published"] += 1
            self.last.pop("failure", None)
            self.last.update(
                solve_wall_s=wall,
                iterations=trajectory.stats["iterations"],
                library_entry=trajectory.stats.get("library_entry", ""),
                fallback=trajectory.stats.get("fallback", "none"),
                peak_torque_ratio=float(torques.peak_ratio.max()),
                jump=placed.spec.name,
            )
            self.state = "idle"
        self.reference_pub.publish(msg)
        self.path_pub.publish(path)
        after = f", chained to jump {before.jump_id}'s touchdown" if before is not None else ""
        self.get_logger().info(
            f"jump {self.jump_id} ({placed.spec.name}) from {trajectory.stats.get('library_entry')}: "
            f"{trajectory.stats['iterations']} iterations, {wall:.2f} s; starts at t={t_start:.2f} s{after}"
        )

    # -- diagnostics -------------------------------------------------------------------
    def _publish_diagnostics(self) -> None:
        with self.lock:
            state = self.state
            if state == "idle" and self.current is not None and self.odom is not None:
                now, current = self.odom[0], self.current
                if current.t_start <= now < current.end:
                    state = f"executing jump {current.jump_id}"
                elif now < current.t_start:
                    state = f"jump {current.jump_id} starts at t={current.t_start:.2f} s"
                if self.queued_start is not None and now >= self.queued_start:
                    self.queued_start = None
            values = {"state": state, **self.counts, **self.last}
            if self.keep_jumping:
                values["in_force"] = "none" if self.in_force is None else _describe(*self.in_force)
        level = DiagnosticStatus.WARN if "failure" in self.last and state == "idle" else DiagnosticStatus.OK
        self.diag_pub.publish(diagnostic(self, level, state, values))

    def destroy_node(self) -> None:
        with self.lock:
            self.stopping = True
            self.wake.notify()
        super().destroy_node()


def _describe(vx: float, vy: float, apex_rise: float) -> str:
    """A /cmd_jump command for logs and /diagnostics."""
    said = f"v_x={vx} m/s" + (f", v_y={vy} m/s" if vy != 0.0 else "")
    return said + (f", apex rise {apex_rise} m" if apex_rise != 0.0 else "")


def main(args: list[str] | None = None) -> None:
    try:
        run_node(PlannerNode, args)
    except LibraryError as exc:
        raise SystemExit(f"planner_node: {exc}") from exc


if __name__ == "__main__":
    main()
