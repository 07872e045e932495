"""CDM vs SRBM inertia (Eq. 8-15): the CDM follows the legs, and predicts a flight rotation MuJoCo confirms."""

import casadi as ca
import mujoco
import numpy as np
import pinocchio as pin
import pytest

from cdm_mpc.inertia_model import CentroidalInertiaModel, InertiaModelConfig
from kuavo_description.centroidal_inertia import leg_frame_rotation
from kuavo_description.model import load_kuavo
from kuavo_description.typed_config import ConfigError


@pytest.fixture(scope="module")
def kuavo():
    return load_kuavo()


@pytest.fixture(scope="module")
def cdm(kuavo):
    return CentroidalInertiaModel(kuavo)


@pytest.fixture(scope="module")
def srbm(kuavo):
    return CentroidalInertiaModel(kuavo, InertiaModelConfig(model="srbm"))


def leg_length(kuavo, data, q):
    pin.framesForwardKinematics(kuavo.pin_model, data, q)
    rho = np.mean([data.oMf[i].translation for i in kuavo.contact_frame_ids], axis=0)
    return pin.centerOfMass(kuavo.pin_model, data, q, False) - rho


def test_numeric_and_symbolic_inertia_agree(cdm):
    xi = ca.SX.sym("xi", 3)
    f = ca.Function("I", [xi], [cdm.inertia_symbolic(xi)])
    rng = np.random.default_rng(0)
    for _ in range(50):
        v = rng.normal(size=3) * 0.2 + np.array([0, 0, 0.55])
        np.testing.assert_allclose(np.asarray(f(v)), cdm.inertia(v), atol=1e-12)


def test_leg_frame_matches_the_description_package(cdm):
    from cdm_mpc.inertia_model import _leg_frame_rotation

    rng = np.random.default_rng(1)
    for _ in range(50):
        xi = rng.normal(size=3) * 0.2 + np.array([0, 0, 0.55])
        np.testing.assert_allclose(np.array(_leg_frame_rotation(xi, np)), leg_frame_rotation(xi), atol=1e-12)


def test_srbm_is_constant_and_equals_the_nominal_ccrbi(kuavo, srbm):
    model, data = kuavo.pin_model, kuavo.create_pin_data()
    pin.ccrba(model, data, kuavo.q_nominal, np.zeros(model.nv))
    np.testing.assert_allclose(srbm.inertia(np.array([0.1, 0.0, 0.4])), data.Ig.inertia, atol=1e-12)
    np.testing.assert_allclose(srbm.inertia(np.array([0.0, 0.0, 0.6])), data.Ig.inertia, atol=1e-12)


def test_bad_config_and_input_are_rejected(kuavo, cdm):
    with pytest.raises(ConfigError, match="inertia model"):
        InertiaModelConfig(model="lip")
    with pytest.raises(ValueError, match="finite"):
        cdm.inertia(np.array([np.nan, 0.0, 0.5]))


def crouch(kuavo, knee):
    q = kuavo.q_nominal.copy()
    for side in ("l", "r"):
        q[kuavo.pin_q_index[kuavo.joint_names.index(f"{side}_knee_pitch")]] = knee
        q[kuavo.pin_q_index[kuavo.joint_names.index(f"{side}_hip_pitch")]] = -knee / 2
        q[kuavo.pin_q_index[kuavo.joint_names.index(f"{side}_ankle_pitch")]] = -knee / 2
    return q


def test_cdm_tracks_the_true_ccrbi_when_the_legs_fold(kuavo, cdm, srbm):
    """Pinocchio's CCRBI (ccrba) is the oracle; over crouch depths the CDM error is well below the SRBM's."""
    model, data = kuavo.pin_model, kuavo.create_pin_data()
    err_cdm, err_srbm = [], []
    for knee in np.linspace(-0.2, -1.9, 12):
        q = crouch(kuavo, knee)
        pin.ccrba(model, data, q, np.zeros(model.nv))
        truth = data.Ig.inertia.copy()
        xi = leg_length(kuavo, data, q)
        err_cdm.append(np.abs(cdm.inertia(xi) - truth)[[0, 1], [0, 1]].max())
        err_srbm.append(np.abs(srbm.inertia(xi) - truth)[[0, 1], [0, 1]].max())
    print(f"\nmax |ΔI_xx,yy| over crouches: CDM {max(err_cdm):.3f}, SRBM {max(err_srbm):.3f} kg·m²")
    assert max(err_cdm) < 0.5 * max(err_srbm)


def flight_rollout(kuavo, omega_pitch=3.0, tuck_time=0.25, duration=0.4):
    """MuJoCo, no ground contact: the robot spins about pitch while PD tucks the legs (knees to −1.8 rad)."""
    m = kuavo.mj_model
    d = mujoco.MjData(m)
    q0 = kuavo.q_nominal.copy()
    q0[2] = 2.0 + 5.0 * duration**2  # high enough to fall freely for the whole rollout
    d.qpos[:] = kuavo.mj_qpos_from_pin(q0)
    v0 = np.zeros(kuavo.pin_model.nv)
    v0[4] = omega_pitch
    d.qvel[:] = kuavo.mj_qvel_from_pin(q0, v0)
    mujoco.mj_forward(m, d)
    target_end = crouch(kuavo, -1.8)[kuavo.pin_q_index]
    start = q0[kuavo.pin_q_index]
    qs, vs = [], []
    steps = round(duration / m.opt.timestep)
    for k in range(steps):
        q = kuavo.pin_q_from_mj(d.qpos)
        v = kuavo.pin_v_from_mj(d.qpos, d.qvel)
        qs.append(q)
        vs.append(v)
        s = min(k * m.opt.timestep / tuck_time, 1.0)
        blend = 0.5 - 0.5 * np.cos(np.pi * s)
        q_des = start + blend * (target_end - start)
        tau = 400.0 * (q_des - q[kuavo.pin_q_index]) - 15.0 * v[kuavo.pin_v_index]
        d.ctrl[kuavo.mj_actuator_index] = np.clip(tau, -kuavo.torque_limits, kuavo.torque_limits)
        mujoco.mj_step(m, d)
    assert d.ncon == 0
    return np.array(qs), np.array(vs), m.opt.timestep


