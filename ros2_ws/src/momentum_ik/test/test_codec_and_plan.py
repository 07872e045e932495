"""/ik/reference codec round trip and rejections; plan sampling; the IK controller's modes."""

import numpy as np
import pinocchio as pin
import pytest

from cdm_planner import reference_codec
from kuavo_description.model import load_kuavo
from momentum_ik import ik_codec
from momentum_ik.ik_controller import CentroidalIkController
from momentum_ik.kinematics import WholeBodyKinematics
from momentum_ik.plan_sampling import MpcPlan, PlanRejected


@pytest.fixture(scope="module")
def kuavo():
    return load_kuavo()


def test_reference_round_trip(kuavo):
    rng = np.random.default_rng(0)
    q = kuavo.random_configuration(rng)
    v = rng.normal(size=16)
    stance = np.array([True, True, False, False])
    ref = ik_codec.msg_to_reference(kuavo, ik_codec.reference_to_msg(kuavo, 12.346, q, v, stance))
    assert ref.t == pytest.approx(12.346, abs=1e-9)
    np.testing.assert_allclose(pin.difference(kuavo.pin_model, q, ref.q), 0.0, atol=1e-12)
    np.testing.assert_allclose(ref.v, v, atol=1e-12)
    np.testing.assert_array_equal(ref.stance, stance)
    assert ref.a is None and ref.f_W is None and ref.h is None
    # With the acceleration and the WBC's force and momentum targets.
    a, f_W, h = rng.normal(size=16), rng.normal(size=(4, 3)) * 100.0, rng.normal(size=3)
    full = ik_codec.msg_to_reference(kuavo, ik_codec.reference_to_msg(kuavo, 1.0, q, v, stance, a, f_W, h))
    np.testing.assert_allclose(full.a, a, atol=1e-12)
    np.testing.assert_array_equal(full.f_W, f_W)
    np.testing.assert_array_equal(full.h, h)
    np.testing.assert_allclose(full.v, v, atol=1e-12)
    assert not full.landing and not ref.landing
    landing = ik_codec.msg_to_reference(kuavo, ik_codec.reference_to_msg(kuavo, 1.0, q, v, stance, landing=True))
    assert landing.landing and "phase/landing" in ik_codec.reference_to_msg(kuavo, 1.0, q, v, stance, landing=True).name


def test_through_the_wire_is_what_a_receiver_decodes_bit_for_bit(kuavo):
    """The in-process loop's stand-in for /ik/reference rounds as the message does, no more."""
    from momentum_ik.reference_wire import through_the_wire

    rng = np.random.default_rng(3)
    for _ in range(20):
        q = kuavo.random_configuration(rng)
        v, a = rng.normal(size=16), rng.normal(size=16)
        decoded = ik_codec.msg_to_reference(kuavo, ik_codec.reference_to_msg(kuavo, 1.0, q, v, np.ones(4, bool), a))
        q_w, v_w, a_w = through_the_wire(q, v, a)
        np.testing.assert_array_equal(q_w, decoded.q)
        np.testing.assert_array_equal(v_w, decoded.v)
        np.testing.assert_array_equal(a_w, decoded.a)
        np.testing.assert_allclose(pin.difference(kuavo.pin_model, q, q_w), 0.0, atol=1e-12)
        np.testing.assert_allclose(v_w, v, atol=1e-12)
    assert through_the_wire(q, v, None)[2] is None


