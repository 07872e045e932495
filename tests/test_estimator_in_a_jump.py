"""The state estimator against MuJoCo's ground truth through Case 3's jump, sensor noise on.

The jump is run once with the controllers on ground truth, so the motion does not depend on the
estimator under test; its sensor frames are then replayed through the estimator with and without
the stance points' velocity gate. At push-off the heel lifts while the foot still reads contact,
and at touchdown the soles sink up to 16 mm into MuJoCo's soft contact within 18 ms: trusted as
stationary, those points put their motion on the base's velocity, and the flat-ground rows then
carry it into the height. Measured (seed 1), gate on against off: landing height 0.9 against
3.1 cm, vertical velocity 0.04 against 0.12 m/s, horizontal error added in the landing 0.05
against 0.20 cm. The flight's velocity error (0.031 m/s either way) drifts the horizontal
estimate 1.2 cm before any stance point can correct it (1.78 / 1.92 cm in the landing). Until
the sole contacts' ``solimp`` (``kuavo_description.parameters.FootSpec``) the ungated flight
velocity was 0.097 m/s off (0.034 gated) and the horizontal landing error 3.5 cm (1.1 gated).
"""

import numpy as np
import pinocchio as pin
import pytest

from kuavo_bringup import stand_loop
from kuavo_bringup.jump_loop import JumpScenario, run_jumps
from kuavo_bringup.stand_loop import foot_contacts
from kuavo_sim_bridge.estimator import BaseEstimator, EstimatorConfig

pytestmark = pytest.mark.slow

DT = 0.002
AFTER_TOUCHDOWN = 0.15  # [s] the landing window judged
AFTER_TAKEOFF = 0.01  # [s] the flight window starts this long after takeoff


@pytest.fixture(scope="module")
def recorded():
    """Sensor frames of the library's 0.2 m in-place jump (seed 1) and its takeoff and touchdown."""
    frames = []
    estimate = stand_loop.EstimatedState.update

    def keep(self, frame):
        frames.append(frame)
        return estimate(self, frame)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(stand_loop.EstimatedState, "update", keep)
        trace = run_jumps(
            JumpScenario(jumps=("in_place_0.2",), noise=True, seed=1, ground_truth_state=True, duration=2.0)
        )
    (jump,) = trace.jumps
    assert jump.landed
    return frames, jump.takeoff, jump.touchdown


def replay(frames, config: EstimatorConfig):
    """Times, base position error (n, 3) and base velocity error (n, 3) in the world frame."""
    estimator = BaseEstimator(config)
    estimator.reset(frames[0].joints.position, frames[0].imu.quat_WI_xyzw)
    t, dp, dv = [], [], []
    for f in frames:
        s = estimator.update(
            DT, f.joints.position, f.joints.velocity, f.imu.quat_WI_xyzw, f.imu.gyro_I, f.imu.accel_I, foot_contacts(f)
        )
        truth = f.truth
        x, y, z, w = truth.quat_WB_xyzw
        R_WB = pin.Quaternion(w, x, y, z).toRotationMatrix()
        t.append(f.time)
        dp.append(s.p_W_base - truth.p_W_base)
        dv.append(s.v_W_base - R_WB @ truth.v_B_base)
    return np.array(t), np.abs(dp), np.abs(dv)


def errors(recorded, config):
    frames, takeoff, touchdown = recorded
    t, dp, dv = replay(frames, config)
    landing = (t >= touchdown) & (t < touchdown + AFTER_TOUCHDOWN)
    flight = (t > takeoff + AFTER_TAKEOFF) & (t < touchdown)
    at_touchdown = np.flatnonzero(landing)[0]
    return {
        "landing_height": dp[landing, 2].max(),
        "landing_horizontal": dp[landing, :2].max(),
        # what the landing adds to the horizontal error the flight brought (the stance points'
        # velocities act from the touchdown on; in flight nothing corrects the drift)
        "landing_horizontal_added": dp[landing, :2].max() - dp[at_touchdown, :2].max(),
        "landing_vertical_velocity": dv[landing, 2].max(),
        "flight_velocity": dv[flight].max(),  # what the landing law acts on
    }


GATED = EstimatorConfig(velocity_gate=True)


def test_the_gate_keeps_the_landing_within_a_centimetre(recorded):
    e = errors(recorded, GATED)
    assert e["flight_velocity"] < 0.05, e
    assert e["landing_height"] < 0.015, e
    assert e["landing_horizontal_added"] < 0.01, e
    assert e["landing_vertical_velocity"] < 0.05, e


def test_without_the_gate_the_sinking_soles_lift_the_estimate(recorded):
    """The same frames, gate off: the error the gate removes (so the bounds above can fail)."""
    gated, trusting = errors(recorded, GATED), errors(recorded, EstimatorConfig())
    assert trusting["landing_height"] > 0.025, trusting
    assert trusting["landing_vertical_velocity"] > 0.1, trusting
    for key in ("landing_height", "landing_vertical_velocity", "landing_horizontal_added"):
        assert gated[key] < 0.6 * trusting[key], (key, gated, trusting)
    for key in ("landing_horizontal", "flight_velocity"):  # set before the touchdown: alike
        assert gated[key] <= trusting[key] + 1e-3, (key, gated, trusting)
