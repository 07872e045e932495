"""ik_node + wbc_node as real processes with the sim bridge: standing, a 50 N push, the safe mode."""

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState

from kuavo_bringup import bag_io
from kuavo_bringup.ros_graph import Graph, NodeSpec, TopicExpectation
from kuavo_bringup.ros_scenarios import DisturbanceSpec, HoldScenario, run_hold_scenario
from kuavo_description.model import load_kuavo
from momentum_ik import ik_codec

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_ik_and_wbc_nodes_hold_the_robot_through_a_50_newton_push(tmp_path):
    push = DisturbanceSpec(start_time=1.0, duration=0.1, force_W=(50.0, 0.0, 0.0))
    r = run_hold_scenario(HoldScenario(duration=5.0, controller="wbc", disturbance=push), tmp_path)
    assert r.exit_codes == {n: 0 for n in r.exit_codes}, r.output
    s = r.sim_summary
    assert s["ticks"] == 2500 and not s["fallen"] and s["timeouts"] == 0 and s["disturbances"] == 1, s
    counts = bag_io.counts_rosbags(r.bag)
    ik = last_diagnostics(r.bag, "ik_node")
    wbc = last_diagnostics(r.bag, "wbc_node")
    assert ik["references"] == "2500" and ik["rejected"] == "0" and ik["failed"] == "0", ik  # one per tick
    assert wbc["commands"] == "2500" and wbc["qp"] == "2500" and wbc["damping"] == "0", wbc
    assert counts["/joint_commands"] == 2500
    assert counts["/ik/reference"] == 2500, counts
    gt = bag_io.odometry_arrays(r.bag, "/ground_truth/odom")
    x = gt["position"][:, 0] - gt["position"][0, 0]
    print(f"\nwbc graph: wall {r.wall_time:.1f} s, RTF {s['rtf']:.2f}, push moved the base {x.max() * 1e3:.1f} mm")
    assert x.max() > 0.004  # the push moved it
    assert abs(x[-500:]).max() < 0.005  # and it is back within 5 mm for the last second
    assert gt["position"][-1, 2] > 0.55


def last_diagnostics(bag, node: str) -> dict[str, str]:
    """The values of the last /diagnostics status a node published into the bag."""
    found = {}
    for msg in bag_io.messages(bag, "/diagnostics"):
        for status in msg.status:
            if status.name == node:
                found = {kv.key: kv.value for kv in status.values}
    return found


def state_pair(kuavo, t):
    joints = JointState()
    joints.header.stamp.sec, joints.header.stamp.nanosec = int(t), round((t - int(t)) * 1e9)
    q = kuavo.q_nominal
    joints.name = list(kuavo.joint_names)
    joints.position = [float(x) for x in q[kuavo.pin_q_index]]
    joints.velocity = [0.5] * len(kuavo.joint_names)
    odom = Odometry()
    odom.header.stamp = joints.header.stamp
    odom.pose.pose.position.z = float(q[2])
    odom.pose.pose.orientation.w = 1.0
    return joints, odom


def test_wbc_node_falls_back_to_damping_on_a_stale_reference_and_says_so():
    kuavo = load_kuavo()
    commands, diagnostics = [], []
    spec = NodeSpec("wbc_node", "momentum_ik", "wbc_node", overrides={"lockstep": False})
    with Graph([spec], quiet=True) as graph:
        graph.subscribe(JointState, "/joint_commands", commands.append)
        graph.subscribe(DiagnosticArray, "/diagnostics", diagnostics.append)
        joints_pub = graph.publisher(JointState, "/joint_states")
        odom_pub = graph.publisher(Odometry, "/odom")
        ref_pub = graph.publisher(JointState, "/ik/reference")
        graph.wait_until_up([TopicExpectation("/odom"), TopicExpectation("/ik/reference")], timeout=60.0)
        graph.spin(0.5)
        q, v = kuavo.q_nominal, np.zeros(16)
        ref_pub.publish(ik_codec.reference_to_msg(kuavo, 1.0, q, v, np.ones(4, bool)))
        graph.spin(0.3)
        for t in (1.0, 1.002, 1.1):  # fresh, fresh (2 ms), stale (100 ms > 20 ms timeout)
            joints, odom = state_pair(kuavo, t)
            joints_pub.publish(joints)
            odom_pub.publish(odom)
            graph.spin(0.3)
        deadline = time.monotonic() + 10.0
        while len(commands) < 3 and time.monotonic() < deadline:
            graph.spin(0.1)
        graph.spin(0.3)
        graph.check_alive()
    assert [round(c.header.stamp.sec + c.header.stamp.nanosec * 1e-9, 3) for c in commands] == [1.0, 1.002, 1.1]
    stale = np.array(commands[2].effort)
    np.testing.assert_allclose(stale, -2.0 * 0.5 * np.ones(10))  # joint damping, d = 2 N·m·s/rad
    assert np.abs(np.array(commands[0].effort) - stale).max() > 1.0  # the fresh ticks ran the QP
    mine = [s for d in diagnostics for s in d.status if s.name == "wbc_node"]
    assert any("damping: reference 100 ms old" in s.message for s in mine), [s.message for s in mine][-3:]
