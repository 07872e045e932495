"""The ROS-free simulation core: saturation, limits, noise, disturbances, wrenches, falls."""

import dataclasses

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from kuavo_description.typed_config import ConfigError, from_dict
from kuavo_sim_bridge.config import NoiseConfig, SimConfig
from kuavo_sim_bridge.hold_controller import JointPdHold
from kuavo_sim_bridge.simulation import CommandRejected, Disturbance, DisturbanceRejected, KuavoSim


def hold(sim, ticks):
    law = JointPdHold(sim.kuavo.joint_names, sim.torque_limits)
    q_ref = sim.data.qpos[sim.kuavo.mj_qpos_index].copy()
    frames = []
    for _ in range(ticks):
        s = sim.sense()
        frames.append(s)
        sim.step(law.torques(q_ref, s.joints.position, s.joints.velocity))
    return frames


def lift_into_the_air(sim, height=2.0):
    sim.data.qpos[2] = height
    mujoco.mj_forward(sim.model, sim.data)


def momentum(sim):
    mujoco.mj_forward(sim.model, sim.data)  # velocities of the current state (mj_step leaves them one step old)
    mujoco.mj_subtreeVel(sim.model, sim.data)
    b = sim.kuavo.base_body_id
    return sim.data.subtree_linvel[b] * 34.5, sim.data.subtree_angmom[b].copy()


def test_torques_saturate_at_table_i():
    sim = KuavoSim()
    applied = sim.step(np.full(10, 200.0))
    np.testing.assert_array_equal(applied, sim.torque_limits)
    assert sim.saturated_commands == 1
    np.testing.assert_array_equal(sim.data.actuator_force[sim.kuavo.mj_actuator_index], sim.torque_limits)


@pytest.mark.parametrize(
    ("tau", "reason"),
    [(np.full(9, 1.0), "10 entries"), (np.r_[np.nan, np.zeros(9)], "non-finite"), (np.full(10, 1e6), "peak torque")],
)
def test_bad_commands_are_rejected(tau, reason):
    sim = KuavoSim()
    with pytest.raises(CommandRejected, match=reason):
        sim.step(tau)
    assert sim.tick == 0


def test_joint_limits_hold_under_full_torque():
    sim = KuavoSim(SimConfig(noise=NoiseConfig(enabled=False)))
    lift_into_the_air(sim)
    tau = np.where(np.arange(10) % 5 == 3, -110.0, 0.0)  # both knees flex as hard as they can
    for _ in range(500):
        sim.step(tau)
    knee = sim.data.qpos[sim.kuavo.mj_qpos_index][[3, 8]]
    assert np.all(knee >= np.radians(-120.0) - 0.02), np.degrees(knee)


def test_torque_disturbance_impulse_in_flight():
    """In flight, 20 N·m for 0.1 s adds exactly 2 N·m·s of angular momentum (gravity has no moment about the CoM)."""
    sim = KuavoSim(SimConfig(noise=NoiseConfig(enabled=False)))
    lift_into_the_air(sim)
    _, h0 = momentum(sim)
    sim.add_disturbance(Disturbance(start_time=0.01, duration=0.1, torque_W=(0.0, 20.0, 0.0)))
    for _ in range(100):
        sim.step(np.zeros(10))
    _, h1 = momentum(sim)
    np.testing.assert_allclose(h1 - h0, [0.0, 2.0, 0.0], atol=5e-3)  # implicit integrator: 0.1 %


def test_force_disturbance_impulse_in_flight():
    sim = KuavoSim(SimConfig(noise=NoiseConfig(enabled=False)))
    lift_into_the_air(sim)
    p0, _ = momentum(sim)
    sim.add_disturbance(Disturbance(start_time=0.0, duration=0.1, force_W=(50.0, 0.0, 0.0)))
    for _ in range(50):  # 0.1 s
        sim.step(np.zeros(10))
    p1, _ = momentum(sim)
    np.testing.assert_allclose(p1 - p0, [5.0, 0.0, -34.5 * 9.81 * 0.1], atol=0.05)


@pytest.mark.parametrize(
    ("kwargs", "reason"),
    [
        ({"duration": 0.0}, "duration"),
        ({"duration": 10.0}, "duration"),
        ({"force_W": (1e4, 0.0, 0.0)}, "force"),
        ({"torque_W": (0.0, 1e4, 0.0)}, "torque"),
        ({"torque_W": (0.0, np.nan, 0.0)}, "non-finite"),
    ],
)
def test_bad_disturbances_are_rejected(kwargs, reason):
    sim = KuavoSim()
    d = dataclasses.replace(Disturbance(start_time=0.5, duration=0.1), **kwargs)
    with pytest.raises(DisturbanceRejected, match=reason):
        sim.add_disturbance(d)
    assert sim.disturbances == []


