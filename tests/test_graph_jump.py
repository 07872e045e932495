"""The jumping loop as the node graph (8 processes, lockstep), and against the in-process loop.

One /cmd_jump (in place) goes through planner_node → supervisor_node → mpc_node → ik_node →
wbc_node → sim_node. Asserted: every tick is answered by every stage, the robot jumps and
lands (reviewed from the bag), and the in-process loop given the plan the graph ran (same
seed, noise off) produces the same trace: bit-identical up to takeoff is not promised (the
messages round the base quaternion and the rotation vector at 1e-16), so the bounds are
what the conversions allow, measured: ≈1e-15 m before takeoff, ≈4e-9 m in flight, ≈6e-7 m
after touchdown.
"""

import json

import numpy as np
import pytest
from test_graph_wbc import last_diagnostics

from kuavo_bringup import bag_io
from kuavo_bringup.graph_compare import run_in_process_twin
from kuavo_bringup.jump_loop import JumpScenario
from kuavo_bringup.review import review
from kuavo_bringup.ros_scenarios import JumpGraphScenario, run_jump_graph

pytestmark = [pytest.mark.ros, pytest.mark.slow]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("jump_graph")
    return run_jump_graph(JumpGraphScenario(), out)


def test_an_in_place_jump_lasts_its_apex_rise_s_flight():
    """A forward jump chained after an in-place one starts at its planned touchdown, which the
    in-place command's apex rise moves: in_place 0.7 + 0.3 s, in_place_0.2 0.7 + 0.4 s."""
    for rise, touchdown in ((0.0, 1.0), (0.1, 1.0), (0.2, 1.1), (0.15, 1.05)):
        s = JumpGraphScenario(velocities=(0.0, 0.5), chain=True, apex_rise=rise)
        assert s.duration == pytest.approx(s.start + touchdown + s.horizon + s.rest, abs=1e-9), rise


def test_every_stage_answers_every_tick(run):
    assert run.exit_codes == {n: 0 for n in run.exit_codes}, run.output
    s = run.sim_summary
    print(f"\njump graph: wall {run.wall_time:.1f} s, RTF {s['rtf']:.2f}")
    assert s["ticks"] == 1650 and not s["fallen"] and s["timeouts"] == 0, s
    # every node's console output is kept next to the bag
    logs = {p.stem: p.read_text() for p in (run.out_dir / "logs").glob("*.log")}
    assert set(logs) == set(run.exit_codes) and "lockstep mode" in logs["sim_node"], sorted(logs)
    counts = bag_io.counts_rosbags(run.bag)
    for topic in ("/supervisor/phase", "/odom", "/ik/reference", "/joint_commands"):
        assert counts[topic] == 1650, (topic, counts)
    assert counts["/planner/reference"] == 1 and counts["/cmd_jump"] == 1
    # the MPC solves on every 10 ms tick while the jump is current (0.5 s … end of landing)
    assert 150 <= counts["/mpc/plan"] <= 210, counts  # 2.0 s of plan + the touchdown's shift, at 100 Hz
    mpc = last_diagnostics(run.bag, "mpc_node")
    assert mpc["failed"] == "0" and mpc["reused"] == "0" and mpc["rejected"] == "0", mpc
    ik = last_diagnostics(run.bag, "ik_node")
    assert ik["references"] == "1650" and ik["plan_late"] == "0" and ik["failed"] == "0", ik
    wbc = last_diagnostics(run.bag, "wbc_node")
    assert wbc["commands"] == "1650" and wbc["qp_failed"] == "0", wbc


def test_the_graph_jumps_and_lands(run, tmp_path):
    (bag,) = review(run.bag, tmp_path, quiet=True).values()
    jumps = bag["jumps"]
    assert len(jumps) == 1 and jumps[0]["landed"], jumps
    assert 1.15 <= jumps[0]["takeoff"] <= 1.25  # plan takeoff 1.2 s
    assert jumps[0]["com_rise"] > 0.08 and jumps[0]["foot_clearance"] > 0.08, jumps  # in-process twin: 0.091, 0.120 m
    assert not bag["fallen"] and bag["standing_still_at_end"], json.dumps(bag)[:400]
    # /cmd_jump has only the recorder's (wall-clock) log time; the review maps it onto the sim's
    # stamps and scores the takeoff velocity against it (in place: 0 m/s).
    (error,) = bag["takeoff_velocity_error_mps"]
    assert abs(error) < 0.03, error
    # The jump's launch in sim time, from /supervisor/phase (the graph's /diagnostics carry the
    # nodes' wall-clock stamps): the plan's start, 0.5 s.
    from kuavo_bringup.review import launch_starts

    np.testing.assert_allclose(launch_starts(run.bag), [0.5], atol=0.002)


def test_in_process_twin_gives_the_same_trace(run, tmp_path):
    result = run_in_process_twin(run.bag, tmp_path / "in_process", JumpScenario(rest=0.8))
    print("\n" + json.dumps(result.to_dict()["windows"]))
    assert result.ticks >= 1640
    w = result.windows
    # Bit for bit: the in-process loop hands its controllers what the nodes decode from the
    # messages (/odom's quaternion renormalised, the IK reference's base through its rotation
    # vector, the MPC plan through its channels). Before it did, the 1e-16 of those round trips
    # grew in flight to 0.09 rad in the joints and to 3e-3 m in the landing (measured on an AMD
    # EPYC without AVX-512; below 2e-3 m on the machines before it).
    for name in ("launch", "flight", "landing"):
        assert w[name].com == 0.0 and w[name].joints == 0.0, (name, w[name])
    assert result.first_difference is None, result.first_difference
    (g,), (p,) = result.graph, result.in_process
    assert g["landed"] and p["landed"]
    assert abs(g["takeoff"] - p["takeoff"]) < 1e-9 and abs(g["touchdown"] - p["touchdown"]) < 1e-9
