"""Eq. (9) split and Eq. (11)-(13) approximation."""

import numpy as np
import pinocchio as pin
import pytest

from kuavo_description.centroidal_inertia import (
    ccrbi_decomposition,
    leg_angles,
    leg_frame_rotation,
    leg_length_inertia,
)
from kuavo_description.model import load_kuavo


@pytest.fixture(scope="module")
def kuavo():
    return load_kuavo()


def test_decomposition_sums_to_pinocchio_ccrbi(kuavo):
    """^ω̄I_h^f + ^ω̄I_h^a(q) equals Pinocchio's ccrba rotational part (Oracle: Pinocchio)."""
    model, data = kuavo.pin_model, kuavo.create_pin_data()
    rng = np.random.default_rng(4)
    for _ in range(50):
        q = kuavo.random_configuration(rng)
        split = ccrbi_decomposition(model, data, q)
        pin.ccrba(model, data, q, np.zeros(model.nv))
        np.testing.assert_allclose(split.I_total, data.Ig.inertia, atol=1e-10)
        np.testing.assert_allclose(split.p_W_com, data.com[0], atol=1e-12)
        # Both parts are inertias: symmetric positive definite.
        for part in (split.I_floating, split.I_actuated):
            np.testing.assert_allclose(part, part.T, atol=1e-14)
            assert np.linalg.eigvalsh(part).min() > 0


def test_floating_part_is_torso_only(kuavo):
    """With the legs' masses moved to zero the actuated part vanishes."""
    model = kuavo.pin_model.copy()
    for j in range(2, model.njoints):
        model.inertias[j] = pin.Inertia.Zero()
    data = model.createData()
    split = ccrbi_decomposition(model, data, kuavo.q_nominal)
    np.testing.assert_allclose(split.I_actuated, 0.0, atol=1e-15)
    # The torso alone about its own CoM: its principal moments.
    np.testing.assert_allclose(np.diag(split.I_floating), model.inertias[1].inertia.diagonal(), atol=1e-12)


def test_leg_frame_rotation_aligns_z_with_xi():
    rng = np.random.default_rng(5)
    for _ in range(100):
        xi = rng.normal(size=3)
        xi[2] = abs(xi[2]) + 0.1
        R = leg_frame_rotation(xi)
        np.testing.assert_allclose(R @ [0, 0, 1], xi / np.linalg.norm(xi), atol=1e-12)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert leg_angles(xi)[2] == 0.0


def test_leg_length_inertia_eq13():
    k = np.array([0.51, 0.62, 0.07])
    vertical = leg_length_inertia(k, np.array([0.0, 0.0, 0.5]))
    np.testing.assert_allclose(vertical, np.diag([0.51 * 0.25, 0.62 * 0.25, 0.07]), atol=1e-15)
    tilted = np.array([0.1, -0.2, 0.45])
    I_a = leg_length_inertia(k, tilted)
    n2 = tilted @ tilted
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(I_a)), np.sort([0.51 * n2, 0.62 * n2, 0.07]), atol=1e-14)
    # The leg axis is an eigenvector with the axial moment k_ξ3.
    u = tilted / np.linalg.norm(tilted)
    np.testing.assert_allclose(I_a @ u, 0.07 * u, atol=1e-14)


def test_bad_leg_vector_is_rejected():
    with pytest.raises(ValueError, match="finite and non-zero"):
        leg_angles(np.zeros(3))
    with pytest.raises(ValueError, match="finite and non-zero"):
        leg_angles(np.array([np.nan, 0.0, 1.0]))