def test_reference_rejections(kuavo):
    q, v = kuavo.q_nominal, np.zeros(16)
    good = ik_codec.reference_to_msg(kuavo, 1.0, q, v, np.ones(4, bool))
    cases = {
        "frame_id": lambda m: setattr(m.header, "frame_id", "odom"),
        "lacks": lambda m: (
            setattr(m, "name", m.name[1:]),
            setattr(m, "position", m.position[1:]),
            setattr(m, "velocity", m.velocity[1:]),
        ),
        "positions": lambda m: setattr(m, "position", m.position[:-1]),
        "non-finite": lambda m: setattr(m, "velocity", [float("nan"), *list(m.velocity[1:])]),
        "efforts": lambda m: setattr(m, "effort", [0.0]),
        "some but not all": lambda m: (
            setattr(m, "name", [*m.name, "momentum/x"]),
            setattr(m, "position", [*m.position, 1.0]),
            setattr(m, "velocity", [*m.velocity, 0.0]),
        ),
    }
    for reason, spoil in cases.items():
        msg = ik_codec.reference_to_msg(kuavo, 1.0, q, v, np.ones(4, bool))
        spoil(msg)
        with pytest.raises(ik_codec.ReferenceRejected, match=reason):
            ik_codec.msg_to_reference(kuavo, msg)
    ik_codec.msg_to_reference(kuavo, good)


def plan_channels(kuavo, n=11, dt=0.01, lift_left_after=None):
    kin = WholeBodyKinematics(kuavo)
    kin.update(kuavo.q_nominal)
    t = np.arange(n) * dt
    r = kin.p_W_com + np.outer(t, [0.1, 0.0, 0.0])
    rho = np.tile(kin.p_W_contacts.reshape(12), (n, 1))
    stance = np.ones((n, 4))
    if lift_left_after is not None:
        stance[lift_left_after:, :2] = 0.0
        rho[lift_left_after:, [2, 5]] += np.linspace(0.0, 0.02, n - lift_left_after)[:, None]
    return {
        "t": t[:, None],
        "stance": stance,
        "r": r,
        "rd": np.tile([0.1, 0.0, 0.0], (n, 1)),
        "h": np.zeros((n, 3)),
        "L": np.zeros((n, 3)),
        "rho": rho,
        "f": np.zeros((n, 12)),
    }


def test_plan_sampling_interpolates_and_differences(kuavo):
    channels = plan_channels(kuavo, lift_left_after=5)
    msg = reference_codec.encode_channels(channels, {"kind": "mpc_plan", "t_start": 2.0, "state_stamp": 2.0})
    plan = MpcPlan.from_channels(*reference_codec.decode_channels(msg))
    s = plan.sample(2.025)
    np.testing.assert_allclose(s.p_W_com, channels["r"][2] + 0.5 * (channels["r"][3] - channels["r"][2]))
    np.testing.assert_array_equal(s.stance, [True] * 4)
    s = plan.sample(2.075)
    np.testing.assert_array_equal(s.stance, [False, False, True, True])
    np.testing.assert_allclose(s.v_W_contacts[0], [0.0, 0.0, 0.02 / 5 / 0.01], atol=1e-12)
    np.testing.assert_allclose(plan.sample(5.0).p_W_com, channels["r"][-1])  # held at the end
    with pytest.raises(PlanRejected, match="kind"):
        MpcPlan.from_channels(channels, {"kind": "jump", "t_start": "0"})
    with pytest.raises(PlanRejected, match="lacks"):
        MpcPlan.from_channels({k: v for k, v in channels.items() if k != "h"}, {"kind": "mpc_plan", "t_start": "0"})
    bad = {**channels, "r": np.full_like(channels["r"], np.nan)}
    with pytest.raises(PlanRejected, match="non-finite"):
        MpcPlan.from_channels(bad, {"kind": "mpc_plan", "t_start": "0"})


