"""x_0 from an estimate equals what MuJoCo (the other model) says about the same state."""

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from cdm_mpc.problem import MpcInputError
from cdm_mpc.state_adapter import StateAdapter
from kuavo_description.model import load_kuavo


@pytest.fixture(scope="module")
def kuavo():
    return load_kuavo()


def test_state_matches_mujoco(kuavo):
    adapter = StateAdapter(kuavo)
    m = kuavo.mj_model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = kuavo.random_configuration(rng)
        v = rng.normal(size=kuavo.pin_model.nv)
        d.qpos[:] = kuavo.mj_qpos_from_pin(q)
        d.qvel[:] = kuavo.mj_qvel_from_pin(q, v)
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        s = adapter.state(q, v)
        root = kuavo.base_body_id
        np.testing.assert_allclose(s.r, d.subtree_com[root], atol=1e-9)
        np.testing.assert_allclose(s.rd, d.subtree_linvel[root], atol=1e-9)
        np.testing.assert_allclose(s.rho, d.site_xpos[list(kuavo.contact_site_ids)], atol=1e-9)
        R = pin.exp3(s.L)
        np.testing.assert_allclose(R, d.xmat[root].reshape(3, 3), atol=1e-9)
        assert s.vector().shape == (24,)


def test_bad_estimates_are_rejected(kuavo):
    adapter = StateAdapter(kuavo)
    q, v = kuavo.q_nominal.copy(), np.zeros(kuavo.pin_model.nv)
    with pytest.raises(MpcInputError, match="expected 17"):
        adapter.state(q[:-1], v)
    bad = q.copy()
    bad[0] = np.nan
    with pytest.raises(MpcInputError, match="non-finite"):
        adapter.state(bad, v)
    bad = q.copy()
    bad[3:7] = (0.0, 0.0, 0.0, 2.0)
    with pytest.raises(MpcInputError, match="quaternion"):
        adapter.state(bad, v)
