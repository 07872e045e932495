"""CMIK Eq. (18)–(21): commanded momentum reproduced, constraints met, FD-checked Jacobian, (18) ≈ (19)."""

import numpy as np
import pinocchio as pin
import pytest

from kuavo_description.model import load_kuavo
from momentum_ik.cmik import CentroidalTarget, CmikFailed, InstantaneousCmik, SimplifiedCmik, TargetRejected
from momentum_ik.config import CmikConfig
from momentum_ik.kinematics import WholeBodyKinematics, independent_point_rows


@pytest.fixture(scope="module")
def kuavo():
    return load_kuavo()


def perturbed(kuavo, rng, scale=0.15):
    dq = np.zeros(16)
    dq[3:6] = rng.normal(0.0, 0.05, 3)
    dq[6:] = rng.normal(0.0, scale, 10)
    return pin.integrate(kuavo.pin_model, kuavo.q_nominal, dq)


def test_independent_rows_have_full_rank_and_keep_the_span(kuavo):
    kin = WholeBodyKinematics(kuavo)
    rng = np.random.default_rng(0)
    for _ in range(10):
        kin.update(perturbed(kuavo, rng))
        J = kin.J_W_contacts
        P = independent_point_rows(kin.p_W_contacts)
        assert np.linalg.matrix_rank(J, tol=1e-9) == 10  # 12 heel/toe rows, rank 10
        assert np.linalg.matrix_rank(P @ J, tol=1e-9) == 10
        # Every heel/toe velocity is determined by the 10 kept rows: the row spaces are equal.
        assert np.linalg.matrix_rank(np.vstack([P @ J, J]), tol=1e-9) == 10


def test_an_update_at_the_last_configuration_is_skipped_and_any_other_is_evaluated(kuavo):
    rng = np.random.default_rng(3)
    q1, q2 = perturbed(kuavo, rng), perturbed(kuavo, rng)
    kin, fresh = WholeBodyKinematics(kuavo), WholeBodyKinematics(kuavo)
    names = ("A_G", "p_W_com", "R_WB", "p_W_contacts", "J_W_contacts")
    for q in (q1, q1, q2, q1.copy(), q2):  # the same values in a new array are the same configuration
        kin.update(q)
        fresh.q = None
        fresh.update(q)
        for name in names:
            np.testing.assert_array_equal(getattr(kin, name), getattr(fresh, name), err_msg=name)
    kin.update(q1)
    q1[7] += 0.1  # the caller's array changed in place afterwards: the kinematics keep their own copy
    kin.update(q1)
    fresh.q = None
    fresh.update(q1)
    np.testing.assert_array_equal(kin.J_W_contacts, fresh.J_W_contacts)


def test_contact_drift_matches_finite_differences(kuavo):
    kin = WholeBodyKinematics(kuavo)
    rng = np.random.default_rng(1)
    q, v = perturbed(kuavo, rng), rng.normal(0.0, 0.5, 16)
    drift = kin.contact_drift(q, v).reshape(12)
    eps = 1e-6
    kin.update(pin.integrate(kuavo.pin_model, q, v * eps))
    Jp = kin.J_W_contacts.copy()
    kin.update(pin.integrate(kuavo.pin_model, q, -v * eps))
    Jm = kin.J_W_contacts.copy()
    np.testing.assert_allclose(drift, (Jp - Jm) @ v / (2 * eps), atol=1e-6)


def random_target(kuavo, ik, q, rng):
    ik.kin.update(q)
    return CentroidalTarget(
        p_W_com=ik.kin.p_W_com + rng.normal(0.0, 0.01, 3),
        v_W_com=rng.normal(0.0, 0.3, 3),
        h=rng.normal(0.0, 1.0, 3),
        p_W_contacts=ik.kin.p_W_contacts + rng.normal(0.0, 0.005, (4, 3)),
        v_W_contacts=rng.normal(0.0, 0.2, (4, 3)),
        R_W_torso_nominal=np.eye(3),
    )


