"""The CasADi kinematics and centroidal momentum equal Pinocchio's (the oracle) to 1e-9."""

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from cdm_planner.symbolic_model import build_symbolic_kinematics
from kuavo_description.model import load_kuavo

TOL = 1e-9


@pytest.fixture(scope="module")
def kuavo():
    return load_kuavo()


@pytest.fixture(scope="module")
def sym(kuavo):
    return build_symbolic_kinematics(kuavo)


def states(kuavo, n=100, seed=11):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield kuavo.random_configuration(rng), rng.normal(scale=2.0, size=kuavo.pin_model.nv)


def test_com_contact_points_and_momentum_match_pinocchio(kuavo, sym):
    model, data = kuavo.pin_model, kuavo.create_pin_data()
    worst = np.zeros(4)
    for q, v in states(kuavo):
        pin.computeCentroidalMomentum(model, data, q, v)
        pin.framesForwardKinematics(model, data, q)
        com = np.asarray(sym.com(q)).ravel()
        frames = np.asarray(sym.frame_positions(q))
        h = np.asarray(sym.momentum(q, v)).ravel()
        A = np.asarray(sym.cmm(q))
        worst[0] = max(worst[0], np.abs(com - data.com[0]).max())
        worst[1] = max(worst[1], np.abs(frames - [data.oMf[i].translation for i in kuavo.contact_frame_ids]).max())
        worst[2] = max(worst[2], np.abs(h - data.hg.vector).max())
        worst[3] = max(worst[3], np.abs(A - pin.computeCentroidalMap(model, data, q)).max())
    assert np.all(worst <= TOL), dict(zip(("com", "contacts", "A q̇", "A"), worst, strict=True))


def test_inverse_dynamics_matches_pinocchio(kuavo, sym):
    """τ = RNEA(q, q̇, q̈) − Σ J_iᵀ f_i (world-aligned point Jacobians), armature included."""
    model, data = kuavo.pin_model, kuavo.create_pin_data()
    rng = np.random.default_rng(5)
    worst = 0.0
    for q, v in states(kuavo):
        a = rng.normal(scale=10.0, size=model.nv)
        f = rng.normal(scale=200.0, size=(3, 4))
        expected = pin.rnea(model, data, q, v, a).copy()
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        for i, frame_id in enumerate(kuavo.contact_frame_ids):
            expected -= pin.getFrameJacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)[:3].T @ f[:, i]
        worst = max(worst, np.abs(np.asarray(sym.inverse_dynamics(q, v, a, f)).ravel() - expected).max())
    assert worst <= TOL * 100, worst  # torques are O(100 N·m): 1e-7 N·m is 1e-9 relative


def test_the_oracle_would_see_a_wrong_axis(kuavo):
    """Flip the left knee axis in a copy of the model: the symbolic contact points must differ."""
    model = kuavo.pin_model.copy()
    knee = model.getJointId("l_knee_pitch")
    model.joints[knee] = pin.JointModelRevoluteUnaligned(np.array([0.0, 1.0, 0.0]))
    model.joints[knee].setIndexes(knee, kuavo.pin_model.joints[knee].idx_q, kuavo.pin_model.joints[knee].idx_v)

    class Wrong:
        pin_model = model
        contact_frames = kuavo.contact_frames

    wrong = build_symbolic_kinematics(Wrong())
    q = kuavo.q_nominal.copy()
    data = kuavo.create_pin_data()
    pin.framesForwardKinematics(kuavo.pin_model, data, q)
    right = np.array([data.oMf[i].translation for i in kuavo.contact_frame_ids])
    assert np.abs(np.asarray(wrong.frame_positions(q)) - right).max() > 1e-3


def test_expressions_are_differentiable(sym):
    """CasADi can build the Jacobians the NLP needs (checked against finite differences)."""
    J = ca.Function("J", [sym.q], [ca.jacobian(sym.p_W_com, sym.q)])
    kuavo = load_kuavo()
    q = kuavo.q_nominal.copy()
    eps = 1e-6
    Jq = np.asarray(J(q))
    for k in (0, 2, 9, 12):
        dq = np.zeros_like(q)
        dq[k] = eps
        fd = (np.asarray(sym.com(q + dq)) - np.asarray(sym.com(q - dq))).ravel() / (2 * eps)
        np.testing.assert_allclose(Jq[:, k], fd, atol=1e-8)