def test_in_flight_cdm_predicts_the_rotation_srbm_misses(kuavo, cdm, srbm):
    """The reason for the paper: with h conserved in flight, folding the legs speeds up the rotation.

    Oracle: L_true = Σ ^ω̄I_h(q)⁻¹ h Δt with Pinocchio's CCRBI and momentum along the MuJoCo rollout.
    """
    qs, vs, dt = flight_rollout(kuavo)
    model, data = kuavo.pin_model, kuavo.create_pin_data()
    h, truth, xi = [], [], []
    for q, v in zip(qs, vs, strict=True):
        pin.ccrba(model, data, q, v)
        h.append(data.hg.angular.copy())
        truth.append(np.linalg.solve(data.Ig.inertia, data.hg.angular))
        xi.append(leg_length(kuavo, data, q))
    h = np.array(h)
    assert np.abs(h - h[0]).max() < 1e-2 * np.abs(h[0]).max()  # momentum is conserved in flight
    L_true = np.sum(truth, axis=0) * dt
    h0 = np.tile(h[0], (len(xi), 1))
    L_cdm = cdm.integrate_orientation(np.zeros(3), np.array(xi), h0, dt)[-1]
    L_srbm = srbm.integrate_orientation(np.zeros(3), np.array(xi), h0, dt)[-1]
    pitch = [1]
    e_cdm, e_srbm = abs(L_cdm[pitch] - L_true[pitch])[0], abs(L_srbm[pitch] - L_true[pitch])[0]
    print(
        f"\npitch after {len(xi) * dt:.2f} s: true {L_true[1]:.3f}, CDM {L_cdm[1]:.3f} (error {e_cdm:.3f}), "
        f"SRBM {L_srbm[1]:.3f} (error {e_srbm:.3f}) rad"
    )
    assert abs(L_cdm[1] - L_srbm[1]) > 0.05  # the two models disagree visibly
    assert e_cdm < 0.5 * e_srbm


def test_the_mpc_predicts_the_flight_rotation_with_cdm_not_with_srbm(kuavo):
    """Through the MPC itself: a 1 s flight horizon whose reference feet follow the MuJoCo tuck.

    The solution's L (Eq. 15 inside the MPC) is compared with the rotation Pinocchio computes
    along the rollout, for the CDM and the SRBM option of the same solver.
    """
    import dataclasses

    from cdm_mpc.fast_solver import FastMpc
    from cdm_mpc.problem import MpcConfig, MpcReference, MpcState

    base = MpcConfig()
    qs, vs, dt_sim = flight_rollout(kuavo, duration=1.01)
    stride = round(base.dt / dt_sim)
    model, data = kuavo.pin_model, kuavo.create_pin_data()
    r, rd, h, rho, truth = [], [], [], [], []
    for q, v in zip(qs[::stride], vs[::stride], strict=True):
        pin.ccrba(model, data, q, v)
        r.append(data.com[0].copy())
        rd.append(data.hg.linear / kuavo.total_mass)
        h.append(data.hg.angular.copy())
        truth.append(np.linalg.solve(data.Ig.inertia, data.hg.angular))
        pin.framesForwardKinematics(model, data, q)
        rho.append([data.oMf[i].translation.copy() for i in kuavo.contact_frame_ids])
    n = base.knots + 1
    r, rd, h, rho = (np.array(a)[:n] for a in (r, rd, h, rho))
    L_true = np.vstack([np.zeros(3), np.cumsum(np.array(truth)[: n - 1] * base.dt, axis=0)])
    reference = MpcReference(r=r, rd=rd, h=h, rho=rho, contact=np.zeros((n, 4), dtype=bool), L_final=L_true[-1])
    state = MpcState(r=r[0], rd=rd[0], h=h[0], L=np.zeros(3), rho=rho[0])
    predictions = {}
    for name in ("cdm", "srbm"):
        # The falling feet move faster than the 3 m/s swing limit; no terminal pull on L: pure prediction.
        config = dataclasses.replace(base, swing_step=0.5, w_orientation=0.0, inertia=InertiaModelConfig(model=name))
        solution = FastMpc(config, kuavo).solve(state, reference, max_iterations=30)
        assert np.abs(solution.rho - rho).max() < 0.01  # the MPC's feet follow the tuck
        predictions[name] = solution.L[40, 1]  # after 0.4 s, as the model-level test
    e_cdm, e_srbm = abs(predictions["cdm"] - L_true[40, 1]), abs(predictions["srbm"] - L_true[40, 1])
    print(
        f"\nMPC pitch after 0.40 s: true {L_true[40, 1]:.3f}, CDM {predictions['cdm']:.3f} (error {e_cdm:.3f}), "
        f"SRBM {predictions['srbm']:.3f} (error {e_srbm:.3f}) rad"
    )
    assert abs(predictions["cdm"] - predictions["srbm"]) > 0.05
    assert e_cdm < 0.5 * e_srbm