def test_held_stance_points_stay_at_their_knot_until_the_interval_ends(kuavo):
    """The MPC moves a lifting foot's ρ over the last stance interval (its Δρ is free from the
    last stance knot to the first flight knot), but the interval's force acts at the stance
    knot's point. ``hold_stance`` (CmikConfig.stance_feet = "held") keeps a stance point there
    at rate 0 until the interval ends; the default interpolates, and lifts the IK's feet 10 ms
    before takeoff (here 3 m/s, the MPC's step bound)."""
    channels = plan_channels(kuavo, lift_left_after=5)
    channels["rho"][5:, [2, 5]] += 0.03  # the first flight knot already 3 cm up
    plan = MpcPlan.from_channels(channels, {"kind": "mpc_plan", "t_start": "2.0"})
    rho = channels["rho"].reshape(-1, 4, 3)
    for t in (2.040, 2.045, 2.0499):  # the last stance interval [2.04, 2.05)
        held, planned = plan.sample(t, hold_stance=True), plan.sample(t)
        np.testing.assert_array_equal(held.stance, [True] * 4)
        np.testing.assert_array_equal(held.p_W_contacts, rho[4])
        np.testing.assert_array_equal(held.v_W_contacts, np.zeros((4, 3)))
        np.testing.assert_allclose(planned.v_W_contacts[:2], [[0.0, 0.0, 3.0]] * 2, atol=1e-9)
        np.testing.assert_allclose(planned.p_W_contacts[:2, 2], rho[4, :2, 2] + 3.0 * (t - 2.04), atol=1e-12)
        np.testing.assert_array_equal(planned.p_W_contacts[2:], held.p_W_contacts[2:])  # the right foot stays
    # The first flight interval: the lifted points interpolate and move, held or not.
    held, planned = plan.sample(2.055, hold_stance=True), plan.sample(2.055)
    np.testing.assert_array_equal(held.stance, [False, False, True, True])
    np.testing.assert_allclose(held.p_W_contacts[:2], 0.5 * (rho[5, :2] + rho[6, :2]))
    np.testing.assert_allclose(held.v_W_contacts[0], [0.0, 0.0, 0.02 / 5 / 0.01], atol=1e-12)
    np.testing.assert_array_equal(held.p_W_contacts, planned.p_W_contacts)


def _about_y(deg):
    return np.array([0.0, np.sin(np.radians(deg) / 2), 0.0, np.cos(np.radians(deg) / 2)])


def test_the_plans_torso_orientation_is_slerped_and_checked(kuavo):
    channels = plan_channels(kuavo)
    channels["quat_WB"] = np.array([_about_y(2.0 * k) for k in range(11)])  # 2° per 10 ms knot
    msg = reference_codec.encode_channels(channels, {"kind": "mpc_plan", "t_start": 2.0, "state_stamp": 2.0})
    plan = MpcPlan.from_channels(*reference_codec.decode_channels(msg))
    from kuavo_description.model import pitch_deg

    assert pitch_deg(plan.torso_orientation(2.025)) == pytest.approx(5.0, abs=1e-9)
    assert pitch_deg(plan.torso_orientation(9.0)) == pytest.approx(20.0, abs=1e-9)  # held at the end
    without = MpcPlan.from_channels(plan_channels(kuavo), {"kind": "mpc_plan", "t_start": "0"})
    assert without.torso_orientation(0.0) is None
    for bad, reason in ((channels["quat_WB"][:, :3], "wrong widths"), (2.0 * channels["quat_WB"], "not unit")):
        with pytest.raises(PlanRejected, match=reason):
            MpcPlan.from_channels({**channels, "quat_WB": bad}, {"kind": "mpc_plan", "t_start": "0"})


def test_planned_torso_nominal_takes_r_star_from_the_plan_in_stance_only(kuavo):
    """``CmikConfig.torso_nominal``: "planned" makes Eq. (21)'s R* the plan's torso where the
    plan carries it and a point is in stance; "level" (the default) keeps it upright. In flight
    it is level either way, and the IK's reference moves toward R* only where it is asked to."""
    from momentum_ik.config import CmikConfig

    channels = plan_channels(kuavo)
    channels["quat_WB"] = np.tile(_about_y(20.0), (11, 1))
    plan = MpcPlan.from_channels(channels, {"kind": "mpc_plan", "t_start": "0.0", "state_stamp": "0.0"})
    q, v = kuavo.q_nominal.copy(), np.zeros(16)
    pitch = {}
    for option in ("level", "planned"):
        controller = CentroidalIkController(kuavo, CmikConfig(torso_nominal=option, k_R=3.0))
        controller.step(0.0, q, v, None, 0.002)
        target, _, _ = controller._plan_target(plan, 0.01, v, None)
        flight, _, _ = controller._plan_target(plan, 0.01, v, np.zeros(4, bool))
        np.testing.assert_allclose(flight.R_W_torso_nominal, controller.R_star, atol=1e-12)
        if option == "level":
            np.testing.assert_allclose(target.R_W_torso_nominal, controller.R_star, atol=1e-12)
        else:
            x, y, z, w = _about_y(20.0)
            np.testing.assert_allclose(
                target.R_W_torso_nominal, pin.Quaternion(w, x, y, z).toRotationMatrix(), atol=1e-12
            )
        for k in range(1, 40):
            step = controller.step(0.002 * k, q, v, plan, 0.002)
        pitch[option] = float(np.degrees(pin.rpy.matrixToRpy(pin.Quaternion(step.q[6], *step.q[3:6]).matrix())[1]))
    assert abs(pitch["level"]) < 0.5 and pitch["planned"] > 2.0


