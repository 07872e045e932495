"""The loader API: one joint order, conversions, nominal posture, k_ξ."""

import numpy as np
import pinocchio as pin
import pytest

from kuavo_description.model import interpolate_quaternions, load_kuavo, pitch_deg, tilt_deg
from kuavo_description.parameters import CONTACT_POINTS, KUAVO


@pytest.fixture(scope="module")
def kuavo():
    return load_kuavo()


def test_joint_order_and_indices(kuavo):
    assert kuavo.joint_names == KUAVO.leg_joint_names
    assert kuavo.joint_names[:5] == ("l_hip_yaw", "l_hip_roll", "l_hip_pitch", "l_knee_pitch", "l_ankle_pitch")
    assert kuavo.contact_frames == CONTACT_POINTS
    # Pinocchio names joints by the URDF, MuJoCo by the MJCF: both map by name.
    for i, name in enumerate(kuavo.joint_names):
        assert kuavo.pin_model.names[kuavo.pin_model.getJointId(name)] == name
        assert kuavo.mj_model.joint(kuavo.mj_qpos_index[i] - 7 + 1).name == name
        assert kuavo.mj_model.actuator(kuavo.mj_actuator_index[i]).name == name


def test_conversions_round_trip(kuavo):
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = kuavo.random_configuration(rng)
        v = rng.normal(size=16)
        np.testing.assert_allclose(kuavo.pin_q_from_mj(kuavo.mj_qpos_from_pin(q)), q, atol=1e-15)
        qpos = kuavo.mj_qpos_from_pin(q)
        np.testing.assert_allclose(kuavo.pin_v_from_mj(qpos, kuavo.mj_qvel_from_pin(q, v)), v, atol=1e-12)


def test_nominal_posture_is_home(kuavo):
    q = kuavo.q_nominal
    assert q.shape == (17,)
    home = KUAVO.home_joint_positions
    for name, idx in zip(kuavo.joint_names, kuavo.pin_q_index, strict=True):
        assert q[idx] == home[name]
    np.testing.assert_array_equal(q[3:7], [0.0, 0.0, 0.0, 1.0])


def test_limits_in_joint_order(kuavo):
    assert kuavo.torque_limits.tolist() == [48, 110, 110, 110, 48] * 2
    np.testing.assert_allclose(np.degrees(kuavo.position_lower[:5]), [-90, -30, -30, -120, -30])
    np.testing.assert_allclose(np.degrees(kuavo.position_upper[:5]), [60, 75, 120, 10, 80])


def test_k_xi_is_loaded(kuavo):
    assert kuavo.k_xi.shape == (3,)
    assert np.all(kuavo.k_xi > 0)


def test_unknown_keyframe_has_a_clear_error(kuavo):
    with pytest.raises(KeyError, match="keyframe 'crouch'"):
        kuavo.create_mj_data("crouch")


def test_tilt_is_the_angle_of_the_base_z_axis_from_vertical():
    """Oracle: Pinocchio's rotation matrix, θ = acos(R_zz); vectorised over quaternions."""
    rng = np.random.default_rng(3)
    quats = rng.normal(size=(50, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    expected = [np.degrees(np.arccos(pin.Quaternion(*q[[3, 0, 1, 2]]).matrix()[2, 2])) for q in quats]
    np.testing.assert_allclose(tilt_deg(quats), expected, atol=1e-9)
    assert tilt_deg([0.0, 0.0, 0.0, 1.0]) == 0.0
    assert abs(tilt_deg([np.sin(np.radians(15.0)), 0.0, 0.0, np.cos(np.radians(15.0))]) - 30.0) < 1e-9
    assert abs(tilt_deg([0.0, 0.0, np.sin(0.7), np.cos(0.7)])) < 1e-12  # yaw does not tilt


def test_pitch_is_pinocchios_zyx_euler_pitch():
    """Oracle: ``pinocchio.rpy.matrixToRpy``; a lean toward +x (a turn about +y) is positive."""
    rng = np.random.default_rng(4)
    quats = rng.normal(size=(50, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    expected = [np.degrees(pin.rpy.matrixToRpy(pin.Quaternion(*q[[3, 0, 1, 2]]).matrix())[1]) for q in quats]
    np.testing.assert_allclose(pitch_deg(quats), expected, atol=1e-7)
    lean = [0.0, np.sin(np.radians(10.0)), 0.0, np.cos(np.radians(10.0))]
    assert abs(pitch_deg(lean) - 20.0) < 1e-9
    z_W = pin.Quaternion(lean[3], *lean[:3]).matrix()[:, 2]
    assert z_W[0] > 0.3  # the base's z axis leans toward +x


def test_quaternions_are_slerped_between_knots_and_held_at_the_ends():
    """Halfway between 0° and 40° of pitch is 20° (a straight lerp of the coefficients, normalised,
    gives the same axis but not a constant rate: 10° at a quarter is the slerp's); held outside."""

    def about_y(deg):
        return [0.0, np.sin(np.radians(deg) / 2), 0.0, np.cos(np.radians(deg) / 2)]

    knots = np.array([0.0, 0.1, 0.3])
    quats = np.array([about_y(0.0), about_y(40.0), about_y(40.0)])
    out = interpolate_quaternions([-1.0, 0.0, 0.025, 0.05, 0.1, 0.2, 5.0], knots, quats)
    np.testing.assert_allclose(pitch_deg(out), [0.0, 0.0, 10.0, 20.0, 40.0, 40.0, 40.0], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(out, axis=1), 1.0, atol=1e-12)
    with pytest.raises(ValueError, match="quaternions"):
        interpolate_quaternions([0.0], knots, quats[:2])


def test_quaternion_slerp_is_pinocchios():
    """Oracle: ``pinocchio.Quaternion.slerp`` between random knots (either sign of the second,
    both pick the shorter arc), and a pair 1e-8 rad apart (the linear branch)."""
    rng = np.random.default_rng(5)
    quats = rng.normal(size=(6, 4))
    quats /= np.linalg.norm(quats, axis=1, keepdims=True)
    knots = np.array([0.0, 0.1, 0.2, 0.3, 0.4, 0.5])
    t = rng.uniform(0.0, 0.5, size=40)
    out = interpolate_quaternions(t, knots, quats)
    for tn, q in zip(t, out, strict=True):
        i = min(int(tn / 0.1), 4)
        q0, q1 = (pin.Quaternion(float(x[3]), *x[:3]) for x in quats[[i, i + 1]])
        expected = q0.slerp((tn - knots[i]) / 0.1, q1).coeffs()
        assert abs(abs(q @ expected) - 1.0) < 1e-12  # the same rotation (q and −q)
    near = np.array([[0.0, 0.0, 0.0, 1.0], [0.0, np.sin(5e-9), 0.0, np.cos(5e-9)]])
    np.testing.assert_allclose(interpolate_quaternions([0.5], [0.0, 1.0], near)[0], [0.0, 2.5e-9, 0.0, 1.0], atol=1e-15)
