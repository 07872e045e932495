"""Whole-body QP: gravity compensation, momentum conservation in flight, limits, failures, bad inputs."""

import numpy as np
import pinocchio as pin
import pytest

from kuavo_description.model import load_kuavo
from momentum_ik.config import WbcConfig
from momentum_ik.kinematics import WholeBodyKinematics
from momentum_ik.wbc import WbcFailed, WbcReference, WholeBodyController, com_velocity_W

STANCE = np.ones(4, dtype=bool)
FLIGHT = np.zeros(4, dtype=bool)


@pytest.fixture(scope="module")
def kuavo():
    return load_kuavo()


def contact_jacobian(kuavo, q):
    model = kuavo.pin_model
    data = model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    return np.vstack(
        [pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[:3] for f in kuavo.contact_frame_ids]
    )


def test_standing_torques_are_gravity_compensation_with_the_feet_sharing_the_weight(kuavo):
    wbc = WholeBodyController(kuavo)
    q, v = kuavo.q_nominal.copy(), np.zeros(16)
    ref = WbcReference(q, v, np.zeros(16), STANCE)
    for _ in range(20):  # the force regularisation follows the previous tick's forces
        out = wbc.solve(q, v, ref)
    g = pin.computeGeneralizedGravity(kuavo.pin_model, kuavo.pin_model.createData(), q)
    J = contact_jacobian(kuavo, q)
    residual = g - J.T @ out.f_W.reshape(12)
    weight = kuavo.total_mass * 9.81
    np.testing.assert_allclose(out.qdd, 0.0, atol=1e-6)
    np.testing.assert_allclose(residual[:6], 0.0, atol=1e-5 * weight)  # the feet carry the whole body
    np.testing.assert_allclose(out.tau_qp, residual[kuavo.pin_v_index], atol=1e-6)  # τ = S(g − Jᵀf)
    np.testing.assert_allclose(out.f_W[:, 2].sum(), weight, rtol=1e-5)
    left, right = out.f_W[:2, 2].sum(), out.f_W[2:, 2].sum()
    assert abs(left - right) < 1e-3 * weight  # symmetric posture: half each
    np.testing.assert_allclose(out.tau, out.tau_qp, atol=1e-12)  # the PD adds nothing on reference


def test_angular_momentum_task_sets_the_moment_of_the_contact_forces(kuavo):
    """k̇ = Σ (p_i − c) × f_i (checked with Pinocchio's ḣ_G) is driven toward k_p (h_ref − k)."""
    from dataclasses import replace

    q, v = kuavo.q_nominal.copy(), np.zeros(16)
    h_ref = np.array([0.1, 0.4, 0.0])
    moments = {}
    for w in (0.0, 1.0, 100.0):
        config = replace(WbcConfig(), w_angular_momentum=w)
        wbc = WholeBodyController(kuavo, config)
        ref = WbcReference(q, v, np.zeros(16), STANCE, h_ref=h_ref)
        for _ in range(20):
            out = wbc.solve(q, v, ref)
        model, data = kuavo.pin_model, kuavo.pin_model.createData()
        dh = pin.computeCentroidalMomentumTimeVariation(model, data, q, v, out.qdd)
        pin.framesForwardKinematics(model, data, q)
        c = data.com[0]
        moment = sum(np.cross(data.oMf[f].translation - c, out.f_W[i]) for i, f in enumerate(kuavo.contact_frame_ids))
        np.testing.assert_allclose(dh.angular, moment, atol=1e-5)  # the dynamics agree with the task's model
        moments[w] = moment
    desired = config.kp_angular_momentum * h_ref  # k = 0 at rest
    np.testing.assert_allclose(moments[0.0], 0.0, atol=1e-3)  # without the task: no moment
    along = {w: m @ desired / (desired @ desired) for w, m in moments.items()}
    assert 0.1 < along[1.0] < along[100.0], along  # a share of it, growing with the weight (torso task resists)
    err = np.linalg.norm(moments[100.0] - desired) / np.linalg.norm(desired)
    assert err < 0.15, (moments[100.0], desired)  # a dominant weight gets most of it (measured 11 %)


