"""The node graph (sim, estimator, hold controller, recorder) as real processes over DDS."""

import contextlib
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.srv import GetParameters
from rclpy.parameter import parameter_value_to_python
from sensor_msgs.msg import JointState
from std_srvs.srv import SetBool

from kuavo_bringup import bag_io
from kuavo_bringup.ros_graph import Graph, TopicExpectation
from kuavo_bringup.ros_scenarios import (
    SIM_TOPICS,
    DisturbanceSpec,
    HoldScenario,
    JumpGraphScenario,
    expectations,
    hold_graph_nodes,
    jump_graph_nodes,
    run_hold_scenario,
    wait_for_matched,
    wait_for_recorded,
)
from kuavo_description.model import load_kuavo
from kuavo_description.typed_config import ConfigError
from kuavo_sim_bridge.codec import to_time

pytestmark = [pytest.mark.ros, pytest.mark.slow]

PUSH = DisturbanceSpec(start_time=1.0, duration=0.1, torque_W=(0.0, 20.0, 0.0))


def test_stands_ten_seconds_in_lockstep_and_the_bag_is_complete(tmp_path):
    r = run_hold_scenario(HoldScenario(duration=10.0), tmp_path)
    assert r.exit_codes == {n: 0 for n in r.exit_codes}, r.output
    s = r.sim_summary
    assert s["ticks"] == 5000 and not s["fallen"] and s["timeouts"] == 0, s
    print(f"\n10 s lockstep graph: wall {r.wall_time:.1f} s, sim RTF {s['rtf']:.2f}")
    by_rosbags = bag_io.counts_rosbags(r.bag)
    by_mcap = bag_io.counts_mcap(r.bag)
    assert by_rosbags == by_mcap
    for topic in SIM_TOPICS:
        if topic != "/diagnostics":  # the recorder publishes diagnostics too
            assert by_rosbags[topic] == s["published"][topic], topic
    assert by_rosbags["/joint_commands"] == 5000  # one answer per tick
    assert by_rosbags["/odom"] == 5000  # one estimate per tick
    assert by_rosbags["/robot_description"] == 1
    gt = bag_io.odometry_arrays(r.bag, "/ground_truth/odom")
    assert gt["position"][-1, 2] > 0.55  # still standing at the end
    odom = bag_io.odometry_arrays(r.bag, "/odom")
    assert np.abs(odom["position"] - gt["position"]).max() < 0.01  # estimator vs truth, from the bag


def joint_trace(tmp_path, seed):
    r = run_hold_scenario(HoldScenario(duration=3.0, seed=seed, disturbance=PUSH, estimator=False), tmp_path)
    assert r.exit_codes == {n: 0 for n in r.exit_codes}
    assert r.sim_summary["disturbances"] == 1
    return bag_io.joint_state_arrays(r.bag)


def test_lockstep_is_deterministic(tmp_path):
    a = joint_trace(tmp_path / "a", seed=1)
    b = joint_trace(tmp_path / "b", seed=1)
    c = joint_trace(tmp_path / "c", seed=2)
    assert a["position"].shape == (1500, 10)
    np.testing.assert_allclose(a["position"], b["position"], atol=1e-12, rtol=0)
    np.testing.assert_allclose(a["velocity"], b["velocity"], atol=1e-12, rtol=0)
    assert np.abs(a["position"] - c["position"]).max() > 1e-6


def test_realtime_mode_reports_rtf_and_missed_ticks(tmp_path):
    """Realtime runs at the wall clock and counts late commands.

    Standing is not asserted: the joint-PD fallback tolerates about 2 ticks (4 ms)
    of command delay, and on a loaded 2-core machine rclpy delivers some commands
    later than that (the count is reported).
    """
    r = run_hold_scenario(HoldScenario(duration=3.0, mode="realtime", record=False, estimator=False), tmp_path)
    assert r.exit_codes == {n: 0 for n in r.exit_codes}
    s = r.sim_summary
    assert s["ticks"] == 1500
    assert 0.5 < s["rtf"] <= 1.05
    # the RTF is sim time over the wall time spent stepping; the final flush is reported apart
    assert s["rtf"] == pytest.approx(s["sim_time"] / s["stepping_wall_s"], rel=1e-9)
    assert 0.0 <= s["flush_s"] < 20.0
    print(
        f"\nrealtime: RTF {s['rtf']:.3f}, late {s['late']} of {s['ticks']}, timeouts {s['timeouts']}, "
        f"fallen {s['fallen']}"
    )
    assert 0 <= s["late"] < s["ticks"]


