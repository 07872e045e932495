"""Typed configuration of the simulation bridge, loaded from YAML; unknown keys are errors.

ROS-free. One frozen dataclass per component (STYLE.md 4), loaded with
:func:`kuavo_description.typed_config.from_dict`. The node YAML files in
``config/`` hold the same fields under ``ros__parameters``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from kuavo_description.typed_config import ConfigError


@dataclass(frozen=True)
class NoiseConfig:
    """Measurement noise, zero-mean Gaussian, standard deviations (paper Sec. IV: "measurement noise").

    Attributes:
        enabled: add noise at all.
        joint_position: encoder position noise [rad].
        joint_velocity: encoder velocity noise [rad/s].
        imu_orientation: orientation noise, per axis of a small rotation [rad].
        gyro: angular-rate noise [rad/s].
        accelerometer: specific-force noise [m/s²].
    """

    enabled: bool = True
    joint_position: float = 2e-4
    joint_velocity: float = 0.02
    imu_orientation: float = 0.002
    gyro: float = 0.005
    accelerometer: float = 0.05


@dataclass(frozen=True)
class SimConfig:
    """MuJoCo simulation of KUAVO.

    Attributes:
        physics_rate_hz: physics steps per second (1000 or 2000) [Hz].
        control_rate_hz: sensor/command rate; must divide physics_rate_hz [Hz].
        seed: seed of the measurement noise.
        noise: measurement noise model.
        fallback: torque law when no command arrives in time: "damping" or "zero".
        fallback_damping: joint damping gain of the fallback [N·m·s/rad].
        fall_tilt_deg: torso tilt from vertical that counts as a fall [deg].
        fall_base_height: base height below which the robot has fallen [m].
        max_disturbance_force: larger disturbance forces are rejected [N].
        max_disturbance_torque: larger disturbance torques are rejected [N·m].
        max_disturbance_duration: longer disturbances are rejected [s].
        contact_force_threshold: normal force above which a foot counts as in contact [N].
        forward_before_sensing: run ``mj_forward`` after each control tick's last physics step,
            so that the IMU, the foot wrenches and the ground truth's CoM and base rotation
            describe the state the encoders read. Off, they are what ``mj_step`` leaves: the
            state one physics step (1 ms at 1 kHz) before the encoders', MuJoCo's post-step
            values. The physics is the same either way. Off, the stale gyro put the estimated
            pitch momentum 0.4–1.2 N·m·s off the truth in the last 16 ms of a launch, and the
            closed loop had been tuned on that error (docs/closed_loop.md); on by default since
            the launch tracks the planned momentum (``WbcConfig.w_angular_momentum``).
        sole_contact_timeconst: time constant of the heel and toe spheres' contact with the
            ground, MuJoCo's ``solref`` (its damping ratio stays 1): how soft the ground under the
            soles is [s]. The default is MuJoCo's 0.02 s, on which the controllers were tuned:
            the soles sink up to 16 mm at a touchdown. 0.005 s is a firmer floor (docs/closed_loop.md
            measures the jumps on both). At least two physics steps (MuJoCo's stability bound).
        sole_friction_timeconst: time constant of the same contacts' friction, their pair's
            ``solreffriction`` [s]; 0, the default, is ``sole_contact_timeconst`` (as MuJoCo's
            own contacts have it). MuJoCo's friction rows hold the contact point's acceleration
            without its velocity-product term J̇q̇ at −b·v, b = 2 / (d_max · timeconst), so a
            sole creeps at about J̇q̇ / b while its joints move fast: 0.08–0.20 m/s in a 0.2 m
            launch at 0.02 s (the default floor, which the loop is tuned on), 0.01–0.03 m/s at
            0.002 s, where Case 3 lands straighter but the continuous Case 2 does not
            (docs/closed_loop.md). Else at least two physics steps.
    """

    physics_rate_hz: float = 1000.0
    control_rate_hz: float = 500.0
    seed: int = 0
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    fallback: str = "damping"
    fallback_damping: float = 5.0
    fall_tilt_deg: float = 60.0
    fall_base_height: float = 0.3
    max_disturbance_force: float = 500.0
    max_disturbance_torque: float = 200.0
    max_disturbance_duration: float = 2.0
    contact_force_threshold: float = 20.0
    forward_before_sensing: bool = True
    sole_contact_timeconst: float = 0.02
    sole_friction_timeconst: float = 0.0

    def __post_init__(self) -> None:
        if self.physics_rate_hz not in (1000.0, 2000.0):
            raise ConfigError(f"physics_rate_hz must be 1000 or 2000, got {self.physics_rate_hz}")
        ratio = self.physics_rate_hz / self.control_rate_hz
        if self.control_rate_hz <= 0 or abs(ratio - round(ratio)) > 1e-9:
            raise ConfigError(
                f"control_rate_hz ({self.control_rate_hz}) must divide physics_rate_hz ({self.physics_rate_hz})"
            )
        for name in ("sole_contact_timeconst", "sole_friction_timeconst"):
            value = getattr(self, name)
            if name == "sole_friction_timeconst" and value == 0.0:
                continue  # the normal contact's
            if not math.isfinite(value) or value < 2.0 / self.physics_rate_hz:
                raise ConfigError(
                    f"{name} must be at least two physics steps ({2.0 / self.physics_rate_hz} s), got {value}"
                )
        if self.fallback not in ("damping", "zero"):
            raise ConfigError(f"fallback must be 'damping' or 'zero', got {self.fallback!r}")

    @property
    def sole_friction_solref_timeconst(self) -> float:
        """The soles' friction time constant in use [s] (``sole_friction_timeconst`` or, at 0, the normal one)."""
        return self.sole_friction_timeconst or self.sole_contact_timeconst

    @property
    def steps_per_control(self) -> int:
        return round(self.physics_rate_hz / self.control_rate_hz)
