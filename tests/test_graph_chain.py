"""Continuous jumping through the node graph: /cmd_jump during a jump chains to its landing.

planner_node with ``chain_jumps``: 0.5 m/s from standing, then 0.5 and 1.0 m/s, each
commanded while the jump before it executes (lockstep, sensor noise on, seed 0). Asserted:
the later plans are chained re-solves that start at the planned touchdown of the plan before
them; the supervisor starts each at the measured touchdown; all three land without a stop
between them; and the in-process loop given the same plans gives the same trace. And the same
of a library directory's 25 ms jumps, kept jumping from its chained entries (``--library``).
"""

import itertools
import json

import numpy as np
import pytest
from test_graph_wbc import last_diagnostics
from test_paper_cases import plan_cycle_distance

from kuavo_bringup.graph_compare import plans_from_bag, run_in_process_twin
from kuavo_bringup.jump_loop import JumpScenario
from kuavo_bringup.review import launches_by_kind, review
from kuavo_bringup.ros_scenarios import JumpGraphScenario, run_jump_graph

pytestmark = [pytest.mark.ros, pytest.mark.slow]

SCENARIO = JumpGraphScenario(velocities=(0.5, 0.5, 1.0), chain=True, noise=True, seed=0)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return run_jump_graph(SCENARIO, tmp_path_factory.mktemp("chain_graph"))


def test_later_commands_are_chained_to_the_touchdown_before(run):
    assert run.exit_codes == {n: 0 for n in run.exit_codes}, run.output
    assert not run.sim_summary["fallen"] and run.sim_summary["timeouts"] == 0, run.sim_summary
    plans = plans_from_bag(run.bag)
    assert [name for name, _, _ in plans] == ["forward_0.500", "chained_0.500", "chained_1.000"]
    assert plans[0][1].spec.start_from is None
    for (name_before, before, t_before), (_, plan, t_start) in itertools.pairwise(plans):
        assert plan.spec.start_from == name_before
        assert t_start == pytest.approx(t_before + before.t[before.spec.touchdown_knot], abs=1e-9)
        # knot 0 is the plan before's touchdown knot, placed in the world the same way
        k = before.spec.touchdown_knot
        np.testing.assert_allclose(plan.q[0], before.q[k], atol=1e-9)
        np.testing.assert_allclose(plan.rho[0], before.rho[k], atol=1e-9)
    planner = last_diagnostics(run.bag, "planner_node")
    assert planner["chain_fallbacks"] == "0" and planner["published"] == "3", planner


def test_the_run_lasts_until_the_last_plan_ends_and_its_rest(run):
    """The scenario's duration counts each chained jump from the planned touchdown it follows
    (the library's schedules); the planner's own start times say the same."""
    *_, (_, last, t_last) = plans_from_bag(run.bag)
    assert SCENARIO.duration == pytest.approx(t_last + last.t[-1] + SCENARIO.rest, abs=1e-9)
    assert SCENARIO.duration < SCENARIO.start + 3 * SCENARIO.horizon  # shorter than back to back


def test_the_supervisor_starts_each_at_the_measured_touchdown(run, tmp_path):
    (bag,) = review(run.bag, tmp_path, quiet=True).values()
    jumps = bag["jumps"]
    print("\n" + json.dumps(jumps))
    assert len(jumps) == 3 and all(j["landed"] for j in jumps), jumps
    assert not bag["fallen"] and bag["standing_still_at_end"]
    standing, chained = launches_by_kind(run.bag)
    np.testing.assert_allclose(standing, [0.5], atol=0.002)
    # A chained launch is the touchdown of the jump before it, not a stop and a new start: the
    # supervisor's phase turns to it once the first tick in contact (the touchdown, as the
    # review finds it) has held for its debounce (6 ms).
    delay = np.asarray(chained) - [j["touchdown"] for j in jumps[:2]]
    assert np.all((delay >= 0.0) & (delay <= 0.006 + 0.002 + 1e-9)), delay
    plans = [plan for _, plan, _ in plans_from_bag(run.bag)]
    planned = [plan_cycle_distance(plan, chained_next=n < 2) for n, plan in enumerate(plans)]
    print(f"planned distances {np.round(planned, 3)}")
    assert all(j["distance"] > 0.8 * d for j, d in zip(jumps, planned, strict=True)), (jumps, planned)


