"""planner_node as a real process: a valid /cmd_jump gives one plan on /planner/reference, a bad one is refused."""

import time

import numpy as np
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
        high = Twist()
        high.linear.z = 0.3
        cmd.publish(high)  # an apex rise above the library's in-place jumps: refused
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
    assert last["rejected"] == "3" and last["published"] == "1" and last["failed"] == "0", last
    assert "outside the supported range" in "\n".join(graph.output["planner_node"])
    assert "non-finite" in "\n".join(graph.output["planner_node"])
    assert "outside the library's in-place range [0.1, 0.26] m" in "\n".join(graph.output["planner_node"])


def test_with_chain_jumps_a_command_during_a_flight_starts_at_its_touchdown():
    """chain_jumps: a forward command before the executing plan's touchdown is chained to it
    (starts at that touchdown, from its state, placed with it); an in-place command cannot
    follow a landing and is queued from standing after the jump, counted as a fallback."""
    node = NodeSpec("planner_node", "cdm_planner", "planner_node", overrides={"warm_up": False, "chain_jumps": True})
    references, diagnostics = [], []
    with Graph([node], quiet=True) as graph:
        graph.subscribe(Float64MultiArray, "/planner/reference", references.append, qos=LATCHED_QOS)
        graph.subscribe(DiagnosticArray, "/diagnostics", diagnostics.append)
        cmd = graph.publisher(Twist, "/cmd_jump")
        odom = graph.publisher(Odometry, "/odom")
        graph.wait_until_up([TopicExpectation("/cmd_jump"), TopicExpectation("/odom")], timeout=60.0)

        def command(vx: float, at: float, n: int) -> None:
            odom.publish(odometry(at, 1.0, 2.0))
            graph.spin(0.5)
            msg = Twist()
            msg.linear.x = vx
            cmd.publish(msg)
            deadline = time.monotonic() + 120.0
            while len(references) < n and time.monotonic() < deadline:
                odom.publish(odometry(at, 1.0, 2.0))
                graph.check_alive()
                graph.spin(0.2)
            assert len(references) == n, "\n".join(graph.output["planner_node"][-20:])

        command(0.75, 10.0, 1)  # from standing: starts at 10.2 s, touchdown planned at 11.2 s
        command(1.0, 10.5, 2)  # in jump 1's launch: chained
        command(0.0, 11.5, 3)  # jump 2 runs (from 11.2 s): in place cannot chain, queued after it
        graph.spin(0.5)
    plans = [reference_codec.msg_to_trajectory(m) for m in references]
    (first, h1), (chained, h2), (in_place, h3) = plans
    assert first.spec.start_from is None and h1.t_start == pytest.approx(10.2)
    assert chained.spec.start_from == first.spec.name and chained.spec.takeoff_velocity_x == 1.0
    k = first.spec.touchdown_knot
    assert h2.t_start == pytest.approx(10.2 + first.t[k])
    assert abs(chained.q[0] - first.q[k]).max() < 1e-9 and abs(chained.rho[0] - first.rho[k]).max() < 1e-9
    assert in_place.spec.start_from is None and in_place.spec.apex_rise is not None
    assert h3.t_start == pytest.approx(h2.t_start + chained.t[-1])
    # queued from standing where the chained plan ends (the node places a jump at the base)
    feet_end, feet_next = chained.rho[-1, :, 0:2].mean(axis=0), in_place.rho[0, :, 0:2].mean(axis=0)
    assert np.abs(feet_next - feet_end).max() < 0.05, (feet_end, feet_next)
    last = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
    assert last["published"] == "3" and last["chain_fallbacks"] == "1", last
    assert "in-place jump starts from standing" in last["chain_fallback"], last


