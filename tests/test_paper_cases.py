"""The paper's cases (Sec. IV) end to end in the in-process loop, from ``scenarios/*.yaml``.

"Landed" (:class:`~kuavo_bringup.jump_loop.JumpRecord`): touched down and not fallen before
the next jump starts (the run's fall detection: torso tilt over 60°, base below 0.30 m).
The tests add what the issue asks of a landing: feet back on the ground, the torso within
a stated tilt, and the robot standing still afterwards.

Cases 3 and 1 pass. Case 2 does not yet: its ten jumps are a strict ``xfail`` test of the
paper's claim, so the day it passes the suite says so (README, "The paper's cases"); its first
eight jumps (0.5, 1.0 and 1.5 m/s) are a test of their own.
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
        assert abs(jump.distance) < 0.05  # in place (measured −0.004 to −0.012 m, seed 0)
    assert case3.tilt_deg.max() < 25.0  # measured 13–14° over seeds 0–3 (21–24° before the level-torso plans)
    assert standing_still(case3)


@pytest.fixture(scope="module")
def case1():
    return run_jumps(load_scenario("case1").scenario)


def test_case1_cdm_recovers_from_the_apex_torque(case1):
    """Fig. 5's draw (pitch +20 N·m for 0.1 s at the apex): down, up and standing still (it fell
    0.9 s after touchdown before the IK followed the measured configuration in landing)."""
    assert case1.jumps[0].landed and not case1.fallen and standing_still(case1)


def test_case1_cdm_lands_the_apex_torque(case1):
    """The same draw within the landing bound: measured peak tilt 24.5° (37° before the
    WBC followed the MPC's forces in the launch and the landing and the feet in flight)."""
    assert case1.jumps[0].landed and not case1.fallen and standing_still(case1)
    assert case1.tilt_deg.max() < LANDED_TILT


@pytest.fixture(scope="module")
def case2():
    return run_jumps(load_scenario("case2").scenario)


def test_case2_lands_the_jumps_up_to_1_5_m_per_s(case2):
    """Fig. 7's sequence (noise on, seed 0): the three jumps at 0.5 m/s, three at 1.0 and two at
    1.5 land (before the force-led WBC the first at 1.0 m/s fell)."""
    from cdm_planner.library import TrajectoryLibrary

    library = TrajectoryLibrary.load()
    commands = load_scenario("case2").scenario.jumps[:8]
    assert commands == ("forward_0.5",) * 3 + ("forward_1.0",) * 3 + ("forward_1.5",) * 2
    assert len(case2.jumps) >= 9
    for jump, name in zip(case2.jumps[:8], commands, strict=True):
        plan = library.trajectory(name)
        assert jump.landed, name
        # measured 0.23–0.24 / 0.44 / 0.63–0.64 m of the plans' 0.246 / 0.495 / 0.746 m
        assert jump.distance > 0.75 * (plan.r[-1, 0] - plan.r[0, 0]), (name, jump.distance)


@pytest.mark.xfail(
    strict=True,
    reason="Case 2: the ninth jump, the first at 2.0 m/s, falls (its plan pitches the torso ±52°; README)",
)
def test_case2_ten_forward_jumps_without_a_fall(case2):
    assert len(case2.jumps) == 10 and all(j.landed for j in case2.jumps) and not case2.fallen