def test_simplified_cmik_reproduces_the_commanded_momentum_under_the_foot_constraint(kuavo):
    ik = SimplifiedCmik(kuavo)
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = perturbed(kuavo, rng)
        ik.reset(q)
        target = random_target(kuavo, ik, q, rng)
        v = ik.velocity(target)
        H = ik.momentum_target(target)
        C, d = ik.foot_constraint(target)
        np.testing.assert_allclose(C @ v, d, atol=1e-7)  # J q̇ = ρ̇^des + ρ̇^aug (Eq. 19, 20)
        np.testing.assert_allclose(ik.kin.A_G @ v, H, atol=1e-3)  # A q̇ = H^mpc + H^aug (W_q̇ regularises)
        # The momentum is Pinocchio's for that (q, q̇).
        data = kuavo.pin_model.createData()
        pin.computeCentroidalMomentum(kuavo.pin_model, data, q, v)
        np.testing.assert_allclose(data.hg.vector, H, atol=1e-3)


def test_feedback_augments_follow_eq_20_and_21(kuavo):
    ik = SimplifiedCmik(kuavo, CmikConfig(k_r=10.0, k_R=1.0, k_rho=10.0))
    q = kuavo.q_nominal.copy()
    ik.reset(q)
    ik.kin.update(q)
    tilt = pin.exp3(np.array([0.0, 0.1, 0.0]))  # R* pitched by 0.1 rad from the (level) torso
    target = CentroidalTarget(
        p_W_com=ik.kin.p_W_com + np.array([0.01, 0.0, 0.0]),
        v_W_com=np.zeros(3),
        h=np.zeros(3),
        p_W_contacts=ik.kin.p_W_contacts + np.array([0.0, 0.0, 0.002]),
        v_W_contacts=np.zeros((4, 3)),
        R_W_torso_nominal=tilt,
    )
    H = ik.momentum_target(target)
    np.testing.assert_allclose(H[:3], kuavo.total_mass * 10.0 * np.array([0.01, 0.0, 0.0]), atol=1e-12)
    # (R^T R* − R*^T R)∨ with R = I is 2 sin(0.1) about y, toward R*.
    np.testing.assert_allclose(H[3:], [0.0, 2.0 * np.sin(0.1), 0.0], atol=1e-12)
    _C, d = ik.foot_constraint(target)
    P = independent_point_rows(ik.kin.p_W_contacts)
    np.testing.assert_allclose(d, P @ np.tile([0.0, 0.0, 0.02], 4), atol=1e-12)


def test_orientation_gain_per_phase(kuavo):
    """Eq. (21)'s angular augment scales with k_R in stance, k_R_flight in flight, k_R_landing in landing."""
    ik = SimplifiedCmik(kuavo, CmikConfig(k_R=10.0, k_R_flight=2.0, k_R_landing=0.5))
    q = kuavo.q_nominal.copy()
    ik.reset(q)
    ik.kin.update(q)
    target = CentroidalTarget(
        p_W_com=ik.kin.p_W_com.copy(),
        v_W_com=np.zeros(3),
        h=np.array([0.0, 0.3, 0.0]),
        p_W_contacts=ik.kin.p_W_contacts.copy(),
        v_W_contacts=np.zeros((4, 3)),
        R_W_torso_nominal=pin.exp3(np.array([0.0, 0.1, 0.0])),
    )
    error = 2.0 * np.sin(0.1)
    for in_flight, landing, gain in ((False, False, 10.0), (True, False, 2.0), (False, True, 0.5), (True, True, 2.0)):
        ik.in_flight, ik.landing = in_flight, landing
        np.testing.assert_allclose(ik.momentum_target(target)[3:], [0.0, 0.3 + gain * error, 0.0], atol=1e-12)


