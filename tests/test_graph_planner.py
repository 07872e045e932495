"""planner_node as a real process: a valid /cmd_jump gives one plan on /planner/reference, a bad one is refused."""

import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from std_msgs.msg import Float64MultiArray

from cdm_planner import reference_codec
from kuavo_bringup.ros_graph import Graph, NodeSpec, TopicExpectation
from kuavo_description.ros_common import LATCHED_QOS

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def odometry(stamp: float, x: float, y: float) -> Odometry:
    msg = Odometry()
    msg.header.frame_id = "odom"
    msg.header.stamp.sec = int(stamp)
    msg.header.stamp.nanosec = round((stamp - int(stamp)) * 1e9)
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = x, y, 0.66
    msg.pose.pose.orientation.w = 1.0
    return msg


def test_planner_node_publishes_a_plan_for_a_valid_command_only():
    node = NodeSpec("planner_node", "cdm_planner", "planner_node", overrides={"warm_up": False})
    references, paths, diagnostics = [], [], []
    with Graph([node], quiet=True) as graph:
        graph.subscribe(Float64MultiArray, "/planner/reference", references.append, qos=LATCHED_QOS)
        graph.subscribe(PathMsg, "/planner/path", paths.append, qos=LATCHED_QOS)
        graph.subscribe(DiagnosticArray, "/diagnostics", diagnostics.append)
        cmd = graph.publisher(Twist, "/cmd_jump")
        odom = graph.publisher(Odometry, "/odom")
        graph.wait_until_up([TopicExpectation("/cmd_jump"), TopicExpectation("/odom")], timeout=60.0)

        def publish_odom():
            odom.publish(odometry(10.0, 1.0, 2.0))

        bad = Twist()
        bad.linear.x = 5.0
        cmd.publish(bad)  # out of range: refused
        nan = Twist()
        nan.linear.x = float("nan")
        cmd.publish(nan)  # non-finite: refused
        publish_odom()
        graph.spin(1.0)
        good = Twist()
        good.linear.x = 0.75
        cmd.publish(good)
        deadline = time.monotonic() + 120.0
        while not references and time.monotonic() < deadline:
            publish_odom()
            graph.check_alive()
            graph.spin(0.2)
        graph.spin(0.5)
    assert references, "no plan within 120 s:\n" + "\n".join(graph.output["planner_node"][-20:])
    assert len(references) == 1
    trajectory, header = reference_codec.msg_to_trajectory(references[0])
    assert header.jump_id == 1 and header.t_start == pytest.approx(10.2)
    assert trajectory.spec.takeoff_velocity_x == 0.75
    k = trajectory.spec.takeoff_knot
    assert trajectory.rd[k, 0] == pytest.approx(0.75, rel=0.02)
    assert trajectory.rho[0, :, 0].mean() == pytest.approx(1.0, abs=0.1)  # placed where /odom says
    assert trajectory.rho[0, :, 1].mean() == pytest.approx(2.0, abs=0.01)
    assert paths and len(paths[-1].poses) == len(trajectory.t)
    last = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
    assert last["rejected"] == "2" and last["published"] == "1" and last["failed"] == "0", last
    assert "outside the supported range" in "\n".join(graph.output["planner_node"])
    assert "non-finite" in "\n".join(graph.output["planner_node"])
