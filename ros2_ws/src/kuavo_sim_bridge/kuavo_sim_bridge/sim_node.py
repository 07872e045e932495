"""``sim_node``: the MuJoCo KUAVO behind the topics a hardware driver would offer.

Modes (parameter ``mode``):

* ``lockstep``: publish the sensors of tick k, wait (wall-clock ``command_timeout``)
  for the /joint_commands stamped with tick k's time, then step. A command that
  does not arrive in time is replaced by the fallback law and counted. The same
  seed gives the same trace whatever the machine load.
* ``realtime``: step at the wall-clock control rate with the newest command; a
  command that does not answer the previous tick is counted as late and reused
  (or the fallback after ``command_timeout``).

Services: ``~/reset`` (std_srvs/Trigger, back to ``home`` at t = 0), ``~/pause``
(std_srvs/SetBool, true = pause), ``~/step`` (std_srvs/Trigger, one tick while
paused). With ``start_paused`` the node waits for ``~/pause false``: the graph
runner starts the clock once every node is connected. With ``duration`` > 0 the
node stops by itself after that much sim time and writes ``summary_path``.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.duration import Duration
from rclpy.executors import Executor
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from kuavo_description.ros_common import (
    LATCHED_QOS,
    STREAM_QOS,
    GraphNode,
    ReasonLog,
    declare_config,
    diagnostic,
    run_node,
    running,
)
from kuavo_description.typed_config import flatten
from kuavo_sim_bridge import codec
from kuavo_sim_bridge.config import SimConfig
from kuavo_sim_bridge.simulation import CommandRejected, DisturbanceRejected, KuavoSim, SteppingClock

MODES = ("lockstep", "realtime")
SOLES = ("l_sole", "r_sole")


class SimNode(GraphNode):
    def __init__(self) -> None:
        super().__init__("sim_node")
        ro = ParameterDescriptor(read_only=True)
        self.mode = self.declare_parameter("mode", "lockstep", ro).value
        self.command_timeout = float(self.declare_parameter("command_timeout", 0.5, ro).value)
        self.disturbance_duration = float(self.declare_parameter("disturbance_duration", 0.1, ro).value)
        self.start_paused = bool(self.declare_parameter("start_paused", False, ro).value)
        self.duration = float(self.declare_parameter("duration", 0.0, ro).value)
        self.summary_path = str(self.declare_parameter("summary_path", "", ro).value)
        self.diagnostics_rate = float(self.declare_parameter("diagnostics_rate", 10.0, ro).value)
        if self.mode not in MODES:
            raise ValueError(f"parameter mode must be one of {MODES}, got {self.mode!r}")
        if not self.command_timeout > 0:
            raise ValueError(f"command_timeout must be positive, got {self.command_timeout}")
        self.sim = KuavoSim(declare_config(self, SimConfig))
        self.ticks_per_diagnostic = max(1, round(self.sim.config.control_rate_hz / self.diagnostics_rate))
        self.names = self.sim.kuavo.joint_names
        self.reasons = ReasonLog(self)

        self.pub_clock = self.create_publisher(Clock, "/clock", STREAM_QOS)
        self.pub_joints = self.create_publisher(JointState, "/joint_states", STREAM_QOS)
        self.pub_imu = self.create_publisher(Imu, "/imu", STREAM_QOS)
        self.pub_gt = self.create_publisher(Odometry, "/ground_truth/odom", STREAM_QOS)
        self.pub_feet = {s: self.create_publisher(WrenchStamped, f"/foot_contact/{s}", STREAM_QOS) for s in SOLES}
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", STREAM_QOS)
        self.pub_description = self.create_publisher(String, "/robot_description", LATCHED_QOS)
        self.pub_description.publish(String(data=self.sim.kuavo.urdf_path.read_text()))
        self.create_subscription(JointState, "/joint_commands", self._on_command, STREAM_QOS)
        self.create_subscription(WrenchStamped, "/disturbance", self._on_disturbance, STREAM_QOS)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/pause", self._on_pause)
        self.create_service(Trigger, "~/step", self._on_step)

        self.paused = self.start_paused
        self.steps_requested = 0
        self.commands: dict[int, np.ndarray] = {}
        self.last_command: tuple[int, np.ndarray] | None = None
        self.counts = {
            k: 0 for k in ("timeouts", "late", "rejected_commands", "rejected_disturbances", "disturbances", "resets")
        }
        self.published: dict[str, int] = {}
        self.fall_reason = ""
        # The RTF counts stepping only: not the pauses (a graph runner pauses the clock while the
        # planner plans the next jump), not the final flush of the publishers.
        self.clock = SteppingClock()
        self.flush_time = 0.0  # [s] waiting for the subscribers' acknowledgements at the end
        self.get_logger().info(
            f"{self.mode} mode, physics {self.sim.config.physics_rate_hz:.0f} Hz, control "
            f"{self.sim.config.control_rate_hz:.0f} Hz, seed {self.sim.config.seed}"
            + (", paused until ~/pause false" if self.paused else "")
        )

    # -- callbacks --------------------------------------------------------------
    def _on_command(self, msg: JointState) -> None:
        try:
            tau = self.sim.validate_command(codec.joint_efforts(msg, self.names))
        except (codec.MessageRejected, CommandRejected) as exc:
            self.counts["rejected_commands"] += 1
            self.reasons.warn("/joint_commands", str(exc))
            return
        stamp = codec.to_ns(msg.header.stamp)
        self.commands[stamp] = tau
        self.last_command = (stamp, tau)

    def _on_disturbance(self, msg: WrenchStamped) -> None:
        try:
            d = codec.disturbance(msg, self.sim.time, self.disturbance_duration)
            self.sim.add_disturbance(d)
        except (codec.MessageRejected, DisturbanceRejected) as exc:
            self.counts["rejected_disturbances"] += 1
            self.reasons.warn("/disturbance", str(exc))
            return
        self.counts["disturbances"] += 1
        self.get_logger().info(
            f"disturbance at t={d.start_time:.3f} s for {d.duration:.3f} s: "
            f"force {d.force_W} N, torque {d.torque_W} N·m"
        )

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self.sim.reset()
        self.commands.clear()
        self.last_command = None
        self.fall_reason = ""
        self.counts["resets"] += 1
        response.success, response.message = True, "reset to 'home' at t = 0"
        self.get_logger().info(response.message)
        return response

    def _on_pause(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        self.paused = bool(request.data)
        response.success, response.message = True, "paused" if self.paused else "running"
        self.get_logger().info(response.message)
        return response

    def _on_step(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        if not self.paused:
            response.success, response.message = False, "not paused"
        else:
            self.steps_requested += 1
            response.success, response.message = True, "stepping one tick"
        return response

    # -- loop ---------------------------------------------------------------------
    def _publish(self, publisher, msg, topic: str) -> None:
        publisher.publish(msg)
        self.published[topic] = self.published.get(topic, 0) + 1

    def publish_tick(self) -> int:
        frame = self.sim.sense()
        # /joint_states first: it is on the critical path (sim -> controller -> sim) in lockstep.
        self._publish(self.pub_joints, codec.joint_state(frame, self.names), "/joint_states")
        self._publish(self.pub_clock, codec.clock(frame.time), "/clock")
        self._publish(self.pub_imu, codec.imu(frame), "/imu")
        self._publish(self.pub_gt, codec.ground_truth_odometry(frame), "/ground_truth/odom")
        for sole in SOLES:
            self._publish(self.pub_feet[sole], codec.foot_wrench(frame, sole), f"/foot_contact/{sole}")
        if self.sim.tick % self.ticks_per_diagnostic == 0:
            self._publish(self.pub_diag, self._diagnostics(), "/diagnostics")
        return codec.to_ns(codec.to_time(frame.time))

    def _diagnostics(self) -> DiagnosticArray:
        level = DiagnosticStatus.ERROR if self.fall_reason else DiagnosticStatus.OK
        message = f"fallen: {self.fall_reason}" if self.fall_reason else ("paused" if self.paused else "running")
        return diagnostic(
            self,
            level,
            message,
            {
                "mode": self.mode,
                "tick": self.sim.tick,
                "sim_time": self.sim.time,
                "rtf": self.rtf(),
                "saturated_commands": self.sim.saturated_commands,
                **self.counts,
            },
        )

    def rtf(self) -> float:
        return self.clock.rtf(time.perf_counter(), self.sim.time)

    def choose_command(self, stamp: int, executor: Executor) -> np.ndarray:
        if self.mode == "lockstep":
            deadline = time.perf_counter() + self.command_timeout
            while stamp not in self.commands and running():
                remaining = deadline - time.perf_counter()
                if remaining <= 0:
                    break
                executor.spin_once(timeout_sec=min(remaining, 0.05))
            tau = self.commands.pop(stamp, None)
            for old in [s for s in self.commands if s < stamp]:
                del self.commands[old]
            if tau is None:
                self.counts["timeouts"] += 1
                self.get_logger().warning(
                    f"no /joint_commands for t={stamp * 1e-9:.3f} s within {self.command_timeout} s: fallback "
                    f"({self.sim.config.fallback})",
                    throttle_duration_sec=1.0,
                )
                return self.sim.fallback_torques()
            return tau
        # realtime: the newest command, normally the answer to the previous tick
        tick_ns = round(1e9 / self.sim.config.control_rate_hz)
        if self.last_command is None or stamp - self.last_command[0] > self.command_timeout * 1e9:
            if self.sim.tick > 0:
                self.counts["timeouts"] += 1
            return self.sim.fallback_torques()
        if self.last_command[0] < stamp - tick_ns:
            self.counts["late"] += 1
        self.commands.clear()
        return self.last_command[1]

    def run(self, executor: Executor) -> None:
        period = 1.0 / self.sim.config.control_rate_hz
        next_wall = None
        last_paused_diagnostic = -math.inf
        while running():
            if self.paused and self.steps_requested == 0:
                self.clock.stop(time.perf_counter(), self.sim.time)
                executor.spin_once(timeout_sec=0.05)
                next_wall = None
                # paused, the ticks' diagnostics stop: publish them on the wall clock (a lockstep
                # runner waits for /joint_commands' match in them before it starts the clock)
                if time.perf_counter() - last_paused_diagnostic >= 1.0 / self.diagnostics_rate:
                    last_paused_diagnostic = time.perf_counter()
                    self._publish(self.pub_diag, self._diagnostics(), "/diagnostics")
                continue
            self.clock.start(time.perf_counter(), self.sim.time)
            stamp = self.publish_tick()
            if self.mode == "realtime":
                next_wall = (next_wall or time.perf_counter()) + period
                while (remaining := next_wall - time.perf_counter()) > 0:
                    executor.spin_once(timeout_sec=remaining)
            tau = self.choose_command(stamp, executor)
            self.sim.step(tau)
            if self.steps_requested:
                self.steps_requested -= 1
            fall = self.sim.fall_status()
            if fall.fallen and not self.fall_reason:
                self.fall_reason = fall.reason
                self.get_logger().error(f"robot fell at t={self.sim.time:.3f} s: {fall.reason}")
            if self.duration > 0 and self.sim.time >= self.duration - 1e-9:
                stopped = time.perf_counter()
                self.clock.stop(stopped, self.sim.time)
                self._flush_publishers()
                self.flush_time = time.perf_counter() - stopped
                break

    def _flush_publishers(self, timeout: float = 2.0) -> None:
        """Before exiting, wait (bounded) until every reliable subscriber acknowledged what was published."""
        publishers = [
            self.pub_clock,
            self.pub_joints,
            self.pub_imu,
            self.pub_gt,
            self.pub_diag,
            *self.pub_feet.values(),
        ]
        for pub in publishers:
            if not pub.wait_for_all_acked(Duration(seconds=timeout)):
                self.get_logger().warning(f"{pub.topic_name}: not every subscriber acknowledged within {timeout} s")

    def summary(self) -> dict:
        return {
            "mode": self.mode,
            "ticks": self.sim.tick,
            "sim_time": self.sim.time,
            "rtf": self.rtf(),
            "stepping_wall_s": self.clock.totals(time.perf_counter(), self.sim.time)[0],
            "flush_s": self.flush_time,
            "published": self.published,
            "fallen": bool(self.fall_reason),
            "fall_reason": self.fall_reason,
            "saturated_commands": self.sim.saturated_commands,
            **self.counts,
            "config": flatten(self.sim.config),
        }


def write_summary(node: SimNode) -> None:
    summary = node.summary()
    node.get_logger().info("summary " + json.dumps(summary))
    if node.summary_path:
        Path(node.summary_path).write_text(json.dumps(summary, indent=2) + "\n")


def main(args: list[str] | None = None) -> None:
    run_node(SimNode, args, on_exit=write_summary, run=SimNode.run)  # its own loop: the sim steps the clock


if __name__ == "__main__":
    main()