def test_angular_momentum_task_keeps_the_moment_of_the_planned_forces(kuavo):
    """With the MPC's forces in the reference the task's k̇_des is their moment plus the feedback
    (k̇_des = A_k f_plan + k_p (h_ref − k)): on plan (h_ref = k) a dominant weight keeps the
    planned moment. Without the feed-forward it pulled the moment toward zero, against the
    forces the MPC planned (the launch's pitch momentum came out short)."""
    from dataclasses import replace

    q, v = kuavo.q_nominal.copy(), np.zeros(16)
    model, data = kuavo.pin_model, kuavo.pin_model.createData()
    pin.framesForwardKinematics(model, data, q)
    c = pin.centerOfMass(model, data, q)
    points = [data.oMf[f].translation for f in kuavo.contact_frame_ids]
    weight = kuavo.total_mass * 9.81
    f_plan = np.zeros((4, 3))
    f_plan[:, 2] = weight / 4 + np.array([-40.0, 40.0, -40.0, 40.0])  # toe-heavy: a pitch moment
    f_plan[:, 0] = 15.0
    planned = sum(np.cross(p - c, f) for p, f in zip(points, f_plan, strict=True))
    assert abs(planned[1]) > 5.0, planned
    moments = {}
    for w in (0.0, 1e4):
        wbc = WholeBodyController(kuavo, replace(WbcConfig(), w_angular_momentum=w))
        ref = WbcReference(q, v, np.zeros(16), STANCE, f_W=f_plan, h_ref=np.zeros(3))  # on plan: k = 0
        for _ in range(20):
            out = wbc.solve(q, v, ref)
        moments[w] = sum(np.cross(p - c, f) for p, f in zip(points, out.f_W, strict=True))
    np.testing.assert_allclose(moments[1e4], planned, atol=0.05 * np.linalg.norm(planned))
    np.testing.assert_allclose(moments[0.0], planned, atol=0.3 * np.linalg.norm(planned))  # force-led either way


def random_state(kuavo, rng):
    dq = np.zeros(16)
    dq[3:6] = rng.normal(0.0, 0.05, 3)
    dq[6:] = rng.normal(0.0, 0.2, 10)
    q = pin.integrate(kuavo.pin_model, kuavo.q_nominal, dq)
    q[2] += 0.1
    return q, rng.normal(0.0, 0.5, 16)


def test_flight_accelerations_conserve_centroidal_angular_momentum(kuavo):
    wbc = WholeBodyController(kuavo)
    rng = np.random.default_rng(0)
    data = kuavo.pin_model.createData()
    for _ in range(10):
        q, v = random_state(kuavo, rng)
        q_ref, _ = random_state(kuavo, rng)
        out = wbc.solve(q, v, WbcReference(q_ref, rng.normal(0.0, 0.5, 16), rng.normal(0.0, 2.0, 16), FLIGHT))
        np.testing.assert_allclose(out.f_W, 0.0, atol=1e-9)
        dh = pin.computeCentroidalMomentumTimeVariation(kuavo.pin_model, data, q, v, out.qdd)
        np.testing.assert_allclose(dh.angular, 0.0, atol=1e-5)  # ḣ_G = 0
        np.testing.assert_allclose(dh.linear, [0.0, 0.0, -kuavo.total_mass * 9.81], atol=1e-4)  # ṗ_G = m g


def test_a_wbc_sharing_the_iks_kinematics_gives_the_torques_of_its_own(kuavo):
    # The in-process loop hands the WBC the IK's (measured, own) kinematics objects; the WBC then
    # skips an update the IK already made, and must not change anything by that.
    rng = np.random.default_rng(4)
    measured, reference = WholeBodyKinematics(kuavo), WholeBodyKinematics(kuavo)
    shared, own = WholeBodyController(kuavo, kinematics=(measured, reference)), WholeBodyController(kuavo)
    for stance in (STANCE, FLIGHT, STANCE):
        q, v = random_state(kuavo, rng)
        q_ref, _ = random_state(kuavo, rng)
        measured.update(q)  # as the IK does first
        reference.update(kuavo.q_nominal)  # the IK's configuration of the tick before
        ref = WbcReference(q_ref, rng.normal(0.0, 0.5, 16), rng.normal(0.0, 2.0, 16), stance)
        np.testing.assert_array_equal(shared.solve(q, v, ref).tau, own.solve(q, v, ref).tau)


def test_torque_limits_are_never_exceeded(kuavo):
    wbc = WholeBodyController(kuavo)
    rng = np.random.default_rng(1)
    limits = kuavo.torque_limits
    saturated = 0
    for stance in (STANCE, FLIGHT):
        for _ in range(10):
            q, v = kuavo.q_nominal.copy(), rng.normal(0.0, 0.3, 16)
            q_ref, _ = random_state(kuavo, rng)  # far from the state: large demanded accelerations
            out = wbc.solve(q, v, WbcReference(q_ref, np.zeros(16), rng.normal(0.0, 500.0, 16), stance))
            assert np.all(np.abs(out.tau_qp) <= limits + 1e-9)
            assert np.all(np.abs(out.tau) <= limits + 1e-9)
            saturated += int(np.any(np.abs(out.tau_qp) > 0.99 * limits))
    assert saturated > 0  # the test does push the QP onto its torque bounds


