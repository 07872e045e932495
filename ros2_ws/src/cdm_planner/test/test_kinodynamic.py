"""A cold Eq. (7) solve converges, passes the independent checks and reproduces the stored library entry."""

import numpy as np
import pytest

from cdm_planner.jumps import FORWARD
from cdm_planner.kinodynamic import KinodynamicPlanner, PlannerConfig, PlanningFailed
from cdm_planner.library import TrajectoryLibrary, source_library_dir
from cdm_planner.verification import verify

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def planner():
    return KinodynamicPlanner()


@pytest.fixture(scope="module")
def cold(planner):
    return planner.solve(FORWARD[1])


def test_cold_solve_converges_and_passes_the_checks(planner, cold):
    s = cold.stats
    print(
        f"\n{cold.spec.name}: {s['iterations']} IPOPT iterations, {s['wall_time_s']:.1f} s (setup {s['solver_setup']})"
    )
    assert s["status"] == "Solve_Succeeded" and not s["warm_started"]
    v = verify(cold, planner.kuavo, planner.config)
    assert (
        max(v.linear_dynamics, v.angular_dynamics, v.integration, v.configuration, v.momentum, v.com, v.contact_points)
        <= 1e-6
    )
    assert v.torque_ratio <= planner.config.torque_fraction + 1e-6
    assert v.takeoff_velocity_error <= 0.02


def test_the_solve_is_reproducible(cold):
    """IPOPT is deterministic: the same problem gives the stored library entry again."""
    stored = TrajectoryLibrary.load(source_library_dir()).trajectory(cold.spec.name)
    for name in ("q", "v", "r", "h", "f"):
        np.testing.assert_allclose(getattr(cold, name), getattr(stored, name), atol=1e-6, err_msg=name)


def test_infeasible_targets_fail_loudly():
    """9 m/s is far beyond the robot: IPOPT gives up (here after 40 iterations) and the planner says so."""
    import dataclasses

    spec = dataclasses.replace(FORWARD[1], name="forward_9", takeoff_velocity_x=9.0)
    with pytest.raises(PlanningFailed, match="forward_9: IPOPT"):
        KinodynamicPlanner(PlannerConfig(max_iter=40)).solve(spec)
