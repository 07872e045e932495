"""Pinocchio (from the URDF) and MuJoCo (from the MJCF) describe the same robot.

Oracle: two independent parsers and two independent dynamics libraries. For 100
random in-limit configurations (and random velocities) the CoM, the rotational
CCRBI, the four contact points, the centroidal momentum and the joint-space
mass matrix must agree to 1e-9.
"""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from kuavo_description.model import load_kuavo

TOL = 1e-9
N_CONFIGS = 100


@pytest.fixture(scope="module")
def kuavo():
    return load_kuavo()


def random_states(kuavo, n=N_CONFIGS, seed=1):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = kuavo.random_configuration(rng)
        v = rng.normal(scale=2.0, size=kuavo.pin_model.nv)
        yield q, v


def mj_state(kuavo, q, v):
    data = mujoco.MjData(kuavo.mj_model)
    data.qpos[:] = kuavo.mj_qpos_from_pin(q)
    data.qvel[:] = kuavo.mj_qvel_from_pin(q, v)
    mujoco.mj_forward(kuavo.mj_model, data)
    mujoco.mj_subtreeVel(kuavo.mj_model, data)
    return data


def mj_ccrbi(kuavo, data):
    """Rotational CCRBI about the CoM from MuJoCo's per-body inertias (parallel-axis sum)."""
    m = kuavo.mj_model
    com = data.subtree_com[kuavo.base_body_id]
    total = np.zeros((3, 3))
    for b in range(1, m.nbody):
        R = data.ximat[b].reshape(3, 3)
        d = data.xipos[b] - com
        total += R @ np.diag(m.body_inertia[b]) @ R.T + m.body_mass[b] * (d @ d * np.eye(3) - np.outer(d, d))
    return total


def test_total_mass_is_table_i(kuavo):
    assert pin.computeTotalMass(kuavo.pin_model) == pytest.approx(34.5, abs=TOL)
    assert float(np.sum(kuavo.mj_model.body_mass)) == pytest.approx(34.5, abs=TOL)
    assert kuavo.mj_model.body_subtreemass[kuavo.base_body_id] == pytest.approx(34.5, abs=TOL)


def test_dimensions(kuavo):
    assert (kuavo.pin_model.nq, kuavo.pin_model.nv) == (17, 16)
    assert (kuavo.mj_model.nq, kuavo.mj_model.nv, kuavo.mj_model.nu) == (17, 16, 10)


def test_com_ccrbi_and_contact_points_agree(kuavo):
    model, data = kuavo.pin_model, kuavo.create_pin_data()
    worst = {"com": 0.0, "ccrbi": 0.0, "contacts": 0.0}
    for q, v in random_states(kuavo):
        pin.ccrba(model, data, q, v)
        pin.framesForwardKinematics(model, data, q)
        mj = mj_state(kuavo, q, v)
        worst["com"] = max(worst["com"], np.abs(data.com[0] - mj.subtree_com[kuavo.base_body_id]).max())
        worst["ccrbi"] = max(worst["ccrbi"], np.abs(data.Ig.inertia - mj_ccrbi(kuavo, mj)).max())
        p_pin = np.array([data.oMf[i].translation for i in kuavo.contact_frame_ids])
        p_mj = mj.site_xpos[kuavo.contact_site_ids]
        worst["contacts"] = max(worst["contacts"], np.abs(p_pin - p_mj).max())
    assert worst["com"] <= TOL, worst
    assert worst["ccrbi"] <= TOL, worst
    assert worst["contacts"] <= TOL, worst


def test_centroidal_momentum_agrees(kuavo):
    """h_G (Pinocchio A(q) v) equals MuJoCo's subtree momentum; checks the velocity mapping too."""
    model, data = kuavo.pin_model, kuavo.create_pin_data()
    for q, v in random_states(kuavo, n=30, seed=2):
        hg = pin.computeCentroidalMomentum(model, data, q, v)
        mj = mj_state(kuavo, q, v)
        b = kuavo.base_body_id
        np.testing.assert_allclose(hg.linear, 34.5 * mj.subtree_linvel[b], atol=TOL)
        np.testing.assert_allclose(hg.angular, mj.subtree_angmom[b], atol=TOL)
        A = pin.computeCentroidalMap(model, data, q)
        np.testing.assert_allclose(A @ v, hg.vector, atol=TOL)


def test_mass_matrices_agree(kuavo):
    """M_mj = Tᵀ M_pin T with v_pin = T qvel (base linear velocity world -> base frame); armature included."""
    model, data = kuavo.pin_model, kuavo.create_pin_data()
    for q, v in random_states(kuavo, n=30, seed=3):
        M_pin = pin.crba(model, data, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        mj = mj_state(kuavo, q, v)
        M_mj = np.zeros((kuavo.mj_model.nv, kuavo.mj_model.nv))
        mujoco.mj_fullM(kuavo.mj_model, mj, M_mj)
        T = np.zeros((16, 16))
        T[0:3, 0:3] = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix().T
        T[3:6, 3:6] = np.eye(3)
        T[kuavo.pin_v_index, kuavo.mj_qvel_index] = 1.0
        np.testing.assert_allclose(T.T @ M_pin @ T, M_mj, atol=TOL)


def test_the_comparison_can_fail(kuavo):
    """A 1 mm shift of one contact point is seen (the checks above are not vacuous)."""
    model, data = kuavo.pin_model, kuavo.create_pin_data()
    q, v = next(random_states(kuavo, n=1))
    pin.framesForwardKinematics(model, data, q)
    mj = mj_state(kuavo, q, v)
    p_mj = mj.site_xpos[kuavo.contact_site_ids].copy()
    p_mj[0, 0] += 1e-3
    p_pin = np.array([data.oMf[i].translation for i in kuavo.contact_frame_ids])
    assert np.abs(p_pin - p_mj).max() > TOL
