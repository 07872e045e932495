"""Run-time planning: command validation, warm starts from the library, placement in the world."""

import dataclasses
import math

import numpy as np
import pinocchio as pin
import pytest

from cdm_planner.kinodynamic import PlannerConfig, PlanningFailed
from cdm_planner.library import TrajectoryLibrary, source_library_dir
from cdm_planner.online import CommandRejected, OnlinePlanner, place_in_world, validate_command
from cdm_planner.verification import verify


@pytest.fixture(scope="module")
def online():
    return OnlinePlanner(TrajectoryLibrary.load(source_library_dir()))


@pytest.mark.parametrize(
    ("vx", "vy", "match"),
    [
        (float("nan"), 0.0, "non-finite"),
        (1.0, float("inf"), "non-finite"),
        (-0.5, 0.0, "outside the supported range"),
        (2.5, 0.0, r"\[0, 2.0\]"),
        (1.0, 0.3, "sideways"),
    ],
)
def test_bad_commands_are_rejected_with_the_reason(vx, vy, match):
    with pytest.raises(CommandRejected, match=match):
        validate_command(vx, vy)


def test_command_picks_the_jump(online):
    assert online.spec_for(0.0).apex_rise is not None  # in place
    spec = online.spec_for(1.25)
    assert spec.apex_rise is None and spec.takeoff_velocity_x == 1.25
    assert online.library.nearest(spec).spec.name in ("forward_1.0", "forward_1.5")


@pytest.mark.slow
@pytest.mark.parametrize("velocity", [0.25, 0.75, 1.25, 1.75])
def test_warm_start_from_the_nearest_entry_converges(online, velocity):
    """Converges warm, without the cold fallback (cdm_planner/README.md: with the takeoff knot's
    force at zero and the torso-orientation cost 1.75 m/s converges warm again)."""
    tr = online.plan(velocity)
    s = tr.stats
    print(f"\n{velocity} m/s from {s['library_entry']}: {s['iterations']} iterations, {s['wall_time_s']:.2f} s")
    assert s["status"] == "Solve_Succeeded"
    assert s["warm_started"] and "fallback" not in s
    v = verify(tr, online.planner.kuavo, PlannerConfig())
    assert v.takeoff_velocity_error <= 0.02 * velocity
    assert max(v.linear_dynamics, v.angular_dynamics, v.configuration, v.momentum, v.com, v.contact_points) <= 1e-6
    assert v.torque_ratio <= PlannerConfig().torque_fraction + 1e-6


class WarmFails:
    """A planner stand-in whose warm starts fail and whose cold starts return the given trajectory."""

    def __init__(self, trajectory, cold_fails=False):
        self.trajectory, self.cold_fails, self.calls = trajectory, cold_fails, []

    def solve(self, spec, initial_guess=None):
        self.calls.append("warm" if initial_guess is not None else "cold")
        if initial_guess is not None or self.cold_fails:
            raise PlanningFailed(f"{spec.name}: IPOPT Infeasible_Problem_Detected after 3 iterations")
        return dataclasses.replace(self.trajectory, stats={"status": "Solve_Succeeded"})


def test_a_failed_warm_start_falls_back_to_a_cold_start(online):
    stand_in = WarmFails(online.library.trajectory("forward_1.0"))
    tr = OnlinePlanner(online.library, stand_in).plan(1.1)
    assert stand_in.calls == ["warm", "cold"]
    assert "Infeasible_Problem_Detected" in tr.stats["fallback"] and tr.stats["library_entry"] == "forward_1.0"


def test_when_both_starts_fail_the_error_says_so(online):
    stand_in = WarmFails(online.library.trajectory("forward_1.0"), cold_fails=True)
    with pytest.raises(PlanningFailed, match=r"warm start: .*; cold start: "):
        OnlinePlanner(online.library, stand_in).plan(1.1)


def test_place_in_world_is_a_rigid_motion(online, kuavo=None):
    tr = online.library.trajectory("forward_1.0")
    yaw = 0.7
    placed = place_in_world(tr, np.array([1.5, -2.0]), yaw)
    kuavo = online.planner.kuavo
    model, data = kuavo.pin_model, kuavo.create_pin_data()
    for k in (0, 15, len(tr.t) - 1):
        pin.computeCentroidalMomentum(model, data, placed.q[k], placed.v[k])
        np.testing.assert_allclose(data.com[0], placed.r[k], atol=1e-9)
        np.testing.assert_allclose(data.hg.linear, kuavo.total_mass * placed.rd[k], atol=1e-6)
        np.testing.assert_allclose(data.hg.angular, placed.h[k], atol=1e-6)
        pin.framesForwardKinematics(model, data, placed.q[k])
        rho = np.array([data.oMf[i].translation for i in kuavo.contact_frame_ids])
        np.testing.assert_allclose(rho, placed.rho[k], atol=1e-9)
    heading = placed.r[-1, :2] - placed.r[0, :2]
    assert math.atan2(heading[1], heading[0]) == pytest.approx(yaw, abs=1e-6)
    np.testing.assert_allclose(np.linalg.norm(placed.f, axis=2), np.linalg.norm(tr.f, axis=2), atol=1e-9)