def test_the_stance_feet_option_is_checked():
    from kuavo_description.typed_config import ConfigError
    from momentum_ik.config import CmikConfig

    assert CmikConfig().stance_feet == "planned"
    with pytest.raises(ConfigError, match="stance_feet"):
        CmikConfig(stance_feet="hold")
    assert CmikConfig().torso_nominal == "level"
    with pytest.raises(ConfigError, match="torso_nominal"):
        CmikConfig(torso_nominal="plan")


def test_controller_holds_without_a_plan_and_lifts_a_swing_foot_with_the_landing_law(kuavo):
    controller = CentroidalIkController(kuavo)
    q, v = kuavo.q_nominal.copy(), np.zeros(16)
    step = controller.step(0.0, q, v, None, 0.002)
    assert step.mode == "hold" and step.stance.all()
    np.testing.assert_allclose(pin.difference(kuavo.pin_model, q, step.q), 0.0, atol=1e-6)  # start-up: as placed
    channels = plan_channels(kuavo, lift_left_after=1)
    plan = MpcPlan.from_channels(channels, {"kind": "mpc_plan", "t_start": "0.0", "state_stamp": "0.0"})
    for k in range(1, 20):
        step = controller.step(0.002 * k, q, v, plan, 0.002)
    assert step.mode == "plan"
    np.testing.assert_array_equal(step.stance, [False, False, True, True])
    kin = WholeBodyKinematics(kuavo)
    kin.update(step.q)
    lifted = kin.p_W_contacts[:2, 2] - channels["rho"][0, [2, 5]]
    assert np.all(lifted > 0.001)  # the left foot goes up
    np.testing.assert_allclose(kin.p_W_contacts[2:], channels["rho"][0].reshape(4, 3)[2:], atol=1e-4)  # right stays
    q = q.copy()
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(0.0, 0.05, 0.3)).coeffs()  # the jump turned and tilted the robot
    stale = controller.step(1.0, q, v, plan, 0.002)  # plan 1 s old: hold, the CoM over the feet
    assert stale.mode == "hold" and stale.stance.all()
    np.testing.assert_allclose(
        controller.R_star, pin.rpy.rpyToMatrix(0.0, 0.0, 0.3), atol=1e-12
    )  # level, facing as now
    kin.update(kuavo.q_nominal)
    p_stand = kin.p_W_com[:2] - kin.p_W_contacts[:, :2].mean(axis=0)  # as it stood at start-up
    assert abs(p_stand[0]) > 0.005  # home's CoM is 7 mm ahead of the feet's centre
    kin.update(q)
    c, s = np.cos(0.3), np.sin(0.3)
    p_W_stand = np.array([[c, -s], [s, c]]) @ p_stand  # turned with the heading
    np.testing.assert_allclose(
        controller.hold.p_W_com[:2], kin.p_W_contacts[:, :2].mean(axis=0) + p_W_stand, atol=1e-12
    )
    np.testing.assert_allclose(controller.hold.p_W_com[2], kin.p_W_com[2], atol=1e-12)
