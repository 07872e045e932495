"""In-process jumping loop (library plan → CDM-MPC → CMIK + landing → WBC → MuJoCo), in-place jump.

Asserted is what the loop achieves with the estimator on and sensor noise off: a launch that
leans no more than the plan, a flight detected from measured contact, and a landing: no fall,
feet back on the ground, torso within 2° of upright and the CoM still at the end. With sensor
noise on the same jump landed for seeds 0–7 (README); Case 3 (``test_paper_cases.py``) is the
noisy test.
"""

import json

import numpy as np
import pytest

from kuavo_bringup.jump_loop import PHASES, JumpScenario, run_jumps
from kuavo_description.model import tilt_deg

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    bag = tmp_path_factory.mktemp("in_place") / "bag"
    # 0.8 s of standing after the plan (the default rest is 0.3 s); "stands still" is judged over
    # the last 0.3 s of that.
    return run_jumps(JumpScenario(jumps=("in_place",), rest=0.8), bag=bag), bag


@pytest.fixture(scope="module")
def trace(recorded):
    return recorded[0]


def test_the_robot_launches_and_flies(trace):
    jump = trace.jumps[0]
    # plan takeoff 1.2 s; measured 1.202 s (1.208 s before 12-24)
    assert jump.takeoff is not None and 1.15 <= jump.takeoff <= 1.25
    flight = (trace.phase == PHASES.index("flight")) & ~trace.contact.any(axis=1)
    assert flight.sum() * 0.002 >= 0.25  # both feet in the air (measured 0.294 s; plan 0.3 s)
    assert trace.p_W_com[:, 2].max() - jump.com_height_before > 0.08  # measured 0.094 m (plan: 0.101 m)
    assert trace.sole_height.min(axis=1).max() > 0.08  # both feet off the ground (measured 0.103 m)


def test_the_launch_leans_no_more_than_the_plan(trace):
    """The force-led launch (the WBC follows the MPC's forces, ``WbcConfig.w_torso_plan``)
    turns the torso as the plan's angular momentum does, within the plan's own lean."""
    from cdm_planner.library import TrajectoryLibrary

    plan = TrajectoryLibrary.load().trajectory("in_place")
    plan_tilt = tilt_deg(plan.q[:, 3:7])
    plan_launch_tilt = plan_tilt[plan.t <= plan.spec.launch_duration].max()  # 8.8°
    launch = trace.phase == PHASES.index("launch")
    assert launch.sum() > 300
    # measured 7.7°; 4.8° while the WBC's kinematic tasks outweighed the MPC's forces (with
    # the IK's k_R = 10), 7.4° while the plan leaned the torso 19°
    assert trace.tilt_deg[launch].max() < plan_launch_tilt
    assert np.median(trace.mpc_time) > 0  # one real-time iteration every 10 ms


def test_the_robot_lands_and_stands_still(trace):
    jump = trace.jumps[0]
    assert not trace.fallen and jump.landed and jump.touchdown is not None
    # measured 7.7° (the launch's; 4.0° from takeoff on and in flight; 5.7° and 4.4° before 12-24); 9.1° before the IK's
    # landing gain k_R_landing went from 1 to 3; 12.1° before the torso led the landing and the in-place
    # flight (5.0° in flight), 16.3° before the force-led WBC (16.2° in flight; 18.7° while
    # the plan leaned the torso 19°). It was < 15°
    # (13.1°) while the IK corrected the torso in flight with k_R = 10; that correction asks for
    # momentum the robot does not have, and the landings with it failed under noise
    # (momentum_ik.config.CmikConfig.k_R_flight).
    assert trace.tilt_deg.max() < 10.0
    end = trace.t > trace.t[-1] - 0.3
    assert trace.contact[end].all()  # both feet down for the last 0.3 s
    assert trace.tilt_deg[end].max() < 2.0  # measured 1.41° (0.12° before 12-24, 0.53° with k_R_landing 1)
    speed = np.linalg.norm(np.diff(trace.p_W_com[end], axis=0), axis=1) / 0.002
    assert speed.max() < 0.05  # measured 0.0055 m/s (0.0002 before 12-24)


