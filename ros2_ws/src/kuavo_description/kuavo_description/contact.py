"""The foot-contact rule every consumer shares (no rclpy, no message types).

A foot is in contact when the normal force its sole sensor measures (the z component of
the contact force in the sole frame, what /foot_contact carries) exceeds a threshold. The
simulation's own flag, the estimator and the jump supervisor all use this one rule, so the
in-process loop and the node graph decide contact identically.
"""

from __future__ import annotations

import numpy as np

CONTACT_FORCE_THRESHOLD = 20.0  # [N] default normal force for "in contact"


def sole_in_contact(force_S: np.ndarray, threshold: float = CONTACT_FORCE_THRESHOLD) -> bool:
    """True when the sole-frame normal force ``force_S[2]`` [N] exceeds ``threshold`` [N]."""
    return bool(force_S[2] > threshold)
