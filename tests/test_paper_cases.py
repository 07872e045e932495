"""The paper's cases (Sec. IV) end to end in the in-process loop, from ``scenarios/*.yaml``.

"Landed" (:class:`~kuavo_bringup.jump_loop.JumpRecord`): touched down and not fallen before
the next jump starts (the run's fall detection: torso tilt over 60°, base below 0.30 m).
The tests add what the issue asks of a landing: feet back on the ground, the torso within
a stated tilt, and the robot standing still afterwards.

Case 3 passes. Cases 1 and 2 do not yet: they are strict ``xfail`` tests of the paper's
claim, so the day they pass the suite says so (README, "The paper's cases").
"""

import pytest

from kuavo_bringup.jump_loop import run_jumps, standing_still
from kuavo_bringup.outcome import LANDED_TILT
from kuavo_bringup.scenarios import load_scenario

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def case3():
    return run_jumps(load_scenario("case3").scenario)


def test_case3_three_noisy_in_place_jumps_all_land(case3):
    """Fig. 8: three consecutive in-place jumps with sensor noise on (seed 0)."""
    assert len(case3.jumps) == 3 and not case3.fallen
    for jump in case3.jumps:
        assert jump.landed and jump.takeoff is not None and jump.touchdown is not None
        assert (
            jump.com_apex - jump.com_height_before > 0.07
        )  # CoM rise, measured 0.086–0.097 m over seeds 0–11 (plan 0.101 m)
        assert jump.foot_clearance > 0.05  # measured 0.112–0.118 m (seed 0)
        assert abs(jump.distance) < 0.05  # in place (measured −0.028 to −0.037 m, seed 0)
    assert case3.tilt_deg.max() < 25.0  # measured 14–19° over seeds 0–11 (21–24° before the level-torso plans)
    assert standing_still(case3)


@pytest.fixture(scope="module")
def case1():
    return run_jumps(load_scenario("case1").scenario)


def test_case1_cdm_recovers_from_the_apex_torque(case1):
    """Fig. 5's draw (pitch +20 N·m for 0.1 s at the apex): down, up and standing still (it fell
    0.9 s after touchdown before the IK followed the measured configuration in landing)."""
    assert case1.jumps[0].landed and not case1.fallen and standing_still(case1)


@pytest.mark.xfail(
    strict=True,
    reason="Case 1's draw (pitch +20 N·m at the apex) touches down at 35° and peaks at 37° (bound 30°; README)",
)
def test_case1_cdm_lands_the_apex_torque(case1):
    assert case1.jumps[0].landed and not case1.fallen and standing_still(case1)
    assert case1.tilt_deg.max() < LANDED_TILT


@pytest.mark.xfail(
    strict=True, reason="Case 2: the fourth forward jump, the first at 1.0 m/s, falls (README, 'The paper's cases')"
)
def test_case2_ten_forward_jumps_without_a_fall():
    trace = run_jumps(load_scenario("case2").scenario)
    assert len(trace.jumps) == 10 and all(j.landed for j in trace.jumps) and not trace.fallen