def test_noise_is_seeded_and_has_the_configured_spread():
    def run(seed):
        sim = KuavoSim(SimConfig(seed=seed))
        lift_into_the_air(sim)
        return [sim.sense() for _ in range(2000)]

    a, b, c = run(3), run(3), run(4)
    qa = np.array([f.joints.position for f in a])
    np.testing.assert_array_equal(qa, [f.joints.position for f in b])
    assert not np.array_equal(qa, [f.joints.position for f in c])
    noise = NoiseConfig()
    assert np.std(qa - qa.mean(axis=0)) == pytest.approx(noise.joint_position, rel=0.1)
    gyro = np.array([f.imu.gyro_I for f in a])
    assert np.std(gyro) == pytest.approx(noise.gyro, rel=0.1)


def test_standing_foot_wrenches_carry_the_weight():
    sim = KuavoSim(SimConfig(noise=NoiseConfig(enabled=False)))
    hold(sim, 1500)
    total = np.zeros(3)
    for sole in ("l_sole", "r_sole"):
        w = sim.foot_wrenches()[sole]
        R_WS = sim.data.site_xmat[sim.model.site(sole).id].reshape(3, 3)
        total += R_WS @ w.force_S
        assert w.in_contact
    np.testing.assert_allclose(total, [0.0, 0.0, 34.5 * 9.81], atol=0.02 * 34.5 * 9.81)


def _sole_penetration(sim) -> float:
    """The deepest heel or toe sphere's penetration into the ground [m]."""
    radius = sim.kuavo.params.foot.contact_radius
    centres = sim.data.geom_xpos[[g for geoms in sim._foot_geoms.values() for g in geoms]]
    return float(radius - centres[:, 2].min())


def test_the_soles_contact_time_constant_is_the_models_by_default_and_sets_how_far_they_sink():
    default = KuavoSim(SimConfig(noise=NoiseConfig(enabled=False)))
    model = mujoco.MjModel.from_xml_path(str(default.kuavo.mjcf_path))
    for field in ("geom_solref", "pair_solref", "pair_solreffriction"):  # the MJCF's, untouched
        np.testing.assert_array_equal(getattr(default.model, field), getattr(model, field), err_msg=field)
    np.testing.assert_array_equal(model.pair_solref[default.sole_pairs], [[0.02, 1.0]] * 4)
    np.testing.assert_array_equal(model.pair_solreffriction[default.sole_pairs], [[0.02, 1.0]] * 4)
    firm = KuavoSim(SimConfig(noise=NoiseConfig(enabled=False), sole_contact_timeconst=0.005))
    soles = {g for geoms in firm._foot_geoms.values() for g in geoms}
    assert {int(firm.model.pair_geom2[i]) for i in firm.sole_pairs} == soles
    assert {int(firm.model.pair_geom1[i]) for i in firm.sole_pairs} == {firm.model.geom("floor").id}
    np.testing.assert_array_equal(firm.model.pair_solref[firm.sole_pairs], [[0.005, 1.0]] * 4)
    # the friction follows the normal contact unless set, as with MuJoCo's own contacts
    np.testing.assert_array_equal(firm.model.pair_solreffriction[firm.sole_pairs], [[0.005, 1.0]] * 4)
    np.testing.assert_array_equal(firm.model.geom_solref, model.geom_solref)
    grippy = KuavoSim(SimConfig(noise=NoiseConfig(enabled=False), sole_friction_timeconst=0.002))
    np.testing.assert_array_equal(grippy.model.pair_solreffriction[grippy.sole_pairs], [[0.002, 1.0]] * 4)
    np.testing.assert_array_equal(grippy.model.pair_solref, model.pair_solref)
    both = KuavoSim(SimConfig(sole_contact_timeconst=0.005, sole_friction_timeconst=0.003))
    np.testing.assert_array_equal(both.model.pair_solref[both.sole_pairs, 0], [0.005] * 4)
    np.testing.assert_array_equal(both.model.pair_solreffriction[both.sole_pairs, 0], [0.003] * 4)
    for sim in (default, firm):
        hold(sim, 1000)
    # Standing on the same weight: 1.1 mm deep with 0.02 s, 0.5 mm with 0.005 s (solimp's 1 mm
    # width shares the depth with the time constant).
    soft, stiff = _sole_penetration(default), _sole_penetration(firm)
    assert soft > 8e-4
    assert stiff < soft / 1.5


def test_imu_reads_gravity_when_standing():
    sim = KuavoSim(SimConfig(noise=NoiseConfig(enabled=False)))
    frames = hold(sim, 1000)
    acc = frames[-1].imu.accel_I
    assert np.linalg.norm(acc) == pytest.approx(9.81, rel=0.01)


def test_fall_is_detected_with_a_reason():
    sim = KuavoSim(SimConfig(fallback="zero"))
    for _ in range(1500):
        sim.step(sim.fallback_torques())
    status = sim.fall_status()
    assert status.fallen
    assert "tilt" in status.reason or "base height" in status.reason


