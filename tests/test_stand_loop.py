"""In-process closed loop (MuJoCo → estimator → CMIK → WBC, no MPC): standing and push recovery."""

import numpy as np
import pytest

from kuavo_bringup.stand_loop import StandScenario, run_stand
from kuavo_sim_bridge.simulation import Disturbance

pytestmark = pytest.mark.slow


def settle_error(trace, after):
    """Largest CoM distance from its start after time ``after`` [m]."""
    late = trace.t >= after
    return float(np.linalg.norm(trace.p_W_com[late] - trace.p_W_com[0], axis=1).max())


def test_stands_five_seconds_with_noisy_sensors():
    trace = run_stand(StandScenario(duration=5.0, noise=True))
    assert not trace.fallen and trace.wbc_failures == 0
    assert len(trace.t) == 2500
    assert np.linalg.norm(trace.p_W_com - trace.p_W_com[0], axis=1).max() < 0.01  # measured 2.4 mm
    assert trace.tilt_deg.max() < 1.0  # measured 0.1°
    assert np.all(np.abs(trace.tau) <= np.array([48, 110, 110, 110, 48] * 2) + 1e-9)


@pytest.mark.parametrize("force_W", [(50.0, 0.0, 0.0), (-50.0, 0.0, 0.0), (0.0, 50.0, 0.0)])
def test_recovers_from_a_50_newton_push(force_W):
    push = Disturbance(start_time=1.0, duration=0.1, force_W=force_W)
    trace = run_stand(StandScenario(duration=4.0, disturbances=(push,)))
    assert not trace.fallen and trace.wbc_failures == 0
    moved = np.linalg.norm(trace.p_W_com - trace.p_W_com[0], axis=1).max()
    assert moved > 0.004  # the push did move the robot (measured 5–12 mm)
    assert settle_error(trace, after=3.0) < 0.005  # and it came back (measured ≤ 3.3 mm)
    assert trace.tilt_deg.max() < 3.0  # measured ≤ 1.03°


def test_same_seed_same_trace():
    a = run_stand(StandScenario(duration=0.5, seed=3))
    b = run_stand(StandScenario(duration=0.5, seed=3))
    c = run_stand(StandScenario(duration=0.5, seed=4))
    np.testing.assert_array_equal(a.p_W_com, b.p_W_com)
    np.testing.assert_array_equal(a.tau, b.tau)
    assert np.abs(a.tau - c.tau).max() > 1e-6
