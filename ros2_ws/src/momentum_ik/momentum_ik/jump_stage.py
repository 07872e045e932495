"""The IK stage of the jumping loop: the supervisor's phase → CMIK step → WBC reference (ROS-free).

Shared by the in-process loop and ``ik_node`` (supervised), so both send the WBC the same
reference:

* at the switch to flight and to landing (or, chained, to the next launch) the IK is put back on the measured state
  (:meth:`~momentum_ik.ik_controller.CentroidalIkController.resync`);
* measured contact decides the stance from takeoff on: no point in flight, in landing the
  feet the supervisor has seen down since the touchdown (an early or late touchdown is a
  touchdown; a bounce after it is not a new flight); in launch and stance the plan's
  schedule;
* in landing, Eq. (21)'s orientation gain is ``k_R_landing`` (the IK does not pull a torso
  that landed tilted level faster than the MPC's momentum plan turns it);
* in the phases named in ``follow_measured`` (default: landing) the IK's configuration relaxes
  toward the measured one each tick
  (:meth:`~momentum_ik.ik_controller.CentroidalIkController.follow`);
* the WBC tracks the MPC's contact forces and the plan's angular momentum only in the
  phases named in ``force_feedforward`` and ``momentum_task``; the reference says when it is
  the landing's (the WBC's torso task then weighs ``w_torso_landing``).
"""

from __future__ import annotations

import numpy as np

from momentum_ik.ik_controller import CentroidalIkController, IkStep
from momentum_ik.plan_sampling import MpcPlan
from momentum_ik.wbc import WbcReference

FEEDFORWARD_PHASES = ("launch", "landing")
FOLLOW_PHASES = ("landing",)


def stance_override(phase: str, stance_feet: np.ndarray) -> np.ndarray | None:
    """Heel/toe stance flags from the supervisor's stance feet (left, right) after takeoff; None before."""
    if phase == "flight":
        return np.zeros(4, dtype=bool)
    if phase == "landing":
        return np.repeat(np.asarray(stance_feet, dtype=bool), 2)
    return None


class JumpIk:
    def __init__(
        self,
        controller: CentroidalIkController,
        force_feedforward: tuple[str, ...] = FEEDFORWARD_PHASES,
        momentum_task: tuple[str, ...] = FEEDFORWARD_PHASES,
        follow_measured: tuple[str, ...] = FOLLOW_PHASES,
    ) -> None:
        self.controller = controller
        self.force_feedforward, self.momentum_task = tuple(force_feedforward), tuple(momentum_task)
        self.follow_measured = tuple(follow_measured)
        self.phase = "stance"

    def step(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        plan: MpcPlan | None,
        dt: float,
        phase: str,
        stance_feet: np.ndarray,
    ) -> tuple[IkStep, WbcReference]:
        """One control tick in the supervisor's ``phase`` with its ``stance_feet`` (left, right);
        raises the CMIK's errors (the phase is taken over either way)."""
        if phase != self.phase and (phase in ("flight", "landing") or self.phase == "flight"):
            self.controller.resync(q, v)  # at every switch of contact (a chained jump: flight → launch)
        elif phase == self.phase and phase in self.follow_measured:
            self.controller.follow(q, dt)
        self.phase = phase
        override = stance_override(phase, stance_feet)
        step = self.controller.step(t, q, v, plan, dt, stance_override=override, landing=phase == "landing")
        stance = step.stance.copy() if override is None else override
        reference = WbcReference(
            step.q,
            step.v,
            step.a,
            stance,
            step.f_W if phase in self.force_feedforward else None,
            step.h if phase in self.momentum_task else None,
            landing=phase == "landing",
        )
        return step, reference
