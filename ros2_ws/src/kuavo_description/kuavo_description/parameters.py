"""The one parameter source of the KUAVO model (paper Table I plus derived masses).

Everything the URDF and the MJCF contain is computed from :data:`KUAVO` by
:mod:`kuavo_description.model_builder`; nothing is typed twice. Units are SI
(REP 103): metres, kilograms, kg·m², radians, newton-metres. Joint ranges are
kept in degrees here because that is how Table I states them.

Where each number comes from is written next to it and, at length, in the
package README ("Derivation of the model").

Joint sign convention (both legs): positive hip yaw and hip roll turn the leg
*outward*, positive hip pitch is flexion (thigh forward), knee flexion is
negative, positive ankle pitch lifts the toes. With this convention the Table I
ranges read the same for the left and the right leg; the right leg's yaw and
roll axes are mirrored to make it so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

# ---------------------------------------------------------------------------
# Public KUAVO 3 (Leju, kuavo_opensource, models/biped_gen3/urdf/biped_v3.urdf)
# figures used to distribute the mass; Table I gives only the total.
# Link masses [kg] (left leg; the right leg equals it to 1e-4 kg).
# ---------------------------------------------------------------------------
KUAVO3_TOTAL_MASS = 21.6195195 + 2.0 * (0.56064 + 1.4747 + 3.2147 + 2.000618 + 0.042517 + 0.59706)
"""Total mass of the KUAVO 3 URDF [kg]: torso plus two legs (37.40 kg)."""

MASS_SCALE = 34.5 / KUAVO3_TOTAL_MASS
"""Factor that brings the KUAVO 3 masses to Table I's 34.5 kg (0.9224)."""

KUAVO3_THIGH_LENGTH = 0.25  # hip pitch -> knee, |(0.004136, -0.06635, -0.24997)| projected on z
KUAVO3_CALF_LENGTH = 0.346  # knee -> ankle pitch, z offset 0.346


@dataclass(frozen=True)
class InertialSpec:
    """Rigid-body inertia of one link, expressed in the link frame.

    Attributes:
        mass: link mass [kg].
        com: centre of mass in the link frame [m].
        inertia_diag: principal moments about the CoM, axes parallel to the
            link frame [kg·m²].
        source: where the numbers come from (one line, for the README).
    """

    mass: float
    com: tuple[float, float, float]
    inertia_diag: tuple[float, float, float]
    source: str

    def __post_init__(self) -> None:
        ixx, iyy, izz = self.inertia_diag
        if self.mass <= 0.0:
            raise ValueError(f"mass must be positive, got {self.mass}")
        if min(self.inertia_diag) <= 0.0:
            raise ValueError(f"principal inertias must be positive, got {self.inertia_diag}")
        # Triangle inequality of principal moments (physical realisability).
        if ixx + iyy < izz or iyy + izz < ixx or izz + ixx < iyy:
            raise ValueError(f"principal inertias {self.inertia_diag} violate the triangle inequality")


def _scaled(
    mass_kuavo3: float,
    com: tuple[float, float, float],
    inertia_kuavo3: tuple[float, float, float],
    length_ratio: float,
    source: str,
) -> InertialSpec:
    """Scale a KUAVO 3 link to this model.

    Mass scales by :data:`MASS_SCALE`. For a link stretched along z by
    ``length_ratio`` the moments about x and y (which grow with length²) scale by
    ``MASS_SCALE * length_ratio**2`` and the moment about z by ``MASS_SCALE``.
    """
    ixx, iyy, izz = inertia_kuavo3
    s2 = length_ratio**2
    return InertialSpec(
        mass=mass_kuavo3 * MASS_SCALE,
        com=com,
        inertia_diag=(ixx * MASS_SCALE * s2, iyy * MASS_SCALE * s2, izz * MASS_SCALE),
        source=source,
    )


@dataclass(frozen=True)
class JointSpec:
    """One leg joint, as Table I gives it.

    Attributes:
        name: joint name without the side prefix (``hip_yaw``...).
        axis: rotation axis of the left leg's joint in its parent link frame.
        mirror_axis_for_right: flip the axis for the right leg (yaw and roll,
            so that positive still turns the leg outward).
        lower_deg: lower position limit [deg] (Table I).
        upper_deg: upper position limit [deg] (Table I).
        peak_torque: peak joint torque [N·m] (Table I).
        velocity_limit: [rad/s]; not in the paper, taken from the KUAVO 3 URDF.
        origin: position of the joint in the parent link frame for the left leg
            [m]; the right leg mirrors y.
    """

    name: str
    axis: tuple[float, float, float]
    mirror_axis_for_right: bool
    lower_deg: float
    upper_deg: float
    peak_torque: float
    velocity_limit: float
    origin: tuple[float, float, float]

    @property
    def lower(self) -> float:
        """Lower limit [rad]."""
        return math.radians(self.lower_deg)

    @property
    def upper(self) -> float:
        """Upper limit [rad]."""
        return math.radians(self.upper_deg)