def test_with_keep_jumping_one_command_keeps_the_robot_jumping_until_stop():
    """keep_jumping (library chaining): one command, and each time the supervisor starts the last
    plan the next is planned at the command in force, chained to its touchdown; a command while
    jumping takes effect from the next jump planned; ~/stop (through ``./kuavo cmd stop``) ends it."""
    import subprocess

    from cdm_planner import phase_codec
    from cdm_planner.supervisor import PhaseState

    from workspace import REPO_ROOT

    node = NodeSpec(
        "planner_node",
        "cdm_planner",
        "planner_node",
        overrides={"warm_up": False, "keep_jumping": True, "chained_plans": "library"},
    )
    references, diagnostics = [], []
    with Graph([node], quiet=True) as graph:
        graph.subscribe(Float64MultiArray, "/planner/reference", references.append, qos=LATCHED_QOS)
        graph.subscribe(DiagnosticArray, "/diagnostics", diagnostics.append)
        cmd = graph.publisher(Twist, "/cmd_jump")
        odom = graph.publisher(Odometry, "/odom")
        phase = graph.publisher(Float64MultiArray, "/supervisor/transition", qos=LATCHED_QOS)
        graph.wait_until_up(
            [TopicExpectation("/cmd_jump"), TopicExpectation("/odom"), TopicExpectation("/supervisor/transition")],
            timeout=60.0,
        )

        def at(t: float, n: int, running: int = 0, wait: float = 120.0) -> None:
            """Odometry at sim time t and the supervisor running jump ``running`` (0: none), until
            there are n plans; if there are already, for ``wait`` s."""
            state = PhaseState(
                t, "launch" if running else "stance", np.ones(2, bool), jump_id=running, jumps=running, t_start=t
            )
            deadline, more = time.monotonic() + wait, n > len(references)
            while time.monotonic() < deadline and not (more and len(references) >= n):
                odom.publish(odometry(t, 1.0, 2.0))
                phase.publish(phase_codec.phase_to_msg(state))
                graph.check_alive()
                graph.spin(0.2)

        def start(k: int) -> float:
            return reference_codec.msg_to_trajectory(references[k - 1])[1].t_start

        def command(vx: float) -> None:
            msg = Twist()
            msg.linear.x = vx
            cmd.publish(msg)
            graph.spin(0.5)

        at(10.0, 0, wait=1.0)
        command(0.5)
        at(10.0, 1)  # jump 1 from standing, starts at 10.2 s
        at(start(1) + 0.01, 1, wait=1.5)  # sim time past it, the supervisor not yet running it: nothing more
        at(start(1) + 0.01, 2, running=1)  # jump 1 runs: jump 2 chained to its touchdown
        command(1.0)  # while jumping: in force from the next jump planned
        at(start(1) + 0.05, 2, running=1, wait=1.5)
        at(start(2) - 0.02, 3, running=2)  # jump 2 starts (jump 1's touchdown, early): jump 3 at 1.0 m/s
        stop = subprocess.run(  # the planner's ~/stop, as `ros2 service call` would
            [str(REPO_ROOT / "kuavo"), "cmd", "--domain-id", str(graph.domain_id), "stop"],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert stop.returncode == 0 and '"success": true' in stop.stdout, stop.stdout + stop.stderr
        assert "nothing planned after jump 3" in stop.stdout, stop.stdout
        at(start(3), 3, running=3, wait=2.0)  # jump 3 runs: nothing follows it
        graph.spin(0.5)
    assert len(references) == 3, "\n".join(graph.output["planner_node"][-20:])
    plans = [reference_codec.msg_to_trajectory(m) for m in references]
    assert [p.spec.name for p, _ in plans] == ["forward_0.500", "chained_0.5", "chained_1.0"]
    # each chained to the touchdown before it, timed from the supervisor's start of that jump
    supervisor_starts = [plans[0][1].t_start + 0.01, plans[1][1].t_start - 0.02]
    for (before, _), (plan, h), started in zip(plans[:-1], plans[1:], supervisor_starts, strict=True):
        k = before.spec.touchdown_knot
        assert h.t_start == pytest.approx(started + before.t[k])
        np.testing.assert_allclose(plan.rho[0, :, 0:2].mean(axis=0), before.rho[k, :, 0:2].mean(axis=0), atol=1e-9)
    last = {kv.key: kv.value for kv in diagnostics[-1].status[0].values}
    assert last["published"] == "3" and last["chain_fallbacks"] == "0" and last["in_force"] == "none", last
    assert last["iterations"] == "0" and last["library_entry"] == "chained_1.0", last
