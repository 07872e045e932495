"""ik_node's lockstep plan selection (momentum_ik.lockstep_plans), without ROS.

Stamps in ns; the MPC every 10 ms, control every 2 ms. The plans are stand-ins with only the
state stamp, which is all the rule reads.
"""

from types import SimpleNamespace

import numpy as np
import pytest

from cdm_planner.supervisor import PhaseState
from momentum_ik.lockstep_plans import LockstepPlans

MS = 1_000_000


def plan(t_ms: int):
    return SimpleNamespace(state_stamp=t_ms * 1e-3)


def phase(t_ms: int, jump_id: int, active_since_ms: float = np.nan) -> PhaseState:
    name = "launch" if jump_id else "stance"
    return PhaseState(t_ms * 1e-3, name, np.ones(2, bool), jump_id=jump_id, active_since=active_since_ms * 1e-3)


def test_unsupervised_waits_for_the_wanted_plan_and_takes_the_newest_when_it_will_not_come():
    plans = LockstepPlans(mpc_period=0.01, plan_delay=0.0, supervised=False)
    assert plans.select(4 * MS) == (None, True)  # nothing published yet: hold, do not wait
    plans.add(plan(0))
    assert plans.select(4 * MS)[0].state_stamp == 0.0
    got, ready = plans.select(12 * MS)  # wants the 10 ms plan, which may still come
    assert got is None and not ready
    got, ready = plans.select(12 * MS, late=True)  # waited long enough: the newest before it
    assert ready and got.state_stamp == 0.0 and plans.late == 1
    plans.add(plan(20))  # the MPC skipped 10 ms: the tick at 12 ms no longer waits
    got, ready = plans.select(12 * MS)
    assert ready and got.state_stamp == 0.0 and plans.late == 1


def test_plan_delay_shifts_the_wanted_mpc_tick():
    plans = LockstepPlans(mpc_period=0.01, plan_delay=0.01, supervised=False)
    assert plans.wanted(12 * MS) == 0 and plans.wanted(20 * MS) == 10 * MS and plans.wanted(19 * MS) == 0
    plans = LockstepPlans(mpc_period=0.01, plan_delay=0.0, supervised=False)
    assert plans.wanted(20 * MS) == 20 * MS and plans.wanted(29 * MS) == 20 * MS


def test_supervised_standing_awaits_no_plan():
    plans = LockstepPlans(0.01, 0.0, supervised=True)
    plans.add(plan(1500))
    assert plans.select(1504 * MS, phase(1504, jump_id=0)) == (None, True)
    assert plans.select(1504 * MS, None) == (None, True)  # no phase: treated as standing


def test_a_jump_from_standing_does_not_use_a_plan_from_before_it():
    plans = LockstepPlans(0.01, 0.0, supervised=True)
    plans.add(plan(1500))  # an earlier jump's last plan
    plans.advance(phase(1502, jump_id=0))  # standing in between
    assert plans.select(1504 * MS, phase(1504, jump_id=2, active_since_ms=1504)) == (None, True)
    plans.advance(phase(1504, jump_id=2, active_since_ms=1504))
    got, ready = plans.select(1510 * MS, phase(1510, jump_id=2, active_since_ms=1504))
    assert got is None and not ready  # its first MPC tick: wait for that plan
    plans.add(plan(1510))
    assert plans.select(1510 * MS, phase(1510, jump_id=2, active_since_ms=1504))[0].state_stamp == pytest.approx(1.51)


def test_a_chained_jump_keeps_the_plan_of_the_jump_it_lands_from_until_its_first_mpc_tick():
    """The in-process loop's behaviour (run_jumps keeps its last MpcPlan while a jump is
    current); before 12-24's fix the node held the posture for these ticks instead."""
    plans = LockstepPlans(0.01, 0.0, supervised=True)
    plans.add(plan(1500))
    plans.advance(phase(1502, jump_id=1, active_since_ms=500))  # jump 1, current since 0.5 s
    for t in (1504, 1506, 1508):  # jump 2 chained at its touchdown + the debounce
        got, ready = plans.select(t * MS, phase(t, jump_id=2, active_since_ms=1504))
        assert ready and got.state_stamp == pytest.approx(1.5), t
        plans.advance(phase(t, jump_id=2, active_since_ms=1504))
    got, ready = plans.select(1510 * MS, phase(1510, jump_id=2, active_since_ms=1504))
    assert got is None and not ready  # jump 2's own first plan is awaited at its MPC tick


def test_old_plans_are_dropped_and_bad_periods_rejected():
    plans = LockstepPlans(0.01, 0.0, supervised=False, max_plans=3)
    for t in range(0, 50, 10):
        plans.add(plan(t))
    assert sorted(plans.plans) == [20 * MS, 30 * MS, 40 * MS]
    with pytest.raises(ValueError):
        LockstepPlans(0.0, 0.0, supervised=False)
    with pytest.raises(ValueError):
        LockstepPlans(0.01, -0.001, supervised=False)