@dataclass(frozen=True)
class FootSpec:
    """Foot geometry: two contact points (heel, toe) on the sole, N_c = 2 per foot.

    Attributes:
        sole_depth: ankle pitch axis to sole plane, along −z of the foot [m]
            (KUAVO 3: 0.0465).
        heel_x: heel contact point x in the foot frame [m].
        toe_x: toe contact point x in the foot frame [m]; toe_x − heel_x is
            Table I's foot length 0.15 m.
        contact_radius: radius of the heel/toe collision spheres [m].
        friction: sliding friction coefficient μ used by MuJoCo and the
            friction pyramids.
        contact_solimp: MuJoCo's ``solimp`` (d_min, d_max, width [m]) of the heel/toe spheres:
            the contact's impedance rises from d_min at first touch to d_max at ``width`` of
            penetration, a sole that is soft at touch and firm under load. With MuJoCo's
            default (0.9, 0.95, 0.001) the feet rocked heel-to-toe every 1–3 ms in the last
            25 ms of every launch (two of the four points in contact, the tangential force
            flipping between +130 and −240 N, ±60–100 N·m about the CoM), so the takeoff's
            pitch momentum changed from seed to seed by ±0.2 N·m·s; with 0.5 at first touch the
            four points stay down to the takeoff.
    """

    sole_depth: float = 0.045
    heel_x: float = -0.075
    toe_x: float = 0.075
    contact_radius: float = 0.01
    friction: float = 0.8
    contact_solimp: tuple[float, float, float] = (0.5, 0.95, 0.001)