def test_instantaneous_constraint_jacobian_matches_finite_differences(kuavo):
    ik = InstantaneousCmik(kuavo)
    rng = np.random.default_rng(3)
    q_pre = perturbed(kuavo, rng)
    ik.reset(q_pre)
    target = random_target(kuavo, ik, q_pre, rng)
    P = independent_point_rows(target.p_W_contacts)
    v, dt, eps = rng.normal(0.0, 0.5, 16), 0.002, 1e-6
    _, J, _, _ = ik.constraints(v, q_pre, target, dt, P)
    fd = np.zeros_like(J)
    for i in range(16):
        e = np.zeros(16)
        e[i] = eps
        cp = ik.constraints(v + e, q_pre, target, dt, P)[0]
        cm = ik.constraints(v - e, q_pre, target, dt, P)[0]
        fd[:, i] = (cp - cm) / (2 * eps)
    np.testing.assert_allclose(J, fd, atol=1e-8)


def smooth_motion(kuavo, t):
    """A smooth whole-body motion: joints and torso swaying, base translating; (q, v)."""
    omega = 2.0 * np.pi * 1.5
    amp = np.zeros(16)
    amp[0:3] = (0.02, 0.01, 0.015)
    amp[3:6] = (0.02, 0.03, 0.02)
    amp[6:] = 0.1
    phase = np.linspace(0.0, 2.0, 16)
    dq = amp * np.sin(omega * t + phase)
    q = pin.integrate(kuavo.pin_model, kuavo.q_nominal, dq)
    ddq = amp * omega * np.cos(omega * t + phase)
    v = pin.dIntegrate(kuavo.pin_model, kuavo.q_nominal, dq, pin.ARG1) @ ddq
    return q, v


def motion_target(kuavo, kin, t):
    q, v = smooth_motion(kuavo, t)
    kin.update(q)
    H = kin.A_G @ v
    return CentroidalTarget(
        p_W_com=kin.p_W_com.copy(),
        v_W_com=H[:3] / kin.mass,
        h=H[3:].copy(),
        p_W_contacts=kin.p_W_contacts.copy(),
        v_W_contacts=(kin.J_W_contacts @ v).reshape(4, 3),
        R_W_torso_nominal=kin.R_WB.copy(),
    ), q


def test_instantaneous_and_simplified_mappings_agree_on_a_smooth_reference(kuavo):
    """Both forms track a kinematically consistent reference; they agree with it and each other."""
    dt, steps = 0.002, 250
    kin = WholeBodyKinematics(kuavo)
    simplified, instantaneous = SimplifiedCmik(kuavo), InstantaneousCmik(kuavo)
    q0, v0 = smooth_motion(kuavo, 0.0)
    simplified.reset(q0, v0)
    instantaneous.reset(q0, v0)
    worst = {"simplified": 0.0, "instantaneous": 0.0, "between": 0.0}
    for k in range(1, steps + 1):
        target, q_true = motion_target(kuavo, kin, k * dt)
        a = simplified.step(target, dt)
        b = instantaneous.step(target, dt)
        assert instantaneous.residual < 1e-10  # r and ρ constraints of Eq. (18) met
        diff = lambda x, y: np.abs(pin.difference(kuavo.pin_model, x, y)).max()  # noqa: E731
        worst["simplified"] = max(worst["simplified"], diff(a.q, q_true))
        worst["instantaneous"] = max(worst["instantaneous"], diff(b.q, q_true))
        worst["between"] = max(worst["between"], diff(a.q, b.q))
    print(worst)
    # Measured: 4.1e-3, 5.8e-3 and 9.7e-3 (rad or m on any coordinate); both forms integrate
    # q̇ at the tick's end, an O(Δt) lag the feedback terms keep from accumulating.
    assert worst["simplified"] < 7.5e-3
    assert worst["instantaneous"] < 7.5e-3
    assert worst["between"] < 1.2e-2


