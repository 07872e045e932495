"""Estimator error against ground truth (which it never reads) while standing, pushed and dropped."""

import mujoco
import numpy as np
import pytest

from kuavo_sim_bridge.estimator import BaseEstimator, EstimatorConfig, EstimatorInputError
from kuavo_sim_bridge.hold_controller import JointPdHold
from kuavo_sim_bridge.simulation import Disturbance, KuavoSim


def run(drop=0.0, push=None, ticks=1500, config=None, kick=None):
    sim = KuavoSim()
    if drop:
        sim.data.qpos[2] += drop
        mujoco.mj_forward(sim.model, sim.data)
    law = JointPdHold(sim.kuavo.joint_names, sim.torque_limits)
    q_ref = sim.data.qpos[sim.kuavo.mj_qpos_index].copy()
    if push is not None:
        sim.add_disturbance(push)
    est = BaseEstimator(config)
    err_p, err_v, gated = [], [], []
    for tick in range(ticks):
        if kick is not None and tick == kick[0]:
            est.x[3:6] += kick[1]  # the filter's velocity knocked off
        s = sim.sense()
        contact = np.repeat([s.feet["l_sole"].in_contact, s.feet["r_sole"].in_contact], 2)
        e = est.update(
            0.002, s.joints.position, s.joints.velocity, s.imu.quat_WI_xyzw, s.imu.gyro_I, s.imu.accel_I, contact
        )
        err_p.append(e.p_W_base - s.truth.p_W_base)
        err_v.append(e.v_W_base - sim.data.qvel[0:3])
        gated.append(est.gated.copy())
        sim.step(law.torques(q_ref, s.joints.position, s.joints.velocity))
    if kick is not None:
        return np.abs(err_p), np.abs(err_v), np.array(gated)
    return np.abs(err_p), np.abs(err_v)


def test_standing():
    err_p, err_v = run()
    assert err_p.max() < 0.003, err_p.max(axis=0)
    assert err_v[50:].max() < 0.03, err_v[50:].max(axis=0)


def test_pushed():
    """50 N for 0.1 s at t = 1 s: the robot sways; position within 5 mm, velocity within 0.05 m/s."""
    err_p, err_v = run(push=Disturbance(1.0, 0.1, force_W=(50.0, 0.0, 0.0)))
    assert err_p.max() < 0.005, err_p.max(axis=0)
    assert err_v[50:].max() < 0.05, err_v[50:].max(axis=0)


def test_drop():
    """Released 5 cm up: the estimator starts believing it stands (5 cm off), propagates the fall
    ballistically, and after touchdown converges: height and velocity are observable (3 mm,
    0.02 m/s); the horizontal position keeps the few millimetres it slipped at impact (measured
    3.0 mm), bounded here by 5 mm."""
    err_p, err_v = run(drop=0.05)
    assert err_p[0, 2] == pytest.approx(0.05, abs=0.003)
    assert err_p[500:, 2].max() < 0.003, err_p[500:].max(axis=0)
    assert err_p[500:, :2].max() < 0.005, err_p[500:].max(axis=0)
    assert err_v[500:].max() < 0.02, err_v[500:].max(axis=0)


@pytest.mark.parametrize("gate", [True, False])
def test_a_velocity_error_is_corrected_through_the_gate(gate):
    """The filter's velocity knocked 0.3 m/s off per axis while standing: every point's
    innovation fails the gate, and only those rows correct the horizontal velocity; the gate
    lets them back in after ``velocity_gate_timeout``, so the error is gone within 1 s either
    way (measured: below 0.03 m/s after 0.63 s gated, 0.56 s ungated; without the timeout
    still 0.27 m/s after 1 s)."""
    kick = 200
    _, err_v, gated = run(ticks=800, config=EstimatorConfig(velocity_gate=gate), kick=(kick, (0.3, -0.3, 0.3)))
    assert gated[kick].all() == gate
    assert err_v[kick + 500 :].max() < 0.03, err_v[kick + 500 :].max(axis=0)
    timeout = EstimatorConfig().velocity_gate_timeout
    assert gated[kick:].sum(axis=0).max() * 0.002 < 2 * timeout


def test_rejects_bad_input():
    est = BaseEstimator()
    good = dict(
        dt=0.002,
        joint_position=np.zeros(10),
        joint_velocity=np.zeros(10),
        quat_WI_xyzw=np.array([0, 0, 0, 1.0]),
        gyro_I=np.zeros(3),
        accel_I=np.array([0, 0, 9.81]),
        contact=np.ones(4, bool),
    )
    est.update(**good)
    for key, bad in (("joint_position", np.full(10, np.nan)), ("gyro_I", np.zeros(2)), ("dt", 0.0)):
        with pytest.raises(EstimatorInputError):
            est.update(**{**good, key: bad})
