"""mpc_node as a real process: states at the MPC ticks give plans stamped with those states; bad states are refused."""

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from cdm_planner import reference_codec
from cdm_planner.library import TrajectoryLibrary, source_library_dir
from kuavo_bringup.ros_graph import Graph, NodeSpec, TopicExpectation
from kuavo_description.model import load_kuavo
from kuavo_description.ros_common import LATCHED_QOS

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def stamp(msg, t: float) -> None:
    msg.header.stamp.sec = int(t)
    msg.header.stamp.nanosec = round((t - int(t)) * 1e9)


def state_messages(kuavo, q, t, position_x=None):
    joints = JointState()
    stamp(joints, t)
    joints.name = list(kuavo.joint_names)
    joints.position = [float(x) for x in q[kuavo.pin_q_index]]
    joints.velocity = [0.0] * len(kuavo.joint_names)
    odom = Odometry()
    stamp(odom, t)
    odom.header.frame_id = "odom"
    p = odom.pose.pose.position
    p.x, p.y, p.z = (float(x) for x in q[0:3])
    if position_x is not None:
        p.x = position_x
    o = odom.pose.pose.orientation
    o.x, o.y, o.z, o.w = (float(x) for x in q[3:7])
    return joints, odom


def run_mpc_node(states: list[tuple[float, float | None]], expected: int, overrides: dict | None = None):
    """mpc_node with the in-place plan as reference, fed (t, base x or None) states; (plans, diagnostics, output)."""
    kuavo = load_kuavo()
    plan = TrajectoryLibrary.load(source_library_dir()).trajectory("in_place")
    plans, diagnostics = [], []
    with Graph([NodeSpec("mpc_node", "cdm_mpc", "mpc_node", overrides=overrides or {})], quiet=True) as graph:
        graph.subscribe(Float64MultiArray, "/mpc/plan", plans.append)
        graph.subscribe(DiagnosticArray, "/diagnostics", diagnostics.append)
        reference = graph.publisher(Float64MultiArray, "/planner/reference", qos=LATCHED_QOS)
        joints_pub = graph.publisher(JointState, "/joint_states")
        odom_pub = graph.publisher(Odometry, "/odom")
        graph.wait_until_up([TopicExpectation("/odom"), TopicExpectation("/joint_states")], timeout=60.0)
        reference.publish(reference_codec.trajectory_to_msg(plan, t_start=0.0, jump_id=1))
        graph.spin(1.0)
        for t, position_x in states:
            joints, odom = state_messages(kuavo, plan.q[0], t, position_x=position_x)
            joints_pub.publish(joints)
            odom_pub.publish(odom)
        deadline = time.monotonic() + 90.0
        while len(plans) < expected and time.monotonic() < deadline:
            graph.check_alive()
            graph.spin(0.2)
        graph.spin(1.0)
    return plans, diagnostics, graph.output["mpc_node"], plan


def test_mpc_node_answers_each_tick_with_a_plan():
    ticks = [0.0, 0.01, 0.02, 0.03]
    states = [(t, None) for t in [*ticks, 0.015]]  # 0.015 s is not an MPC tick: no plan for it
    states.append((0.04, float("nan")))  # non-finite: refused
    plans, diagnostics, output, plan = run_mpc_node(states, expected=len(ticks))
    assert len(plans) == len(ticks), "\n".join(output[-20:])
    for msg, t in zip(plans, ticks, strict=True):
        channels, meta = reference_codec.decode_channels(msg)
        assert float(meta["state_stamp"]) == pytest.approx(t) and meta["kind"] == "mpc_plan"
        assert channels["r"].shape == (101, 3)
        assert np.all(np.isfinite(msg.data))
        np.testing.assert_allclose(channels["r"][0], plan.r[0], atol=1e-6)  # starts at the state it was given
    last = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
    assert last["solves"] == str(len(ticks)) and last["rejected"] == "1" and last["reference"] == "plan", last


def test_a_late_solve_publishes_the_previous_plan_shifted_and_counts_it():
    ticks = [0.0, 0.01, 0.02]
    # deadline 1 µs: every warm solve is late
    plans, diagnostics, output, _ = run_mpc_node([(t, None) for t in ticks], len(ticks), {"deadline": 1e-6})
    assert len(plans) == len(ticks), "\n".join(output[-20:])
    decoded = [reference_codec.decode_channels(m) for m in plans]
    assert [meta["reused"] for _, meta in decoded] == ["0", "1", "1"]  # the cold first solve has nothing to reuse
    first, second = decoded[0][0], decoded[1][0]
    np.testing.assert_array_equal(second["r"][:-1], first["r"][1:])  # shifted by one knot
    last = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
    assert last["late"] == "2" and last["reused"] == "2", last