def test_stance_forces_stay_in_the_friction_pyramid(kuavo):
    config = WbcConfig()
    wbc = WholeBodyController(kuavo, config)
    rng = np.random.default_rng(2)
    for _ in range(10):
        q, v = kuavo.q_nominal.copy(), rng.normal(0.0, 0.2, 16)
        ref = WbcReference(kuavo.q_nominal, np.zeros(16), rng.normal(0.0, 5.0, 16), STANCE)
        f = wbc.solve(q, v, ref).f_W
        assert np.all(f[:, 2] >= -1e-6)
        assert np.all(np.abs(f[:, :2]) <= config.friction * f[:, 2:3] + 1e-5)


def test_an_infeasible_qp_is_a_typed_failure_and_damping_is_the_safe_mode(kuavo):
    # Without contact forces (f_max = 0) and with 1 % of the peak torque, the feet cannot stay put;
    # with the soft-contact retry switched off the failure is raised.
    wbc = WholeBodyController(kuavo, WbcConfig(torque_margin=0.01, f_max=0.0, w_contact_soft=0.0))
    q, v = kuavo.q_nominal.copy(), np.zeros(16)
    with pytest.raises(WbcFailed) as failure:
        wbc.solve(q, v, WbcReference(q, v, np.zeros(16), STANCE))
    assert failure.value.status in ("PROXQP_PRIMAL_INFEASIBLE", "PROXQP_MAX_ITER_REACHED")
    safe = WholeBodyController(kuavo)
    np.testing.assert_allclose(safe.damping_torques(np.full(16, 1.0)), -safe.config.damping * np.ones(10))


def test_infeasible_stance_rows_are_retried_as_a_cost(kuavo):
    """The same infeasible stance: the retry drops the stance equalities into the cost and solves."""
    config = WbcConfig(torque_margin=0.01, f_max=0.0)
    wbc = WholeBodyController(kuavo, config)
    q, v = kuavo.q_nominal.copy(), np.zeros(16)
    out = wbc.solve(q, v, WbcReference(q, v, np.zeros(16), STANCE))
    assert out.soft_contact
    np.testing.assert_allclose(out.f_W, 0.0, atol=1e-6)  # f_max = 0 still holds
    assert np.all(np.abs(out.tau_qp) <= 0.01 * kuavo.torque_limits + 1e-6)  # and so do the torque limits
    model, data = kuavo.pin_model, kuavo.pin_model.createData()
    b = pin.nonLinearEffects(model, data, q, v)
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    np.testing.assert_allclose(M[:6] @ out.qdd + b[:6], 0.0, atol=1e-5)  # the floating-base rows still hold
    fine = WholeBodyController(kuavo).solve(q, v, WbcReference(q, v, np.zeros(16), STANCE))
    assert not fine.soft_contact  # a feasible stance never takes the retry


def test_bad_inputs_are_rejected(kuavo):
    wbc = WholeBodyController(kuavo)
    q, v = kuavo.q_nominal.copy(), np.zeros(16)
    ref = WbcReference(q, v, np.zeros(16), STANCE)
    with pytest.raises(ValueError, match="q has non-finite"):
        wbc.solve(np.full(17, np.nan), v, ref)
    with pytest.raises(ValueError, match="shape"):
        wbc.solve(q, np.zeros(10), ref)
    with pytest.raises(ValueError, match="reference a"):
        wbc.solve(q, v, WbcReference(q, v, np.full(16, np.inf), STANCE))
    out = wbc.solve(q, v, ref)  # still works afterwards
    assert np.all(np.isfinite(out.tau))