def test_bad_input_is_rejected_and_the_sim_keeps_running(tmp_path):
    names = load_kuavo().joint_names

    def inject(graph):
        pub = graph.publisher(JointState, "/joint_commands")
        dist = graph.publisher(WrenchStamped, "/disturbance")
        # the sim's side of the match too (the hold law is the other /joint_commands publisher)
        wanted = [TopicExpectation("/joint_commands", 2), TopicExpectation("/disturbance")]
        wait_for_matched(graph, wanted, ("sim_node",), timeout=30.0)
        bad = [
            ([*names], [float("nan")] + [0.0] * 9),
            ([*names], [0.0] * 9),
            ([*names[:9], "l_wing"], [0.0] * 10),
            ([*names], [1e6] * 10),
        ]
        for joint_names, effort in bad:
            msg = JointState(name=joint_names, effort=effort)
            pub.publish(msg)
        for frame, force, torque in (("world", 0.0, float("inf")), ("world", 1e6, 0.0), ("base_link", 0.0, 1.0)):
            msg = WrenchStamped()
            msg.header.frame_id = frame
            msg.wrench.force.x = force
            msg.wrench.torque.y = torque
            dist.publish(msg)
        deadline = time.monotonic() + 10
        while sum("rejected" in line for line in graph.output["sim_node"]) < 7 and time.monotonic() < deadline:
            graph.spin(0.1)

    r = run_hold_scenario(HoldScenario(duration=1.0, record=False, estimator=False), tmp_path, inject=inject)
    assert r.exit_codes == {n: 0 for n in r.exit_codes}
    s = r.sim_summary
    assert s["rejected_commands"] == 4 and s["rejected_disturbances"] == 3, s
    assert s["ticks"] == 500 and not s["fallen"] and s["timeouts"] == 0
    log = "\n".join(r.output["sim_node"])
    for reason in ("non-finite", "names but", "unknown joint", "peak torque", "force", "torque", "frame_id"):
        assert reason in log, reason


@contextlib.contextmanager
def recording_graph(tmp_path, seconds: float):
    """Sim + hold + recorder running unpaused for ``seconds``; stopped on exit."""
    s = HoldScenario(duration=0.0, estimator=False)
    graph = Graph(hold_graph_nodes(s, tmp_path), quiet=True)
    graph.start()
    try:
        graph.wait_until_up(expectations(s), timeout=60)
        graph.call(SetBool, "/sim_node/pause", SetBool.Request(data=False))
        graph.spin(seconds)
        yield graph
    finally:
        graph.stop()


def test_recorder_survives_sigkill_up_to_its_last_flush(tmp_path):
    """After SIGKILL the MCAP file is readable up to the recorder's last flush (every 1 s)."""
    with recording_graph(tmp_path, 4.5) as graph:
        killed_at = time.time_ns()
        graph.processes["recorder_node"].send_signal(signal.SIGKILL)
        graph.processes["recorder_node"].wait()
    bag = tmp_path / "bag"
    assert not (bag / "metadata.yaml").exists()  # never finalised
    counts = bag_io.counts_mcap(bag, stream=True)
    lost_s = (killed_at - bag_io.last_log_time_ns(bag)) * 1e-9
    print(
        f"\nSIGKILL: {counts.get('/joint_states', 0)} joint states readable; the last readable message was "
        f"logged {lost_s:.2f} s before the kill"
    )
    assert counts.get("/joint_states", 0) > 500
    assert 0.0 <= lost_s < 1.0 + 0.5  # one flush period plus scheduling slack


def test_disturbance_scheduled_for_later_is_accepted_before_start(tmp_path):
    r = run_hold_scenario(HoldScenario(duration=2.0, record=False, estimator=False, disturbance=PUSH), tmp_path)
    assert r.sim_summary["disturbances"] == 1 and not r.sim_summary["fallen"]
    assert any("torque (0.0, 20.0, 0.0)" in line for line in r.output["sim_node"])
    _ = to_time  # codec stamps are sim time: the disturbance starts at 1.0 s exactly