@dataclass(frozen=True)
class KuavoParameters:
    """Dimensions, joints and inertias of the 5-DoF-per-leg KUAVO control model.

    The arms are lumped into the torso (``base_link``): the control model has
    q ∈ R^16 in the paper's sense (6 floating-base + 10 leg DoF; Pinocchio's
    configuration vector has 17 entries because it stores the base orientation
    as a unit quaternion).
    """

    # Table I, dimension parameters.
    total_mass: float = 34.5  # [kg]
    pelvis_width: float = 0.22  # [m] distance between the two hip yaw axes
    thigh_length: float = 0.23  # [m] hip pitch axis -> knee axis
    calf_length: float = 0.26  # [m] knee axis -> ankle pitch axis
    foot_length: float = 0.15  # [m] heel -> toe contact point
    height: float = 1.2  # [m] standing height (sets only the torso's visual box)

    # Hip housing offsets (not in the paper). KUAVO 3 stacks 0.034 m + 0.09 m;
    # ours is shorter (0.09 m in all) so that the 1.2 m robot reaches the
    # paper's leg-length range ‖ξ‖ ∈ [0.4, 0.6] m within the knee limit.
    hip_yaw_drop: float = 0.04  # [m] base_link origin -> hip yaw joint, along −z
    hip_yaw_to_roll: float = 0.05  # [m] hip yaw -> hip roll/pitch joints, along −z

    foot: FootSpec = field(default_factory=FootSpec)

    # Modelling choices for the simulator (not in the paper; see README).
    joint_damping: float = 0.1  # [N·m·s/rad] viscous friction in every joint
    joint_armature: float = 0.01  # [kg·m²] reflected rotor inertia per joint
    # MuJoCo joint limits are soft; a 4 ms time constant (MuJoCo default 20 ms) keeps a
    # joint within 0.3° of its Table I limit against its full peak torque.
    joint_limit_timeconst: float = 0.004  # [s]

    # Standing "home" posture: knees slightly bent, feet flat
    # (hip pitch + knee + ankle pitch = 0 keeps the sole parallel to the pelvis).
    home_hip_pitch: float = 0.35  # [rad]
    home_knee_pitch: float = -0.70  # [rad]
    home_ankle_pitch: float = 0.35  # [rad]

    @property
    def joints(self) -> tuple[JointSpec, ...]:
        """The five joints of one leg, root to tip (Table I)."""
        return (
            JointSpec(
                "hip_yaw",
                (0.0, 0.0, 1.0),
                True,
                -90.0,
                60.0,
                48.0,
                25.0,
                (0.0, self.pelvis_width / 2.0, -self.hip_yaw_drop),
            ),
            JointSpec("hip_roll", (1.0, 0.0, 0.0), True, -30.0, 75.0, 110.0, 25.0, (0.0, 0.0, -self.hip_yaw_to_roll)),
            JointSpec("hip_pitch", (0.0, -1.0, 0.0), False, -30.0, 120.0, 110.0, 47.0, (0.0, 0.0, 0.0)),
            JointSpec("knee_pitch", (0.0, -1.0, 0.0), False, -120.0, 10.0, 110.0, 47.0, (0.0, 0.0, -self.thigh_length)),
            JointSpec("ankle_pitch", (0.0, -1.0, 0.0), False, -30.0, 80.0, 48.0, 25.0, (0.0, 0.0, -self.calf_length)),
        )

    @property
    def torso_inertial(self) -> InertialSpec:
        """Torso with arms and head lumped in (``base_link``)."""
        return _scaled(
            21.6195195,
            (-0.020863, 0.0, 0.16945),
            (0.07055, 0.059777, 0.063237),
            1.0,
            "KUAVO 3 torso (21.62 kg, CoM, principal moments) x mass scale",
        )

    @property
    def leg_inertials(self) -> tuple[InertialSpec, ...]:
        """Inertias of the five leg links of the left leg, root to tip.

        Link i is the child of joint i. The right leg mirrors y of the CoM.
        """
        thigh_ratio = self.thigh_length / KUAVO3_THIGH_LENGTH
        calf_ratio = self.calf_length / KUAVO3_CALF_LENGTH
        return (
            _scaled(
                0.56064,
                (0.0, 0.0, -0.5 * self.hip_yaw_to_roll),
                (0.00047549, 0.0012622, 0.001544),
                1.0,
                "KUAVO 3 first hip housing (l_leg_roll, 0.56 kg), CoM mid-housing",
            ),
            _scaled(
                1.4747,
                (0.0, 0.0, 0.0),
                (0.0022712, 0.0027283, 0.0018485),
                1.0,
                "KUAVO 3 second hip housing (l_leg_yaw, 1.47 kg), CoM on the hip pitch axis",
            ),
            _scaled(
                3.2147,
                (0.0, 0.0, -0.092731 * thigh_ratio),
                (0.010734, 0.012428, 0.002102),
                thigh_ratio,
                "KUAVO 3 thigh (l_leg_pitch, 3.21 kg), CoM fraction and moments scaled to 0.23 m",
            ),
            _scaled(
                2.000618,
                (0.0, 0.0, -0.14068 * calf_ratio),
                (0.013583, 0.014078, 0.00085269),
                calf_ratio,
                "KUAVO 3 shank (l_knee, 2.00 kg), CoM fraction and moments scaled to 0.26 m",
            ),
            _scaled(
                0.042517 + 0.59706,
                (-0.01048, 0.0, -0.031378),
                (0.00024622, 0.00082217, 0.00099703),
                1.0,
                "KUAVO 3 ankle cross + foot (l_foot_pitch + l_foot_roll, 0.64 kg), roll DoF locked",
            ),
        )

    @property
    def leg_joint_names(self) -> tuple[str, ...]:
        """The ten actuated joints in the model's one order: left leg, then right."""
        return tuple(f"{side}_{j.name}" for side in ("l", "r") for j in self.joints)

    @property
    def home_joint_positions(self) -> dict[str, float]:
        """The ``home`` keyframe's joint angles [rad] by joint name."""
        per_leg = {
            "hip_yaw": 0.0,
            "hip_roll": 0.0,
            "hip_pitch": self.home_hip_pitch,
            "knee_pitch": self.home_knee_pitch,
            "ankle_pitch": self.home_ankle_pitch,
        }
        return {f"{side}_{name}": value for side in ("l", "r") for name, value in per_leg.items()}


KUAVO = KuavoParameters()
"""The KUAVO model every package uses."""

SIDES = ("l", "r")
"""Leg prefixes, REP 120 style (``l_sole``, ``r_sole``)."""

CONTACT_POINTS = ("l_heel", "l_toe", "r_heel", "r_toe")
"""The paper's N_c = 4 contact points, in the order every package uses."""