def test_with_the_mpc_forces_the_stance_is_force_led(kuavo):
    """Given the MPC's forces, the torso and joint tasks weigh ``w_torso_plan``/``w_joint_plan``:
    a torso reference that asks for other forces moves them far less than with the stance
    weights (the launch used to lose its planned push that way; ``WbcConfig``)."""
    q, v = kuavo.q_nominal.copy(), np.zeros(16)
    q_ref = q.copy()
    q_ref[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0.0, 0.1, 0.0)).coeffs()  # the torso pitched 0.1 rad
    weight = kuavo.total_mass * 9.81
    f_mpc = np.tile([0.0, 0.0, weight / 4], (4, 1))  # standing still: the weight, no moment
    ref = WbcReference(q_ref, v, np.zeros(16), STANCE, f_W=f_mpc)
    led = WholeBodyController(kuavo)
    old = WholeBodyController(kuavo, WbcConfig(w_force_plan=0.1, w_torso_plan=10.0, w_joint_plan=1.0))
    error_led = np.abs(led.solve(q, v, ref).f_W - f_mpc).max()
    error_old = np.abs(old.solve(q, v, ref).f_W - f_mpc).max()
    print(f"force deviation: force-led {error_led:.2f} N, stance weights {error_old:.2f} N")
    assert error_led < 0.02 * weight and error_led < 0.1 * error_old
    # without the MPC's forces the same reference is the stance weights' business
    H = led.build(q, v, WbcReference(q_ref, v, np.zeros(16), STANCE)).H
    assert H[0, 0] == pytest.approx(led.config.w_torso) and H[6, 6] == pytest.approx(led.config.w_joint)
    H = led.build(q, v, ref).H
    assert H[0, 0] == pytest.approx(led.config.w_torso_plan) and H[6, 6] == pytest.approx(led.config.w_joint_plan)
    # in a forward flight, w_torso_flight / w_joint_flight (the swing feet's task adds the same to both)
    moving = v.copy()
    moving[0] = 1.0  # the base, and so the CoM, at 1 m/s forward
    flight = WbcReference(q_ref, moving, np.zeros(16), FLIGHT)
    other = WholeBodyController(kuavo, WbcConfig(w_torso_flight=5.0, w_joint_flight=2.0))
    dH = np.diag(other.build(q, moving, flight).H - led.build(q, moving, flight).H)
    np.testing.assert_allclose(dH[:6], 5.0 - led.config.w_torso_flight, atol=1e-9)
    np.testing.assert_allclose(dH[6:16], 2.0 - led.config.w_joint_flight, atol=1e-9)


def test_the_landing_and_an_in_place_flight_weigh_the_torso(kuavo):
    """The landing's force-led stance weighs the torso w_torso_landing (the launch w_torso_plan);
    a flight below in_place_speed weighs it w_torso_flight_in_place, a faster one w_torso_flight."""
    c = WbcConfig(w_torso_plan=0.1, w_torso_landing=7.0, w_torso_flight=0.1, w_torso_flight_in_place=3.0)
    wbc = WholeBodyController(kuavo, c)
    q, v = kuavo.q_nominal.copy(), np.zeros(16)
    f_mpc = np.tile([0.0, 0.0, kuavo.total_mass * 9.81 / 4], (4, 1))
    H = wbc.build(q, v, WbcReference(q, v, np.zeros(16), STANCE, f_W=f_mpc, landing=True)).H
    assert H[0, 0] == pytest.approx(7.0) and H[6, 6] == pytest.approx(c.w_joint_plan)
    H = wbc.build(q, v, WbcReference(q, v, np.zeros(16), STANCE, f_W=f_mpc)).H
    assert H[0, 0] == pytest.approx(0.1)
    # flight: the torso rows differ from the other configuration's by the torso weight alone
    plain = WholeBodyController(kuavo, WbcConfig(w_torso_flight=0.1, w_torso_flight_in_place=0.1))
    for speed, weight in ((0.0, 3.0), (0.9 * c.in_place_speed, 3.0), (1.1 * c.in_place_speed, 0.1), (2.0, 0.1)):
        moving = v.copy()
        moving[0] = speed  # base and CoM move together (joints still, level base)
        ref = WbcReference(q, moving, np.zeros(16), FLIGHT)
        dH = np.diag(wbc.build(q, moving, ref).H - plain.build(q, moving, ref).H)
        np.testing.assert_allclose(dH[:6], weight - 0.1, atol=1e-9, err_msg=f"{speed} m/s")


def test_the_com_velocity_from_the_inertia_matrix_is_pinocchios(kuavo):
    rng = np.random.default_rng(3)
    model, data = kuavo.pin_model, kuavo.create_pin_data()
    for _ in range(20):
        q, v = kuavo.random_configuration(rng), rng.normal(size=16)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        R = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix()
        h = pin.computeCentroidalMomentum(model, data, q, v)
        expected = h.linear / kuavo.total_mass
        np.testing.assert_allclose(com_velocity_W(R, M, v, kuavo.total_mass), expected, atol=1e-10)


def test_a_config_with_a_negative_or_non_finite_number_is_refused():
    from kuavo_description.typed_config import ConfigError

    for bad in ({"w_torso_landing": -1.0}, {"in_place_speed": float("nan")}, {"friction": float("inf")}):
        with pytest.raises(ConfigError, match=next(iter(bad))):
            WbcConfig(**bad)
    WbcConfig(w_torso_flight_in_place=0.0)  # zero is a weight (the task off)