def test_kuavo_cmd_talks_to_a_running_graph(tmp_path):
    """./kuavo cmd publishes a disturbance and a jump command and calls the sim's services, as
    ros2cli would."""
    import subprocess

    from geometry_msgs.msg import Twist

    from workspace import REPO_ROOT

    s = HoldScenario(duration=2.0, record=False, estimator=False)
    graph = Graph(hold_graph_nodes(s, tmp_path), quiet=True)
    graph.start()
    jump_commands = []
    try:
        graph.wait_until_up(expectations(s), timeout=60)
        graph.subscribe(Twist, "/cmd_jump", jump_commands.append)

        def kuavo_cmd(*args):
            return subprocess.run(
                [str(REPO_ROOT / "kuavo"), "cmd", "--domain-id", str(graph.domain_id), *args],
                capture_output=True,
                text=True,
                timeout=120,
            )

        r = kuavo_cmd("disturbance", "--torque", "0", "5", "0", "--at", "0.5")
        assert r.returncode == 0, r.stderr
        r = kuavo_cmd("jump", "--rise", "nan")
        assert r.returncode == 2 and "values must be finite" in r.stderr, r.stderr
        r = kuavo_cmd("jump", "--rise", "0.2")  # an in-place jump's apex rise on linear.z
        assert r.returncode == 0, r.stderr
        deadline = time.monotonic() + 30  # delivery time depends on the machine's load
        while not jump_commands and time.monotonic() < deadline:
            graph.spin(0.1)
        graph.spin(0.5)  # room for a second, wrong message
        assert [(m.linear.x, m.linear.y, m.linear.z) for m in jump_commands] == [(0.0, 0.0, 0.2)]
        r = kuavo_cmd("resume")
        assert r.returncode == 0 and '"success": true' in r.stdout, r.stdout + r.stderr
        graph.wait_for_exit("sim_node", timeout=120)
    finally:
        graph.stop()
    log = "\n".join(graph.output["sim_node"])
    assert "disturbance at t=0.500 s" in log
    assert "running" in log


def test_sigterm_finalises_the_bag(tmp_path):
    """SIGTERM (as a process supervisor sends it) closes the bag: metadata.yaml is written."""
    with recording_graph(tmp_path, 0.0) as graph:
        wait_for_recorded(graph, "/joint_states", 101)
        graph.processes["recorder_node"].send_signal(signal.SIGTERM)
        assert graph.processes["recorder_node"].wait(timeout=20) == 0, "\n".join(graph.output["recorder_node"][-20:])
    bag = tmp_path / "bag"
    assert (bag / "metadata.yaml").is_file()
    assert bag_io.counts_rosbags(bag) == bag_io.counts_mcap(bag)
    assert bag_io.counts_rosbags(bag)["/joint_states"] > 100