def test_standing_is_not_a_fall():
    sim = KuavoSim()
    hold(sim, 500)
    assert not sim.fall_status().fallen


def test_two_kilohertz_physics():
    sim = KuavoSim(SimConfig(physics_rate_hz=2000.0, control_rate_hz=500.0))
    assert sim.config.steps_per_control == 4
    hold(sim, 250)
    assert sim.data.time == pytest.approx(0.5)


@pytest.mark.parametrize(
    ("raw", "reason"),
    [
        ({"physics_rate_hz": 1500.0}, "physics_rate_hz"),
        ({"control_rate_hz": 300.0}, "divide"),
        ({"fallback": "explode"}, "fallback"),
        ({"nosie": {}}, "unknown key"),
        ({"noise": {"gyro": "loud"}}, "number"),
        ({"sole_contact_timeconst": 0.001}, "two physics steps"),
        ({"sole_contact_timeconst": float("nan")}, "sole_contact_timeconst"),
        ({"sole_friction_timeconst": 0.0015}, "sole_friction_timeconst must be at least two physics steps"),
        ({"sole_friction_timeconst": float("inf")}, "sole_friction_timeconst"),
        ({"sole_friction_timeconst": -0.01}, "sole_friction_timeconst"),
    ],
)
def test_config_errors(raw, reason):
    with pytest.raises(ConfigError, match=reason):
        from_dict(SimConfig, raw)


def test_reset_returns_to_home_at_t0():
    sim = KuavoSim()
    hold(sim, 100)
    sim.reset()
    assert sim.tick == 0 and sim.time == 0.0
    np.testing.assert_array_equal(sim.data.qpos, sim.model.key_qpos[sim.kuavo.keyframe_id("home")])


def test_stepping_clock_leaves_out_the_pauses_and_the_flush():
    """A run that steps 1 s of sim in 2 s of wall, pauses 10 s, steps 0.5 s in 3 s and
    then flushes for 3 s has an RTF of 1.5 / 5, not 1.5 / 18 or the last stretch's 0.5 / 3."""
    from kuavo_sim_bridge.simulation import SteppingClock

    clock = SteppingClock()
    assert clock.rtf(0.0, 0.0) == 0.0
    clock.start(100.0, 0.0)
    clock.start(101.0, 0.5)  # already stepping: no new stretch
    assert clock.rtf(101.0, 0.5) == pytest.approx(0.5)
    clock.stop(102.0, 1.0)
    clock.stop(105.0, 1.0)  # already stopped
    assert clock.totals(112.0, 1.0) == (2.0, 1.0)
    clock.start(112.0, 1.0)
    clock.stop(115.0, 1.5)
    assert clock.totals(118.0, 1.5) == (5.0, 1.5)
    assert clock.rtf(118.0, 1.5) == pytest.approx(0.3)


def _imu_misalignment(forward_before_sensing: bool) -> np.ndarray:
    """Per tick of a spinning flight: the angle [rad] between the IMU's orientation and the
    encoders' base orientation (qpos) carried to the IMU site."""
    sim = KuavoSim(SimConfig(noise=NoiseConfig(enabled=False), forward_before_sensing=forward_before_sensing))
    lift_into_the_air(sim)

    def base_rotation():
        w, x, y, z = sim.data.qpos[3:7]
        return Rotation.from_quat([x, y, z, w])

    R_BS = base_rotation().inv() * Rotation.from_quat(sim.sense().imu.quat_WI_xyzw)
    sim.add_disturbance(Disturbance(start_time=0.0, duration=0.1, torque_W=(0.0, 100.0, 0.0)))
    errors = []
    for _ in range(100):
        sim.step(np.zeros(10))
        imu = Rotation.from_quat(sim.sense().imu.quat_WI_xyzw)
        errors.append(((base_rotation() * R_BS).inv() * imu).magnitude())
    return np.array(errors)


def test_forward_before_sensing_puts_the_imu_at_the_encoders_state():
    """MuJoCo's post-step frames are one physics step old: spun up to ≈ 17 rad/s by the torque,
    the IMU lags the encoders' base by 1 ms of rotation; with ``forward_before_sensing`` it agrees."""
    lagging, current = _imu_misalignment(False), _imu_misalignment(True)
    assert current.max() < 1e-9
    assert lagging.max() > 5e-3  # measured 1.7e-2 rad


def test_forward_before_sensing_leaves_the_physics_as_it_is():
    runs = []
    for on in (False, True):
        sim = KuavoSim(SimConfig(noise=NoiseConfig(enabled=False), forward_before_sensing=on))
        sim.add_disturbance(Disturbance(start_time=0.1, duration=0.1, force_W=(60.0, 0.0, 0.0)))
        hold(sim, 300)
        runs.append((sim.data.qpos.copy(), sim.data.qvel.copy()))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
