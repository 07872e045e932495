"""Table I of the paper is what the parameter source holds."""

import math

import pytest

from kuavo_description.parameters import KUAVO, MASS_SCALE, InertialSpec


def test_table_i_dimensions():
    assert KUAVO.total_mass == 34.5
    assert KUAVO.pelvis_width == 0.22
    assert KUAVO.thigh_length == 0.23
    assert KUAVO.calf_length == 0.26
    assert KUAVO.foot.toe_x - KUAVO.foot.heel_x == pytest.approx(0.15, abs=1e-15)
    assert KUAVO.foot_length == 0.15


@pytest.mark.parametrize(
    ("joint", "lower", "upper", "torque"),
    [
        ("hip_yaw", -90, 60, 48),
        ("hip_roll", -30, 75, 110),
        ("hip_pitch", -30, 120, 110),
        ("knee_pitch", -120, 10, 110),
        ("ankle_pitch", -30, 80, 48),
    ],
)
def test_table_i_joints(joint, lower, upper, torque):
    spec = {j.name: j for j in KUAVO.joints}[joint]
    assert (spec.lower_deg, spec.upper_deg, spec.peak_torque) == (lower, upper, torque)
    assert spec.lower == pytest.approx(math.radians(lower))


def test_masses_add_up_to_table_i():
    links = [KUAVO.torso_inertial, *KUAVO.leg_inertials, *KUAVO.leg_inertials]
    assert sum(link.mass for link in links) == pytest.approx(34.5, abs=1e-12)
    # KUAVO 3 distribution kept: torso ~58 %, thigh ~3 kg, shank ~1.8 kg after scaling.
    assert KUAVO.torso_inertial.mass / 34.5 == pytest.approx(0.578, abs=0.002)
    assert MASS_SCALE == pytest.approx(0.9224, abs=1e-4)
    assert KUAVO.leg_inertials[2].mass == pytest.approx(3.2147 * MASS_SCALE)


def test_home_posture_keeps_feet_flat_and_is_in_limits():
    home = KUAVO.home_joint_positions
    limits = {f"{s}_{j.name}": (j.lower, j.upper) for s in "lr" for j in KUAVO.joints}
    for name, value in home.items():
        lo, hi = limits[name]
        assert lo < value < hi, name
    assert home["l_hip_pitch"] + home["l_knee_pitch"] + home["l_ankle_pitch"] == pytest.approx(0.0)
    assert home["l_knee_pitch"] < 0.0  # knees slightly bent


def test_unphysical_inertia_is_rejected():
    with pytest.raises(ValueError, match="triangle"):
        InertialSpec(1.0, (0, 0, 0), (1.0, 1.0, 3.0), "test")
    with pytest.raises(ValueError, match="mass"):
        InertialSpec(0.0, (0, 0, 0), (1.0, 1.0, 1.0), "test")
