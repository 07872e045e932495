"""The middleware's cost per message, as the node graph pays it (``./kuavo bench dds``).

ROS layer (rclpy). With the graph's QoS (:data:`~kuavo_description.ros_common.STREAM_QOS`)
and executor (:func:`~kuavo_description.ros_common.make_executor`), on the installed RMW:

* the time one ``publish()`` takes, for the graph's three kinds of per-tick message
  (``/joint_states``-sized JointState, ``/odom``'s Odometry, an ``/mpc/plan``-sized
  Float64MultiArray), each read by ``FAN_OUT`` subscriber processes;
* one lockstep hop: a JointState to an echo process and back, half the round trip,
  which includes both processes' rclpy dispatch (the echo on the graph's executor, the
  measuring end on the single-threaded one).

A lockstep tick of the jumping graph passes through four or five such hops in sequence
(sim → estimator → IK → WBC → sim, the supervisor and the MPC beside them) and makes about
ten publishes, so on an idle machine these numbers are a floor under a tick's wall time.

Run as a module, it is the helper process: ``python -m kuavo_bringup.ros_bench sink|echo``.
"""

from __future__ import annotations

import subprocess
import sys
import time
from array import array

import numpy as np
import rclpy
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from kuavo_description.ros_common import STREAM_QOS, GraphNode, make_executor, run_node, running

FAN_OUT = 3
"""Subscriber processes per published topic (``/joint_states`` has four in the graph)."""
PREFIX = "/kuavo_bench"
PLAN_SIZE = 4040  # doubles in one /mpc/plan (101 knots)


def messages() -> dict[str, object]:
    """One message of each kind, filled to the graph's sizes."""
    joints = JointState(name=[f"joint_{i}" for i in range(10)])
    joints.position = joints.velocity = joints.effort = [0.1 * i for i in range(10)]
    plan = Float64MultiArray(data=array("d", np.linspace(0.0, 1.0, PLAN_SIZE)))
    return {"joint_state": joints, "odometry": Odometry(), "plan": plan}


class _Sink(GraphNode):
    """Subscribes to every kind of message (and drops them)."""

    def __init__(self) -> None:
        super().__init__("kuavo_bench_sink")
        for kind, msg in messages().items():
            self.create_subscription(type(msg), f"{PREFIX}/{kind}", lambda _: None, STREAM_QOS)


class _Echo(GraphNode):
    """Sends each ping back as a pong."""

    def __init__(self) -> None:
        super().__init__("kuavo_bench_echo")
        pong = self.create_publisher(JointState, f"{PREFIX}/pong", STREAM_QOS)
        self.create_subscription(JointState, f"{PREFIX}/ping", pong.publish, STREAM_QOS)


def _helper(role: str, lifetime: float) -> None:
    """A node's ``main`` (:func:`~kuavo_description.ros_common.run_node`), for at most ``lifetime`` s."""
    end = time.monotonic() + lifetime

    def run(_node: Node, executor) -> None:
        while running() and time.monotonic() < end:
            executor.spin_once(timeout_sec=0.1)

    run_node(_Sink if role == "sink" else _Echo, run=run)


def _wait_for(condition, timeout: float, what: str) -> None:
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            raise RuntimeError(f"dds benchmark: {what} not matched after {timeout:.0f} s")
        time.sleep(0.05)


def measure(n: int, lifetime: float = 300.0) -> dict[str, np.ndarray]:
    """Publish times per kind (n each, 1 ms apart) and n hop times [s]."""
    helpers = [
        subprocess.Popen([sys.executable, "-m", "kuavo_bringup.ros_bench", role, str(lifetime)])
        for role in ["sink"] * FAN_OUT + ["echo"]
    ]
    context = Context()
    rclpy.init(context=context)
    node = GraphNode("kuavo_bench_publisher", context=context)
    # Single-threaded here, in the caller's process (see GraphRunner); the helpers spin the graph's.
    executor = make_executor(context, kind="single")
    executor.add_node(node)
    try:
        samples: dict[str, np.ndarray] = {}
        for kind, msg in messages().items():
            pub = node.create_publisher(type(msg), f"{PREFIX}/{kind}", STREAM_QOS)
            _wait_for(lambda pub=pub: pub.get_subscription_count() >= FAN_OUT, 60.0, f"{kind}'s sinks")
            time.sleep(0.5)  # the reliable writers' handshakes
            times = np.empty(n + 20)
            for i in range(len(times)):
                t0 = time.perf_counter()
                pub.publish(msg)
                times[i] = time.perf_counter() - t0
                time.sleep(0.001)
            samples[f"publish_{kind}"] = times[20:]
        answered: list[float] = []
        node.create_subscription(
            JointState, f"{PREFIX}/pong", lambda _: answered.append(time.perf_counter()), STREAM_QOS
        )
        ping = node.create_publisher(JointState, f"{PREFIX}/ping", STREAM_QOS)

        def echo_up() -> bool:
            return ping.get_subscription_count() >= 1 and node.count_publishers(f"{PREFIX}/pong") >= 1

        _wait_for(echo_up, 60.0, "the echo")
        time.sleep(0.5)
        hops = []
        msg = messages()["joint_state"]
        for i in range(-20, n):  # 20 unmeasured round trips first: the pong's match may lag the ping's
            before, t0 = len(answered), time.perf_counter()
            ping.publish(msg)
            while len(answered) == before and time.perf_counter() < t0 + 1.0:
                executor.spin_once(timeout_sec=0.01)
            if len(answered) == before and i >= 0:
                raise RuntimeError("dds benchmark: the echo did not answer within 1 s")
            if i >= 0:
                hops.append((answered[-1] - t0) / 2)
        samples["hop"] = np.array(hops)
        return samples
    finally:
        for proc in helpers:
            proc.terminate()
        for proc in helpers:
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        executor.shutdown(timeout_sec=5.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


if __name__ == "__main__":
    _helper(sys.argv[1], float(sys.argv[2]))