def test_bad_targets_are_rejected(kuavo):
    ik = SimplifiedCmik(kuavo)
    rng = np.random.default_rng(4)
    q = kuavo.q_nominal.copy()
    target = random_target(kuavo, ik, q, rng)
    with pytest.raises(CmikFailed, match="reset"):
        ik.step(target, 0.002)
    ik.reset(q)
    bad = CentroidalTarget(**{**target.__dict__, "h": np.array([np.nan, 0.0, 0.0])})
    with pytest.raises(TargetRejected, match="h has non-finite"):
        ik.step(bad, 0.002)
    with pytest.raises(TargetRejected, match="shape"):
        ik.step(CentroidalTarget(**{**target.__dict__, "p_W_contacts": np.zeros((2, 3))}), 0.002)
    with pytest.raises(TargetRejected, match="rotation"):
        ik.step(CentroidalTarget(**{**target.__dict__, "R_W_torso_nominal": 2 * np.eye(3)}), 0.002)
    with pytest.raises(TargetRejected, match="dt"):
        ik.step(target, 0.0)
    np.testing.assert_array_equal(ik.q, q)  # nothing lost


def _fast_swing_target(ik, q, foot_speed):
    """The left foot's points moving forward at ``foot_speed`` [m/s], the rest as it stands."""
    ik.kin.update(q)
    v_contacts = np.zeros((4, 3))
    v_contacts[0:2, 0] = foot_speed
    return CentroidalTarget(
        p_W_com=ik.kin.p_W_com.copy(),
        v_W_com=np.zeros(3),
        h=np.zeros(3),
        p_W_contacts=ik.kin.p_W_contacts.copy(),
        v_W_contacts=v_contacts,
        R_W_torso_nominal=np.eye(3),
    )


def test_eq19_is_exact_up_to_each_joints_velocity_limit_and_softened_beyond(kuavo):
    """A hip pitch at 25–47 rad/s (the 1.5 m/s launch's plan: 29 rad/s) is within its 47 rad/s
    limit and keeps the exact foot constraint; a single 25 rad/s bound for every joint softened
    it, and the softened solution's hip rate fell by an order of magnitude in one tick."""
    hip = [kuavo.joint_names.index(n) for n in ("l_hip_pitch", "r_hip_pitch")]
    limits = kuavo.velocity_limits
    assert limits[hip] == pytest.approx([47.0, 47.0]) and limits.min() == pytest.approx(25.0)
    ik = SimplifiedCmik(kuavo)
    ik.reset(kuavo.q_nominal)
    v_index = np.asarray(kuavo.pin_v_index)
    rate_per_speed = np.abs(ik.velocity(_fast_swing_target(ik, kuavo.q_nominal, 1.0))[v_index]).max()
    # A foot speed whose exact solution swings a joint at 35 rad/s.
    target = _fast_swing_target(ik, kuavo.q_nominal, 35.0 / rate_per_speed)
    v = ik.velocity(target)
    rates = np.abs(v[v_index])
    assert rates.max() == pytest.approx(35.0, rel=1e-6)
    assert int(np.argmax(rates)) in hip and np.all(rates <= limits)
    C, d = ik.foot_constraint(target)
    np.testing.assert_allclose(C @ v, d, atol=1e-7)
    assert ik.softened == 0
    # Beyond the limit (70 rad/s exact): softened, and slower than the exact solution.
    target = _fast_swing_target(ik, kuavo.q_nominal, 70.0 / rate_per_speed)
    v = ik.velocity(target)
    assert ik.softened == 1 and np.abs(v[v_index]).max() < 70.0
    # With the hip's bound at 25 rad/s (the old single bound) the same 35 rad/s is softened.
    strict = SimplifiedCmik(kuavo, CmikConfig(joint_rate_fraction=25.0 / 47.0))
    strict.reset(kuavo.q_nominal)
    strict.velocity(_fast_swing_target(strict, kuavo.q_nominal, 35.0 / rate_per_speed))
    assert strict.softened == 1