def test_a_scenarios_overrides_become_the_nodes_parameters_and_bad_ones_are_errors_before_any_process():
    s = JumpGraphScenario(
        sim_overrides={"sole_contact_timeconst": 0.005, "fall_tilt_deg": 50},
        estimator_overrides={"velocity_gate": True},
        cmik_overrides={"stance_feet": "held", "k_rho": 12},
        mpc_overrides={"swing_step": 0.05, "knots": 80},
    )
    nodes = {n.name: n.overrides for n in jump_graph_nodes(s, Path("/nonexistent"))}
    assert nodes["mpc_node"]["mpc.swing_step"] == 0.05 and nodes["mpc_node"]["mpc.knots"] == 80
    assert "mpc.w_com" not in nodes["mpc_node"] and nodes["mpc_node"]["inertia_model"] == "cdm"
    assert nodes["ik_node"]["cmik.stance_feet"] == "held" and nodes["ik_node"]["cmik.k_rho"] == 12.0
    assert isinstance(nodes["ik_node"]["cmik.k_rho"], float) and nodes["ik_node"]["supervised"] is True
    assert nodes["sim_node"]["sole_contact_timeconst"] == 0.005
    # an integer for a double field: ROS would refuse to declare the parameter from it
    assert nodes["sim_node"]["fall_tilt_deg"] == 50.0 and isinstance(nodes["sim_node"]["fall_tilt_deg"], float)
    assert nodes["estimator_node"] == {"velocity_gate": True}
    assert (
        "sole_contact_timeconst"
        not in {n.name: n.overrides for n in jump_graph_nodes(JumpGraphScenario(), Path("/x"))}["sim_node"]
    )
    bad = [
        ({"sim_overrides": {"sole_contact_timeconstant": 0.005}}, "unknown key"),
        ({"sim_overrides": {"seed": 3}}, "scenario's own fields"),
        ({"sim_overrides": {"noise": {"enabled": False}}}, "scenario's own fields"),
        ({"sim_overrides": {"sole_contact_timeconst": 0.001}}, "sole_contact_timeconst"),  # < 2 physics steps
        ({"sim_overrides": {"duration": 3.0}}, "unknown key"),  # sim_node's own parameter, set by the runner
        ({"estimator_overrides": {"velocity_gates": True}}, "unknown key"),
        ({"estimator_overrides": {"velocity_gate": 1}}, "true/false"),
    ]
    for kwargs, message in bad:
        for cls in (JumpGraphScenario, HoldScenario):
            with pytest.raises(ConfigError, match=message):
                cls(**kwargs)
    for cmik, message in (({"stance_feets": "held"}, "unknown key"), ({"stance_feet": "hold"}, "stance_feet")):
        with pytest.raises(ConfigError, match=message):
            JumpGraphScenario(cmik_overrides=cmik)
    for mpc, message in (
        ({"swing_stp": 0.05}, "unknown key"),
        ({"swing_step": 0.0}, "swing_step must be finite and positive"),
        ({"inertia": {"model": "srbm"}}, "the scenario's inertia_model"),
        ({"dt": 0.02}, "mpc_node's period"),
    ):
        with pytest.raises(ConfigError, match=message):
            JumpGraphScenario(mpc_overrides=mpc)


def test_the_overrides_reach_the_running_nodes(tmp_path):
    """The live sim_node and estimator_node report the overridden parameters (GetParameters),
    and the sim's summary the SimConfig it ran."""
    names = {"/sim_node": ["sole_contact_timeconst", "fall_tilt_deg"], "/estimator_node": ["velocity_gate"]}
    seen = {}

    def inject(graph):
        for node, params in names.items():
            reply = graph.call(GetParameters, f"{node}/get_parameters", GetParameters.Request(names=params))
            seen[node] = [parameter_value_to_python(v) for v in reply.values]

    s = HoldScenario(
        duration=0.2,
        record=False,
        sim_overrides={"sole_contact_timeconst": 0.005, "fall_tilt_deg": 50},
        estimator_overrides={"velocity_gate": True},
    )
    r = run_hold_scenario(s, tmp_path, inject=inject)
    assert seen == {"/sim_node": [0.005, 50.0], "/estimator_node": [True]}
    assert r.sim_summary["config"]["sole_contact_timeconst"] == 0.005 and r.sim_summary["ticks"] == 100
    assert r.sim_summary["config"]["noise.enabled"] is True  # the scenario's own field, unchanged


def test_kuavo_graph_rejects_a_bad_override_before_starting_anything(capsys):
    from kuavo_bringup.ros_cli import graph_main

    for argv, message in (
        (["--set-sim", "sole_contact_timeconstant=0.005"], "unknown key"),
        (["--jumps", "0", "--set-estimator", "velocity_gate=maybe"], "true/false"),
        (["--set-sim", "sole_contact_timeconst"], "expected FIELD=VALUE"),
        (["--jumps", "0", "--set-ik", "stance_feet=hold"], "stance_feet"),
        (["--set-ik", "stance_feet=held"], "--set-ik needs a jumping graph"),
        (["--set-mpc", "swing_step=0.05"], "--set-mpc needs a jumping graph"),
        (["--jumps", "0", "--set-mpc", "swing_step=-1"], "swing_step must be finite and positive"),
        (["--library", "/nonexistent"], "--library needs a jumping graph"),
        (["--jumps", "0.5", "--library", "/nonexistent"], "no trajectory library at /nonexistent"),
    ):
        with pytest.raises(SystemExit) as e:
            graph_main(argv)
        assert e.value.code == 2 and message in capsys.readouterr().err, argv
