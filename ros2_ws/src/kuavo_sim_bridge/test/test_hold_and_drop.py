"""Joint-PD hold law and the drop-and-stand simulation."""

import numpy as np
import pytest

from kuavo_description.model import load_kuavo
from kuavo_sim_bridge.drop_test import simulate_drop
from kuavo_sim_bridge.hold_controller import HoldGains, JointPdHold


@pytest.fixture(scope="module")
def kuavo():
    return load_kuavo()


def test_hold_law_is_pd_and_saturates(kuavo):
    hold = JointPdHold(kuavo.joint_names, kuavo.torque_limits)
    zero = np.zeros(10)
    q = np.full(10, 0.01)
    np.testing.assert_allclose(hold.torques(zero, q, zero), -hold.kp * 0.01)
    np.testing.assert_allclose(hold.torques(zero, zero, np.ones(10)), -hold.kd)
    big = hold.torques(np.full(10, 10.0), zero, zero)
    np.testing.assert_array_equal(big, kuavo.torque_limits)


def test_hold_law_rejects_bad_input(kuavo):
    hold = JointPdHold(kuavo.joint_names, kuavo.torque_limits)
    with pytest.raises(ValueError, match="non-finite"):
        hold.torques(np.zeros(10), np.full(10, np.nan), np.zeros(10))
    with pytest.raises(ValueError, match="shape"):
        hold.torques(np.zeros(9), np.zeros(10), np.zeros(10))
    with pytest.raises(KeyError, match="no hold gains"):
        HoldGains(kp={"hip_yaw": 1.0}, kd={"hip_yaw": 1.0}).arrays(kuavo.joint_names)


def test_home_settles_on_heel_and_toe_of_both_feet(kuavo):
    trace = simulate_drop(kuavo, drop_height=0.05, duration=5.0)
    last_half_second = trace.contact[-250:]
    assert last_half_second.all(), "every heel and toe sphere must be in contact"
    assert trace.warnings == 0
    # Settled: base within 1 cm of the home height and no longer moving.
    home_height = kuavo.mj_model.key_qpos[kuavo.keyframe_id("home")][2]
    assert abs(trace.base_height[-1] - home_height) < 0.01
    assert np.ptp(trace.base_height[-250:]) < 1e-3
    assert np.all(np.abs(trace.tau) <= kuavo.torque_limits)


def test_drop_is_deterministic(kuavo):
    a = simulate_drop(kuavo, duration=0.5)
    b = simulate_drop(kuavo, duration=0.5)
    np.testing.assert_array_equal(a.qpos, b.qpos)


def test_without_ankle_stiffness_it_falls(kuavo):
    """The settling test can fail: too soft ankles (k_p < m g h / 2) let KUAVO topple."""
    soft = HoldGains()
    soft = HoldGains(kp={**soft.kp, "ankle_pitch": 20.0}, kd=soft.kd)
    trace = simulate_drop(kuavo, duration=3.0, gains=soft)
    assert not trace.contact[-250:].all() or trace.base_height[-1] < 0.4
