"""The jump supervisor's phases on measured contact, and the /supervisor/phase codec."""

import math

import numpy as np
import pytest

from cdm_planner import phase_codec
from cdm_planner.library import TrajectoryLibrary
from cdm_planner.reference_codec import ReferenceRejected
from cdm_planner.supervisor import JumpSupervisor, PhaseState

DT = 0.002
BOTH, NONE, LEFT = np.array([True, True]), np.array([False, False]), np.array([True, False])


@pytest.fixture(scope="module")
def plan():
    return TrajectoryLibrary.load().trajectory("in_place")


def timeline(plan, t_start):
    flight = np.flatnonzero(~plan.stance)
    return t_start + plan.t[flight[0] - 1], t_start + plan.t[flight[-1] + 1]  # planned takeoff, touchdown


def on_grid(t):
    """The control tick at or after t (contact changes happen on ticks)."""
    return math.ceil(t / DT - 1e-9) * DT


def run(supervisor, contact_at, t_end):
    states = []
    for k in range(round(t_end / DT) + 1):
        t = k * DT
        contact = contact_at(t + 1e-9)  # on a tick, the contact of that tick
        supervisor.update(t, contact)
        states.append(supervisor.state(t, contact))
    return states


def test_phases_follow_measured_contact_and_retime_the_plan(plan):
    t_start = 0.5
    takeoff, touchdown = timeline(plan, t_start)
    measured_takeoff, measured_touchdown = on_grid(takeoff - 0.02), on_grid(touchdown + 0.03)  # early, late

    def contact(t):
        if t < measured_takeoff:
            return BOTH
        if t < measured_touchdown:
            return NONE
        if t < measured_touchdown + 0.02:
            return LEFT  # the right foot comes down 20 ms later
        if measured_touchdown + 0.05 <= t < measured_touchdown + 0.054:
            return LEFT  # and bounces off for 4 ms
        return BOTH

    supervisor = JumpSupervisor([("in_place", plan, t_start)])
    states = run(supervisor, contact, t_start + plan.t[-1] + 0.1)
    by_time = {round(s.stamp / DT): s for s in states}

    def at(t):
        return by_time[round(t / DT)]

    assert at(0.4).phase == "stance" and not at(0.4).active
    assert at(0.5).phase == "launch" and at(0.5).jump_id == 1 and at(0.5).active_since == 0.5
    record = supervisor.records[0]
    # takeoff at the first tick without contact, decided after the 6 ms debounce; the plan
    # re-timed to the first tick (the phase switches at the debounce's end)
    debounce = supervisor.debounce
    assert record.takeoff == pytest.approx(measured_takeoff, abs=1e-9)
    assert at(record.takeoff + debounce - DT).phase == "launch"
    flight = at(record.takeoff + debounce)
    assert flight.phase == "flight" and flight.shift == pytest.approx(record.takeoff - takeoff, abs=1e-9)
    assert record.touchdown == pytest.approx(measured_touchdown, abs=1e-9)
    assert at(record.touchdown + debounce - DT).phase == "flight"
    landing = at(record.touchdown + debounce)
    assert landing.phase == "landing" and landing.shift == pytest.approx(record.touchdown - touchdown, abs=1e-9)
    np.testing.assert_array_equal(at(record.takeoff + 0.02).stance_feet, NONE)
    # in landing: the left foot is a stance foot, the right one once it came down, and it stays one
    # through its bounce (measured contact says otherwise for 4 ms)
    np.testing.assert_array_equal(landing.stance_feet, LEFT)
    bounce = at(measured_touchdown + 0.052)
    np.testing.assert_array_equal(bounce.contact, LEFT)
    np.testing.assert_array_equal(bounce.stance_feet, BOTH)
    end = t_start + landing.shift + plan.t[-1]
    assert at(end - DT).phase == "landing" and at(end + DT).phase == "stance" and not at(end + DT).active
    assert len(supervisor.records) == 1


def test_a_flicker_shorter_than_the_debounce_is_no_takeoff(plan):
    takeoff, _ = timeline(plan, 0.5)

    def contact(t):
        return NONE if takeoff - 0.01 <= t < takeoff - 0.006 else BOTH  # 4 ms without contact

    supervisor = JumpSupervisor([("in_place", plan, 0.5)])
    states = run(supervisor, contact, takeoff + 0.1)
    assert all(s.phase == "launch" for s in states if s.stamp >= 0.5)


def test_jumps_queue_in_order_and_ids_are_unique(plan):
    supervisor = JumpSupervisor()
    first = supervisor.add("in_place", plan, 0.5)
    second = supervisor.add("in_place", plan, 3.0, jump_id=7)
    third = supervisor.add("in_place", plan, 5.0)
    assert (first.jump_id, second.jump_id, third.jump_id) == (1, 7, 8)
    assert supervisor.knows(7) and not supervisor.knows(2)
    with pytest.raises(ValueError, match="finite"):
        supervisor.add("in_place", plan, math.nan)
    with pytest.raises(ValueError, match="positive"):
        supervisor.add("in_place", plan, 1.0, jump_id=0)


