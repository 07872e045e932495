"""What a landing must achieve, shared by ``./kuavo review``, the tests and the Case 1 sweep (ROS-free).

The issue's definition: no fall, the torso tilt below a stated bound, the feet back in
contact, standing still afterwards. The fall itself is the simulator's detection (torso
tilt over 60°, base below its height bound); these are the other bounds.
"""

from __future__ import annotations

import numpy as np

LANDED_TILT = 30.0  # [deg] peak torso tilt from takeoff to the next jump (or the end)
STILL_SPEED = 0.05  # [m/s] CoM speed
STILL_WINDOW = 0.3  # [s] at the end of the run


def end_state(t: np.ndarray, speed: np.ndarray, contact: np.ndarray) -> tuple[float, np.ndarray]:
    """Over the last ``STILL_WINDOW`` of the samples at times ``t`` (n,): the largest CoM speed
    (n,) and, per foot of ``contact`` (n, feet), whether it stayed down."""
    last = np.asarray(t) >= t[-1] - STILL_WINDOW
    return float(np.asarray(speed)[last].max()), np.asarray(contact)[last].all(axis=0)


def standing_still(t: np.ndarray, speed: np.ndarray, contact: np.ndarray) -> bool:
    """Over the last ``STILL_WINDOW`` (:func:`end_state`): the CoM speed stays below
    ``STILL_SPEED`` and every foot is down."""
    max_speed, feet_down = end_state(t, speed, contact)
    return bool(max_speed < STILL_SPEED and feet_down.all())


def landed(no_fall: bool, peak_tilt: float, feet_down: bool) -> bool:
    """The issue's landing: no fall, the peak torso tilt [deg] below ``LANDED_TILT`` (NaN:
    never measured, not landed), and both feet down."""
    return bool(no_fall and peak_tilt < LANDED_TILT and feet_down)
