"""Message codec: encodings round-trip, and bad messages are rejected with a reason."""

import numpy as np
import pytest
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from kuavo_description.model import load_kuavo
from kuavo_sim_bridge import codec
from kuavo_sim_bridge.simulation import KuavoSim

NAMES = load_kuavo().joint_names


def command(names=NAMES, effort=None):
    msg = JointState()
    msg.name = list(names)
    msg.effort = list(np.arange(len(names), dtype=float) if effort is None else effort)
    return msg


def test_time_is_exact():
    for t in (0.0, 0.002, 1.234, 1000.0 + 0.002):
        assert codec.to_ns(codec.to_time(t)) == round(t * 1e9)


def test_joint_states_round_trip():
    sim = KuavoSim()
    frame = sim.sense()
    q, qd = codec.joint_positions_velocities(codec.joint_state(frame, NAMES), NAMES)
    np.testing.assert_array_equal(q, frame.joints.position)
    np.testing.assert_array_equal(qd, frame.joints.velocity)


def test_efforts_are_reordered_by_name():
    msg = command(names=list(reversed(NAMES)), effort=list(range(10)))
    np.testing.assert_array_equal(codec.joint_efforts(msg, NAMES), np.arange(10)[::-1])


@pytest.mark.parametrize(
    ("msg", "reason"),
    [
        (command(effort=[np.nan] + [0.0] * 9), "non-finite"),
        (command(effort=[0.0] * 9), "efforts"),
        (command(names=[*NAMES[:9], "l_wing"]), "unknown joint"),
        (command(names=[*NAMES[:9], NAMES[0]]), "duplicate"),
        (command(names=NAMES[:9]), "missing"),
    ],
)
def test_bad_commands(msg, reason):
    with pytest.raises(codec.MessageRejected, match=reason):
        codec.joint_efforts(msg, NAMES)


def test_disturbance_decoding():
    msg = WrenchStamped()
    msg.header.frame_id = "world"
    msg.header.stamp = codec.to_time(1.5)
    msg.wrench.torque.y = 20.0
    d = codec.disturbance(msg, now=0.2, duration=0.1)
    assert (d.start_time, d.duration, d.torque_W) == (1.5, 0.1, (0.0, 20.0, 0.0))
    msg.header.stamp = codec.to_time(0.0)
    assert codec.disturbance(msg, now=0.2, duration=0.1).start_time == 0.2
    msg.header.stamp = codec.to_time(0.1)
    with pytest.raises(codec.MessageRejected, match="past"):
        codec.disturbance(msg, now=0.2, duration=0.1)
    msg.header.frame_id = "base_link"
    with pytest.raises(codec.MessageRejected, match="frame_id"):
        codec.disturbance(msg, now=0.0, duration=0.1)


def test_imu_needs_a_unit_quaternion():
    sim = KuavoSim()
    msg = codec.imu(sim.sense())
    quat, _, _ = codec.imu_arrays(msg)
    assert np.linalg.norm(quat) == pytest.approx(1.0)
    msg.orientation.w = 3.0
    with pytest.raises(codec.MessageRejected, match="unit quaternion"):
        codec.imu_arrays(msg)