def test_the_in_process_loop_on_the_same_plans_lands_the_same_way(run, tmp_path):
    """The same trace tick by tick, through both chained handovers. Until ik_node kept the plan
    of the jump it lands from for a chained jump's first ticks (as the loop does), it held
    the posture there instead, and the two differed from the first handover on (takeoffs and
    touchdowns within 12 ms, distances within 6 mm)."""
    result = run_in_process_twin(run.bag, tmp_path / "in_process", JumpScenario(rest=0.8, noise=True, seed=0))
    print("\n" + json.dumps(result.to_dict()["windows"]))
    for name, window in result.windows.items():
        assert window.com == 0.0 and window.joints == 0.0, (name, window)
    assert result.first_difference is None, result.first_difference
    assert len(result.graph) == len(result.in_process) == 3
    for g, p in zip(result.graph, result.in_process, strict=True):
        assert g["landed"] and p["landed"]
        assert g["takeoff"] == p["takeoff"] and g["touchdown"] == p["touchdown"], (g, p)


@pytest.fixture(scope="module")
def run_25ms(library_25ms, tmp_path_factory):
    """1.5 m/s from standing, then 2.0, 2.0, 1.5 and 1.0 m/s kept jumping from the library's
    chained entries, in a library directory holding the 25 ms jumps, with the IK and MPC
    settings of ``scenarios/case2_continuous_25ms.yaml``."""
    from kuavo_bringup.scenarios import load_scenario

    loop = load_scenario("case2_continuous_25ms").scenario
    scenario = JumpGraphScenario(
        velocities=(1.5, 2.0, 2.0, 1.5, 1.0),
        keep=True,
        chained_plans="library",
        library=str(library_25ms.directory),
        noise=True,
        seed=0,
        cmik_overrides=loop.cmik_overrides,
        mpc_overrides=loop.mpc_overrides,
    )
    return loop, run_jump_graph(scenario, tmp_path_factory.mktemp("chain_25ms_graph"))


def test_a_library_directory_s_25_ms_jumps_chain_through_the_graph_as_in_process(run_25ms, tmp_path):
    """``./kuavo graph --library DIR``: the planner takes the directory's chained entries, the
    25 ms ones where they tie with a 50 ms one (``chained_2.0_25ms`` and ``chained_2.0`` both
    start from ``forward_1.5``), and then, by start speed, the 25 ms relaunch and step down: the
    chain ``case2_continuous_25ms`` names. ik_node and mpc_node take the scenario's overrides
    as parameters, and the in-process loop on the graph's plans with the same overrides gives
    the same trace bit for bit. Measured (seed 0): no fall, the first 2.0 m/s jump at 36.5°
    (the README's open point; 43.8° with the 25 ms plans on the joints' range, seeded with
    ``forward_2.0``), the others landing at 14.2–24.9°."""
    loop, run = run_25ms
    assert run.exit_codes == {n: 0 for n in run.exit_codes}, run.output
    assert not run.sim_summary["fallen"] and run.sim_summary["timeouts"] == 0, run.sim_summary
    plans = plans_from_bag(run.bag)
    names = [name for name, _, _ in plans]
    assert names == [
        "forward_1.500",
        "chained_2.0_25ms",
        "chained_2.0_after_2.0_25ms",
        "chained_1.5_after_2.0_25ms",
        "chained_1.0",
    ]
    assert [plan.spec.dt for _, plan, _ in plans] == [0.05, 0.025, 0.025, 0.025, 0.05]
    twin = JumpScenario(
        rest=0.8, noise=True, seed=0, cmik_overrides=loop.cmik_overrides, mpc_overrides=loop.mpc_overrides
    )
    result = run_in_process_twin(run.bag, tmp_path / "in_process", twin)
    print("\n" + json.dumps(result.to_dict()["windows"]))
    for name, window in result.windows.items():
        assert window.com == 0.0 and window.joints == 0.0, (name, window)
    assert result.first_difference is None, result.first_difference
    print(json.dumps([(j["landed"], round(j["peak_tilt_deg"], 1)) for j in result.graph]))
    landed = [j["landed"] for j in result.graph]
    assert landed == [j["landed"] for j in result.in_process]
    assert len(landed) == 5 and landed[2:] == [True, True, True], result.graph