def test_the_bag_of_the_run_reviews_to_the_same_jump(recorded, tmp_path):
    """The in-process bag has the graph's topics; ``./kuavo review`` finds the jump the loop recorded."""
    from kuavo_bringup import bag_io
    from kuavo_bringup.review import review

    trace, bag = recorded
    counts = bag_io.counts_mcap(bag)  # the independent reader
    ticks = len(trace.t)
    for topic in ("/joint_states", "/ground_truth/odom", "/odom", "/joint_commands", "/foot_contact/l_sole"):
        assert counts[topic] == ticks, (topic, counts)
    assert counts["/robot_description"] == 1 and counts["/diagnostics"] >= ticks * 0.002 / 0.05
    # The command the jump answers (in place: 0 m/s), sent as it starts, as in a graph run.
    ((t_command, command),) = list(bag_io.timed_messages(bag, "/cmd_jump"))
    assert t_command == pytest.approx(trace.jumps[0].t_start, abs=0.002) and command.linear.x == 0.0
    from kuavo_bringup.review import launch_starts

    np.testing.assert_allclose(launch_starts(bag), [trace.jumps[0].t_start], atol=0.002)  # the supervisor's phases
    summary = review(bag, out=tmp_path, quiet=True)[str(bag)]
    # Velocity tracking: the CoM's forward velocity at takeoff against it (in place: < 3 cm/s).
    (error,) = summary["takeoff_velocity_error_mps"]
    assert abs(error) < 0.03, error
    assert (tmp_path / bag.parent.name / "review.png").stat().st_size > 10_000
    (jump,) = summary["jumps"]
    record = trace.jumps[0]
    # Both count from the first unloaded (loaded) tick; the supervisor decides after its debounce.
    offsets = jump["takeoff"] - record.takeoff, jump["touchdown"] - record.touchdown
    print(f"review - supervisor: takeoff {offsets[0]:+.4f} s, touchdown {offsets[1]:+.4f} s")
    assert abs(jump["takeoff"] - record.takeoff) <= 0.002, (jump, record)  # measured 0
    assert abs(jump["touchdown"] - record.touchdown) <= 0.002, (jump, record)  # measured 0
    assert abs(jump["com_rise"] - (record.com_apex - record.com_height_before)) < 0.003
    assert abs(jump["foot_clearance"] - record.foot_clearance) < 1e-3
    assert jump["landed"] and summary["all_landed"] and not summary["fallen"] and summary["standing_still_at_end"]
    assert record.landed and record.no_fall  # the same definition, from the trace
    assert abs(jump["peak_tilt_deg"] - record.peak_tilt) < 0.1, (jump, record)
    assert abs(summary["peak_tilt_deg"] - trace.tilt_deg.max()) < 0.1


