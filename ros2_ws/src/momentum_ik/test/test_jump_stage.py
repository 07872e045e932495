"""The IK stage of the jumping loop: the supervisor's phase → stance, resyncs, WBC targets."""

import numpy as np
import pinocchio as pin
import pytest

from kuavo_description.model import load_kuavo
from momentum_ik.ik_controller import CentroidalIkController
from momentum_ik.jump_stage import JumpIk, stance_override

LEFT = np.array([True, False])


@pytest.fixture(scope="module")
def kuavo():
    return load_kuavo()


def test_stance_follows_the_phase():
    assert stance_override("launch", LEFT) is None and stance_override("stance", LEFT) is None
    np.testing.assert_array_equal(stance_override("flight", np.array([True, True])), np.zeros(4, bool))
    np.testing.assert_array_equal(stance_override("landing", LEFT), [True, True, False, False])


def test_resync_at_takeoff_and_touchdown_only_and_targets_by_phase(kuavo):
    controller = CentroidalIkController(kuavo)
    calls = []
    original = controller.resync
    controller.resync = lambda q, v: (calls.append(len(calls)), original(q, v))
    stage = JumpIk(controller, force_feedforward=("launch",), momentum_task=("landing",))
    q, v = kuavo.q_nominal.copy(), np.zeros(kuavo.pin_model.nv)
    feet = np.array([True, True])
    sequence = ["stance", "launch", "launch", "flight", "flight", "landing", "landing", "stance"]
    references = []
    for k, phase in enumerate(sequence):
        _, ref = stage.step(0.002 * k, q, v, None, 0.002, phase, feet if phase != "landing" else LEFT)
        references.append(ref)
    assert len(calls) == 2  # entering flight and entering landing
    by_phase = dict(zip(sequence, references, strict=True))
    np.testing.assert_array_equal(by_phase["flight"].stance, np.zeros(4, bool))
    np.testing.assert_array_equal(by_phase["landing"].stance, [True, True, False, False])
    assert by_phase["landing"].h_ref is not None and by_phase["launch"].h_ref is None
    assert by_phase["flight"].h_ref is None and by_phase["flight"].f_W is None
    assert [r.landing for r in references] == [phase == "landing" for phase in sequence]
    assert all(np.all(np.isfinite(r.q)) and r.a.shape == (kuavo.pin_model.nv,) for r in references)


def test_the_landing_phase_selects_the_landing_orientation_gain(kuavo):
    controller = CentroidalIkController(kuavo)
    stage = JumpIk(controller)
    q, v = kuavo.q_nominal.copy(), np.zeros(kuavo.pin_model.nv)
    seen = []
    for k, phase in enumerate(["launch", "flight", "landing", "stance"]):
        stage.step(0.002 * k, q, v, None, 0.002, phase, np.array([True, True]))
        seen.append(controller.ik.landing)
    assert seen == [False, False, True, False]


def test_the_ik_follows_the_measured_configuration_in_the_landing_phase_only(kuavo):
    controller = CentroidalIkController(kuavo)
    calls = []
    original = controller.follow
    controller.follow = lambda q, dt: (calls.append(phase), original(q, dt))
    stage = JumpIk(controller)
    q, v = kuavo.q_nominal.copy(), np.zeros(kuavo.pin_model.nv)
    sequence = ["stance", "launch", "flight", "flight", "landing", "landing", "landing", "stance", "stance"]
    for k, phase in enumerate(sequence):
        stage.step(0.002 * k, q, v, None, 0.002, phase, np.array([True, True]))
    assert calls == ["landing", "landing"]  # the first landing tick resyncs instead
    calls.clear()
    stage = JumpIk(controller, follow_measured=())
    for k, phase in enumerate(sequence):
        stage.step(0.002 * k, q, v, None, 0.002, phase, np.array([True, True]))
    assert calls == []


def test_follow_relaxes_the_ik_configuration_toward_the_measured_one(kuavo):
    model = kuavo.pin_model
    controller = CentroidalIkController(kuavo)
    q_ik = kuavo.q_nominal.copy()
    controller.reset(q_ik)
    v_ik = np.linspace(-0.5, 0.5, model.nv)
    controller.ik.v = v_ik.copy()
    q_measured = pin.integrate(model, q_ik, np.linspace(0.1, -0.1, model.nv))
    tau = controller.ik.config.follow_time_constant
    controller.follow(q_measured, 0.002)
    share = 1.0 - np.exp(-0.002 / tau)
    expected = pin.integrate(model, q_ik, share * pin.difference(model, q_ik, q_measured))
    np.testing.assert_allclose(controller.ik.q, expected, atol=1e-12)
    np.testing.assert_allclose(controller.ik.v, v_ik)  # its own velocity is kept
    for _ in range(round(10 * tau / 0.002)):  # ten time constants: e^-10 of the gap is left
        controller.follow(q_measured, 0.002)
    assert np.abs(pin.difference(model, q_measured, controller.ik.q)).max() < 1e-4 * 0.1
    before = controller.ik.q.copy()
    with pytest.raises(ValueError, match="finite"):
        controller.follow(np.full(model.nq, np.nan), 0.002)
    np.testing.assert_array_equal(controller.ik.q, before)  # a bad measurement changes nothing