def chained(plan):
    """``plan`` as a chained jump (its spec starts from in_place's touchdown)."""
    import dataclasses

    spec = dataclasses.replace(plan.spec, name="chained", apex_rise=None, start_from="in_place")
    return dataclasses.replace(plan, spec=spec)


def test_a_chained_jump_starts_at_the_measured_touchdown_of_the_jump_before_it(plan):
    chained_plan = chained(plan)
    takeoff, touchdown = timeline(plan, 0.5)
    measured_touchdown = on_grid(touchdown + 0.03)  # late
    second_takeoff = on_grid(measured_touchdown + plan.t[plan.spec.takeoff_knot])

    def contact(t):  # the first flight, the chained jump's stance, its flight, its landing
        airborne = on_grid(takeoff) <= t < measured_touchdown or second_takeoff <= t < second_takeoff + 0.4
        return NONE if airborne else BOTH

    supervisor = JumpSupervisor([("in_place", plan, 0.5)])
    queued = supervisor.add("chained", chained_plan, touchdown)
    assert queued.at_touchdown
    states = run(supervisor, contact, second_takeoff + 0.3)
    first, second = supervisor.records
    assert first.touchdown == pytest.approx(measured_touchdown, abs=1e-9)
    # the chained jump became current when the touchdown was decided (the debounce's end), in its
    # launch, its plan clock from the touchdown's first tick
    assert second.name == "chained" and second.t_start == first.touchdown
    by_time = {round(s.stamp / DT): s for s in states}
    decided = first.touchdown + supervisor.debounce
    at_touchdown = by_time[round(decided / DT)]
    assert at_touchdown.phase == "launch" and at_touchdown.jump_id == 2 and at_touchdown.shift == 0.0
    assert at_touchdown.t_start == first.touchdown
    assert at_touchdown.active_since == pytest.approx(decided, abs=1e-9)
    np.testing.assert_array_equal(at_touchdown.stance_feet, BOTH)
    assert by_time[round((decided - DT) / DT)].phase == "flight"
    assert second.takeoff is not None and second.takeoff >= second_takeoff


def test_a_chained_jump_needs_a_jump_before_it_and_never_starts_from_standing(plan):
    chained_plan = chained(plan)
    with pytest.raises(ValueError, match="no jump before it"):
        JumpSupervisor().add("chained", chained_plan, 1.0)
    supervisor = JumpSupervisor([("in_place", plan, 0.5)])
    run(supervisor, lambda t: BOTH, 0.6)  # the jump never takes off: still in its launch
    supervisor.add("chained", chained_plan, 1.0)
    supervisor.current = None  # as if it had ended without a touchdown
    supervisor.phase = "stance"
    states = run(supervisor, lambda t: BOTH, 2.0)
    assert [d.name for d in supervisor.dropped] == ["chained"] and len(supervisor.records) == 1
    assert all(not s.active for s in states)


def test_phase_codec_round_trip_is_exact():
    state = PhaseState(
        stamp=1.234,
        phase="landing",
        contact=np.array([True, False]),
        jump_id=3,
        jumps=2,
        t_start=0.1 + 0.2,
        shift=-0.018000000000000002,
        active_since=0.3,
        touchdown=1.2,
        stance_feet=np.array([True, True]),
    )
    stamp, back = phase_codec.msg_to_phase(phase_codec.phase_to_msg(state))
    assert stamp == 1_234_000_000 and back.stamp == 1.234
    for name in ("phase", "jump_id", "jumps", "t_start", "shift", "active_since", "touchdown"):
        assert getattr(back, name) == getattr(state, name), name
    np.testing.assert_array_equal(back.contact, state.contact)
    np.testing.assert_array_equal(back.stance_feet, state.stance_feet)
    # no current jump: the times are nan and survive as nan
    _, idle = phase_codec.msg_to_phase(phase_codec.phase_to_msg(PhaseState(2.0, "stance", np.array([True, True]))))
    assert not idle.active and math.isnan(idle.t_start) and math.isnan(idle.touchdown)


def test_phase_codec_rejects_malformed_messages():
    good = phase_codec.phase_to_msg(PhaseState(1.0, "launch", np.array([True, True]), jump_id=1))
    wrong_kind = phase_codec.phase_to_msg(PhaseState(1.0, "launch", np.array([True, True])))
    wrong_kind.layout.dim[0].label = wrong_kind.layout.dim[0].label.replace("kind=supervisor_phase", "kind=other")
    with pytest.raises(ReferenceRejected, match="kind"):
        phase_codec.msg_to_phase(wrong_kind)
    bad_phase = phase_codec.phase_to_msg(PhaseState(1.0, "launch", np.array([True, True])))
    bad_phase.layout.dim[0].label = bad_phase.layout.dim[0].label.replace("phase=launch", "phase=jumping")
    with pytest.raises(ReferenceRejected, match="phase"):
        phase_codec.msg_to_phase(bad_phase)
    phase_codec.msg_to_phase(good)