def test_compare_of_a_bag_with_itself_finds_no_difference(recorded, tmp_path):
    """``./kuavo compare``: each run's review summary, and the largest difference from the first
    run over their common stamps, which for the same bag is exactly 0 at every stamp."""
    from kuavo_bringup.compare import compare, main
    from kuavo_bringup.review import review

    _, bag = recorded
    result = compare([bag, bag], tmp_path, labels=["a", "b"], span=(1.3, 1.4), quiet=True)
    a, b = result["runs"]["a"], result["runs"]["b"]
    assert a["summary"] == b["summary"] == review(bag, out=tmp_path / "review", quiet=True)[str(bag)]
    d = b["difference_from_first"]
    assert d["common_stamps"] == len(recorded[0].t)
    assert d["torso_pitch_deg"] == d["com_height_m"] == 0.0 and set(d["joints_deg"].values()) == {0.0}
    assert "difference_from_first" not in a and result["span_s"] == [1.3, 1.4]
    assert (tmp_path / "compare.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "compare.json").read_text()) == result
    with pytest.raises(ValueError, match="at least two bags"):
        compare([bag], tmp_path)
    with pytest.raises(ValueError, match="distinct labels"):
        compare([bag, bag], tmp_path)  # both default to the bag's folder name
    assert main([str(bag), str(tmp_path / "nothing"), "--out", str(tmp_path)]) == 2


def test_every_stage_of_every_tick_is_timed(trace):
    """``./kuavo bench loop`` splits the tick's wall time into the trace's stages (README, benchmarks)."""
    from kuavo_bringup.benchmarks import tick_budget
    from kuavo_bringup.jump_loop import STAGES

    assert set(trace.stage_time) == set(STAGES)
    for stage, times in trace.stage_time.items():
        assert times.shape == trace.t.shape, stage
        assert np.all(times >= 0.0), stage
    assert np.all(trace.stage_time["ik"] > 0.0) and np.all(trace.stage_time["wbc"] > 0.0)
    assert (trace.stage_time["mpc_state"] > 0.0).sum() >= len(trace.mpc_time)  # on every MPC tick
    np.testing.assert_allclose(trace.stage_time["ik"] + trace.stage_time["wbc"], trace.control_time, rtol=1e-12)
    wall = 1.5 * sum(t.sum() for t in trace.stage_time.values()) + trace.mpc_time.sum()
    budget = tick_budget(trace, wall)
    assert budget.startswith("per tick MPC ") and budget.endswith(f"= {wall / len(trace.t) * 1e3:.2f} ms")


def test_same_scenario_same_trace():
    """Bit-identical while standing; through launch and takeoff equal to 1e-5 m.

    Identical WBC inputs gave outputs 2e-13 apart between runs in one process (numpy's
    alignment-dependent SIMD summation, measured at the tick the knees reach their torque
    limit), and the launch amplifies that to 3e-7 m by 1.3 s. OpenMP threads (crocoddyl,
    ProxQP) added 2.5e-11 more until ``./kuavo`` fixed OMP_NUM_THREADS=1.
    """
    a = run_jumps(JumpScenario(duration=1.3))
    b = run_jumps(JumpScenario(duration=1.3))
    standing = a.t < 1.0
    np.testing.assert_array_equal(a.p_W_com[standing], b.p_W_com[standing])
    np.testing.assert_allclose(a.p_W_com, b.p_W_com, atol=1e-5, rtol=0)


TRACE_IN_A_FRESH_PROCESS = """
import hashlib, json, sys
import numpy as np
heap = [np.zeros(int(sys.argv[1]) + k) for k in range(50)]  # a different heap in each process
import dataclasses
from kuavo_bringup.jump_loop import run_jumps
from kuavo_bringup.scenarios import load_scenario
from kuavo_description import proxqp_portable
trace = run_jumps(dataclasses.replace(load_scenario("case2").scenario, duration=4.5))
digest = hashlib.sha256(trace.p_W_com.tobytes() + trace.tau.tobytes()).hexdigest()
print(json.dumps({"build": proxqp_portable.BUILD, "trace": digest}))
"""


def test_the_trace_does_not_depend_on_the_process():
    """Three processes, each with its own hash seed and heap, run Case 2's first two jumps (noise
    on) to the same trace, bit for bit. With proxsuite's AVX-512 build (what it picks on this
    CPU) two such processes went apart in the last bits at the first WBC tick of the second
    jump's landing, on identical inputs, and Case 2's eighth jump then travelled 0.629 or
    0.6545 m (:mod:`kuavo_description.proxqp_portable`)."""
    import os
    import subprocess
    import sys
    from concurrent.futures import ThreadPoolExecutor

    def run(n: int) -> dict:
        env = {**os.environ, "PYTHONHASHSEED": str(n)}
        out = subprocess.run(
            [sys.executable, "-c", TRACE_IN_A_FRESH_PROCESS, str(n)],
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
        assert out.returncode == 0, out.stderr[-2000:]
        return json.loads(out.stdout.strip().splitlines()[-1])

    with ThreadPoolExecutor(2) as pool:
        results = list(pool.map(run, (1, 3, 7)))
    assert {r["build"] for r in results} == {"proxsuite.proxsuite_pywrap"}
    assert len({r["trace"] for r in results}) == 1, results


def test_case1_sweep_smoke(tmp_path):
    """The Monte Carlo command end to end on one draw (the full sweep is ./kuavo case1-sweep)."""
    from kuavo_bringup.case1 import REFERENCE_APEX, draw, main

    d = draw(20.0, seed=0)
    assert d.axis in ("pitch", "roll") and abs(d.sign) == 1.0 and abs(d.onset - REFERENCE_APEX) <= 0.05
    assert draw(20.0, seed=0) == d  # the seed fixes the draw
    assert main(["--seeds", "1", "--magnitudes", "20", "--out", str(tmp_path)]) == 0
    import json

    result = json.loads((tmp_path / "case1.json").read_text())
    assert {r["model"] for r in result["runs"]} == {"cdm", "srbm"}
    assert set(result["success_rate"]) == set(result["recovered_rate"]) == {"cdm", "srbm"}
    for run in result["runs"]:  # landed = recovered (no fall, standing still) within the tilt bound
        assert run["landed"] == (run["recovered"] and run["max_tilt_deg"] < result["landed_tilt_deg"])
    assert (tmp_path / "case1.png").stat().st_size > 1000


def _two_jump_series(tilt=None):
    """A synthetic 4 s series with flights at 1.0–1.3 s and 3.0–3.3 s (CoM v_x 0.4, then 0.9 m/s)."""
    from kuavo_bringup.review import RunSeries

    t = np.arange(0.0, 4.0, 0.002)
    n = t.size
    air = ((t >= 1.0) & (t < 1.3)) | ((t >= 3.0) & (t < 3.3))
    tilt = np.full(n, 10.0) if tilt is None else tilt(t)
    return RunSeries(
        t=t,
        p_W_com=np.c_[t * 0.1, np.zeros(n), np.full(n, 0.6)],
        v_W_com=np.c_[np.where(t < 2.0, 0.4, 0.9), np.zeros((n, 2))],
        base_height=np.full(n, 0.6),
        roll_deg=np.zeros(n),
        pitch_deg=tilt,
        tilt_deg=tilt,
        joints={},
        sole_height=np.where(air, 0.1, 0.0)[:, None].repeat(2, axis=1),
        p_W_feet_x=np.zeros((n, 2)),
        contact=~air[:, None].repeat(2, axis=1),
        v_est=None,
        t_est=None,
        command=None,
    )


def test_review_scores_each_jump_against_its_own_takeoff_target():
    """The node graph sends the second command (1.0 m/s) while the first jump launches (at 0.6 s,
    before its takeoff at 1.0 s): the plans on /planner/reference say which jump is which; the
    command in force at takeoff would charge the first jump with the second's command."""
    import dataclasses

    from kuavo_bringup.review import detect_jumps, summarize

    s = dataclasses.replace(_two_jump_series(), command=np.array([[0.0, 0.5, 0.0], [0.6, 1.0, 0.0]]))
    jumps = detect_jumps(s)
    by_command = summarize(s, jumps)["takeoff_velocity_error_mps"]
    np.testing.assert_allclose(by_command, [0.4 - 1.0, 0.9 - 1.0], atol=1e-12)
    planned = dataclasses.replace(s, plan_targets=np.array([[0.5, 0.5], [2.5, 1.0]]))
    np.testing.assert_allclose(summarize(planned, jumps)["takeoff_velocity_error_mps"], [-0.1, -0.1], atol=1e-12)
    # a plan that starts after a takeoff is not that jump's; no target before the first plan
    late = dataclasses.replace(s, plan_targets=np.array([[2.5, 1.0]]))
    np.testing.assert_allclose(summarize(late, jumps)["takeoff_velocity_error_mps"], [-0.1], atol=1e-12)


def test_review_ends_a_jump_where_the_next_launch_starts():
    """With the supervisor's phases the review's jump window ends at the next launch, as the loop
    counts it: the next launch's lean (here 40°) is not the landing's; without them it is."""
    import dataclasses

    from kuavo_bringup.review import detect_jumps

    s = _two_jump_series(tilt=lambda t: np.where((t >= 2.5) & (t < 3.0), 40.0, 10.0))  # the second launch leans
    without = detect_jumps(s)
    with_phases = detect_jumps(dataclasses.replace(s, launches=np.array([0.3, 2.3])))
    assert [j.peak_tilt_deg for j in without] == [40.0, 10.0] and not without[0].landed
    assert [j.peak_tilt_deg for j in with_phases] == [10.0, 10.0] and with_phases[0].landed


def test_review_takes_launches_from_the_supervisors_phase_topic(tmp_path):
    """A graph bag's /diagnostics carry the nodes' wall-clock stamps; the launches come from
    /supervisor/phase (sim time, one message per tick), here out of log order, as the graph's
    recorder may write them. Without that topic the /diagnostics phases are used (in-process bags)."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from cdm_planner.phase_codec import phase_to_msg
    from cdm_planner.supervisor import PhaseState
    from kuavo_bringup.bag_writer import BagWriter
    from kuavo_bringup.review import launch_starts

    def diagnostics(t_stamp: float, phase: str) -> DiagnosticArray:
        array = DiagnosticArray()
        array.header.stamp = Time(sec=int(t_stamp), nanosec=round((t_stamp % 1) * 1e9))
        status = DiagnosticStatus(name="supervisor_node")
        status.values = [KeyValue(key="phase", value=phase)]
        array.status = [status]
        return array

    ticks = [(0.0, "stance"), (0.5, "launch"), (1.0, "flight"), (1.3, "landing"), (2.5, "launch"), (2.7, "launch")]
    wall = 1.8e9  # the graph's diagnostics stamps
    both, diagnostics_only = tmp_path / "graph", tmp_path / "in_process"
    with BagWriter(both) as bag:
        for t, phase in ticks:
            bag.write("/diagnostics", diagnostics(wall + t, phase), int((wall + t) * 1e9))
        for n, (t, phase) in enumerate(reversed(ticks)):
            state = PhaseState(stamp=t, phase=phase, contact=np.ones(2, bool))
            bag.write("/supervisor/phase", phase_to_msg(state), int((wall + n) * 1e9))
    with BagWriter(diagnostics_only) as bag:
        for t, phase in ticks:
            bag.write("/diagnostics", diagnostics(t, phase), round(t * 1e9))
    np.testing.assert_allclose(launch_starts(both), [0.5, 2.5], atol=1e-9)
    np.testing.assert_allclose(launch_starts(diagnostics_only), [0.5, 2.5], atol=1e-9)


def test_chained_jumps_are_queued_at_the_touchdown_of_the_jump_before_them():
    """:func:`queue_jumps`: a chained jump is planned to start at the previous plan's touchdown,
    its knot-0 feet where that plan's feet land; a jump from standing after it starts ``rest``
    after its end, where it ends; a chained jump cannot come first."""
    import itertools

    from cdm_planner.library import TrajectoryLibrary
    from kuavo_bringup.jump_loop import queue_jumps
    from kuavo_description.model import load_kuavo

    library, q = TrajectoryLibrary.load(), load_kuavo().q_nominal.copy()
    q[0:2] = [0.3, -0.1]
    names = ("forward_1.5", "chained_1.5", "chained_1.5", "forward_1.0")
    jumps, t_end = queue_jumps(library, names, q, 0.5, 0.3)
    assert [name for name, _, _ in jumps] == list(names)
    for (_, before, t_before), (_, chained, t_chained) in itertools.pairwise(jumps[:3]):
        td = before.spec.touchdown_knot
        assert t_chained == t_before + before.t[td]
        np.testing.assert_allclose(chained.rho[0, :, 0:2].mean(axis=0), before.rho[td, :, 0:2].mean(axis=0), atol=1e-12)
    (_, last_chained, t_last_chained), (_, standing, t_standing) = jumps[2], jumps[3]
    assert t_standing == t_last_chained + last_chained.t[-1] + 0.3
    np.testing.assert_allclose(standing.q[0, 0:2], last_chained.q[-1, 0:2], atol=1e-12)
    assert t_end == t_standing + standing.t[-1] + 0.3
    with pytest.raises(ValueError, match="must follow a jump"):
        queue_jumps(library, ("chained_1.0",), q, 0.5, 0.3)


def test_the_planners_real_time_chaining_places_library_entries_as_the_in_process_loop_does():
    """``OnlinePlanner.library_chained`` (the planner node's real-time chaining, in the jump frame
    of the run's first jump, placed with its placement) against :func:`queue_jumps` (the
    in-process loop's chained library entries, placed in the world one after another)."""
    from cdm_planner.library import TrajectoryLibrary
    from cdm_planner.online import OnlinePlanner, place_in_world
    from kuavo_bringup.jump_loop import placement, queue_jumps
    from kuavo_description.model import load_kuavo

    library, q = TrajectoryLibrary.load(), load_kuavo().q_nominal.copy()
    q[0:2] = [0.3, -0.1]
    yaw = 0.4
    q[3:7] = [0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)]
    names = ("forward_1.0", "chained_1.0", "chained_1.0", "chained_1.5", "chained_1.5")
    queued, _ = queue_jumps(library, names, q, 0.5, 0.3)
    online = OnlinePlanner(library)
    first = library.trajectory("forward_1.0")
    where = placement(first, q)
    run = [first]
    for v in (1.0, 1.0, 1.5, 1.5):
        run.append(online.library_chained(v, run[-1]))
    assert [tr.spec.name for tr in run] == list(names)
    for (_, expected, _), tr in zip(queued, run, strict=True):
        placed = place_in_world(tr, *where)
        np.testing.assert_allclose(placed.q, expected.q, atol=1e-9)
        np.testing.assert_allclose(placed.rho, expected.rho, atol=1e-9)
        np.testing.assert_allclose(placed.f, expected.f, atol=1e-9)


def test_review_leaves_out_a_chained_launch_so_the_landing_runs_to_the_next_takeoff(tmp_path):
    """A chained jump's launch starts straight from the flight before it (the supervisor skips the
    landing): that launch is the previous jump's landing, so it does not end that jump's window."""
    from builtin_interfaces.msg import Time
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    from kuavo_bringup.bag_writer import BagWriter
    from kuavo_bringup.review import launch_starts

    ticks = [(0.0, "stance"), (0.5, "launch"), (1.0, "flight"), (1.3, "launch"), (1.6, "flight"), (1.9, "landing")]
    ticks += [(3.0, "stance"), (3.5, "launch")]
    with BagWriter(tmp_path / "bag") as bag:
        for t, phase in ticks:
            array = DiagnosticArray()
            array.header.stamp = Time(sec=int(t), nanosec=round((t % 1) * 1e9))
            status = DiagnosticStatus(name="supervisor")
            status.values = [KeyValue(key="phase", value=phase)]
            array.status = [status]
            bag.write("/diagnostics", array, round(t * 1e9))
    np.testing.assert_allclose(launch_starts(tmp_path / "bag"), [0.5, 3.5], atol=1e-9)


def test_review_ends_a_chained_landing_at_the_next_takeoff_and_its_cycle_at_the_next_touchdown():
    """A jump whose landing is the next (chained) jump's launch: its tilt and feet-down window runs
    to the next takeoff, with both feet down at some tick of that stance (here the left foot lifts
    20 ms before the takeoff), and its distance to the chained launch, as the loop counts it."""
    import dataclasses

    from kuavo_bringup.review import detect_jumps

    s = _two_jump_series()
    contact = s.contact.copy()
    contact[(s.t >= 2.98) & (s.t < 3.0), 0] = False
    s = dataclasses.replace(s, contact=contact, launches=np.array([0.3]), chained_launches=np.array([1.306]))
    first = detect_jumps(s)[0]
    assert first.landed
    k_start, k_end = 0, np.searchsorted(s.t, 1.306)  # from 1 s before its takeoff (the review's launch)
    assert first.distance == pytest.approx(s.p_W_com[k_end - 1, 0] - s.p_W_com[k_start, 0], abs=1e-12)
    unchained = detect_jumps(dataclasses.replace(s, chained_launches=None))[0]
    assert not unchained.landed  # the tick before the next takeoff has one foot up


def _launch_creep(monkeypatch, sim_overrides: dict) -> tuple[float, float]:
    """The 0.2 m in-place jump (noise off): the soles' tangential contact speed [m/s], MuJoCo's
    friction rows' ``efc_vel``, mean and largest over the launch's last 30 ms with both feet down."""
    from kuavo_sim_bridge.simulation import KuavoSim

    speed = {}
    step = KuavoSim.step

    def logged(self, tau):
        out = step(self, tau)
        d, soles = self.data, set().union(*self._foot_geoms.values())
        contacts = [d.contact[i] for i in range(d.ncon)]
        tangential = [
            np.linalg.norm(d.efc_vel[c.efc_address + 1 : c.efc_address + 3]) for c in contacts if c.geom2 in soles
        ]
        speed[round(d.time, 6)] = max(tangential, default=np.nan)
        return out

    monkeypatch.setattr(KuavoSim, "step", logged)
    trace = run_jumps(JumpScenario(jumps=("in_place_0.2",), rest=0.1, sim_overrides=sim_overrides))
    monkeypatch.undo()
    takeoff = trace.jumps[0].takeoff
    window = (trace.t > takeoff - 0.03) & (trace.t < takeoff) & trace.contact.all(axis=1)
    assert window.sum() >= 10
    v = np.array([speed[round(t, 6)] for t in trace.t[window]])
    return float(v.mean()), float(v.max())


def test_the_soles_creep_in_the_launch_unless_their_friction_is_stiff(monkeypatch):
    """MuJoCo holds a contact's friction rows at J·qacc = −b·v (b = 2 / (d_max · timeconst)),
    without the contact point's velocity-product acceleration J̇q̇, so a sole creeps at about
    J̇q̇ / b while the legs extend fast: in this launch J̇q̇ is ≈ 14 m/s² along the floor. On the
    default 0.02 s (MuJoCo's, the one the loop is tuned on) measured 0.13 m/s mean and 0.20 m/s
    at most; with the pairs' friction at 0.002 s (``sole_friction_timeconst``) 0.016 and
    0.026 m/s (docs/closed_loop.md)."""
    soft_mean, _ = _launch_creep(monkeypatch, {})
    stiff_mean, stiff_max = _launch_creep(monkeypatch, {"sole_friction_timeconst": 0.002})
    assert stiff_mean < 0.025 and stiff_max < 0.04, (stiff_mean, stiff_max)
    assert soft_mean > 0.08 and soft_mean > 4 * stiff_mean, (soft_mean, stiff_mean)


def test_the_traces_angular_momentum_is_pinocchios_centroidal_momentum():
    """``JumpTrace.k_W`` comes from MuJoCo's ``subtree_angmom`` of the floating base; Pinocchio's
    ``computeCentroidalMomentum`` on the same state (random joints and velocities) is the oracle."""
    import mujoco
    import pinocchio as pin

    from kuavo_bringup.jump_loop import angular_momentum_W
    from kuavo_sim_bridge.config import NoiseConfig, SimConfig
    from kuavo_sim_bridge.simulation import KuavoSim

    sim = KuavoSim(SimConfig(noise=NoiseConfig(enabled=False)))
    kuavo, d, rng = sim.kuavo, sim.data, np.random.default_rng(3)
    data = kuavo.pin_model.createData()
    for _ in range(5):
        d.qpos[7:] += rng.normal(scale=0.2, size=sim.model.nq - 7)
        d.qvel[:] = rng.normal(scale=2.0, size=sim.model.nv)
        mujoco.mj_forward(sim.model, d)
        q, v = kuavo.pin_q_from_mj(d.qpos), kuavo.pin_v_from_mj(d.qpos, d.qvel)
        expected = pin.computeCentroidalMomentum(kuavo.pin_model, data, q, v).angular
        assert np.linalg.norm(expected) > 0.1
        np.testing.assert_allclose(angular_momentum_W(sim), expected, atol=1e-9)
