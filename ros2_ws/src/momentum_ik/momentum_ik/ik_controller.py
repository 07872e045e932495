"""The IK stage of the control loop: MPC plan (or a standing hold) → landing law → CMIK (ROS-free).

Per control tick, from the measured state (q, v) and the newest MPC plan:

* **plan mode** (a plan no older than ``plan_timeout``): CoM, momentum and the stance
  contact points come from the plan sampled at t (:mod:`momentum_ik.plan_sampling`);
  the contact points of a foot the plan has in the air come from the landing law, Eq. (22)
  (:mod:`momentum_ik.landing`), with the estimate from the measured state;
* **hold mode** (no plan yet, or it went stale): hold the CoM and the feet where the robot
  stood when it entered hold mode, level torso, zero momentum — stance on all points.

Then Eq. (19) (or Eq. (18), ``form="instantaneous"``) gives the whole-body reference (q, q̇).
The nominal torso orientation R* is level with the heading the robot had at start.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kuavo_description.model import KuavoModel
from momentum_ik.cmik import CentroidalTarget, InstantaneousCmik, SimplifiedCmik
from momentum_ik.config import CmikConfig, LandingGains
from momentum_ik.kinematics import FEET, WholeBodyKinematics
from momentum_ik.landing import LandingController
from momentum_ik.plan_sampling import MpcPlan


@dataclass(frozen=True)
class IkStep:
    """One tick's output.

    Attributes:
        q, v: whole-body reference (Pinocchio order).
        stance: heel/toe points in stance (4,) bool.
        mode: "plan" or "hold".
    """

    q: np.ndarray
    v: np.ndarray
    stance: np.ndarray
    mode: str


def level_rotation(R_WB: np.ndarray) -> np.ndarray:
    """The yaw-only rotation with the heading of R_WB."""
    yaw = np.arctan2(R_WB[1, 0], R_WB[0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class CentroidalIkController:
    """Holds the CMIK (its own configuration), the landing law and the hold target."""

    def __init__(
        self,
        kuavo: KuavoModel,
        cmik: CmikConfig | None = None,
        landing: LandingGains | None = None,
        form: str = "simplified",
        plan_timeout: float = 0.05,
    ) -> None:
        if form not in ("simplified", "instantaneous"):
            raise ValueError(f"form must be 'simplified' (Eq. 19) or 'instantaneous' (Eq. 18), got {form!r}")
        self.kuavo = kuavo
        self.form = form
        self.ik = (SimplifiedCmik if form == "simplified" else InstantaneousCmik)(kuavo, cmik)
        self.landing = LandingController(landing)
        self.measured = WholeBodyKinematics(kuavo)
        self.plan_timeout = plan_timeout
        self.hold: CentroidalTarget | None = None
        self.R_star: np.ndarray | None = None
        self.mode = "hold"

    @property
    def initialised(self) -> bool:
        return self.ik.q is not None

    def reset(self, q: np.ndarray) -> None:
        """Start from the measured configuration; hold it until a plan arrives."""
        self.ik.reset(q)
        self.measured.update(q)
        self.R_star = level_rotation(self.measured.R_WB)
        self.hold = self._hold_target()
        self.mode = "hold"

    def _hold_target(self) -> CentroidalTarget:
        m = self.measured
        return CentroidalTarget(
            p_W_com=m.p_W_com.copy(),
            v_W_com=np.zeros(3),
            h=np.zeros(3),
            p_W_contacts=m.p_W_contacts.copy(),
            v_W_contacts=np.zeros((4, 3)),
            R_W_torso_nominal=self.R_star,
        )

    def step(self, t: float, q: np.ndarray, v: np.ndarray, plan: MpcPlan | None, dt: float) -> IkStep:
        """One tick at time t [s] with measured (q, v); raises the CMIK's errors (nothing changes then)."""
        if not self.initialised:
            self.reset(q)
        self.measured.update(q)
        usable = plan is not None and 0.0 <= t - plan.state_stamp <= self.plan_timeout
        if usable:
            target, stance = self._plan_target(plan, t, v)
            mode = "plan"
        else:
            if self.mode != "hold":  # entering hold: stand where the robot is now
                self.hold = self._hold_target()
            target, stance, mode = self.hold, np.ones(4, dtype=bool), "hold"
        ref = self.ik.step(target, dt)
        self.mode = mode
        return IkStep(q=ref.q, v=ref.v, stance=stance, mode=mode)

    def _plan_target(self, plan: MpcPlan, t: float, v: np.ndarray) -> tuple[CentroidalTarget, np.ndarray]:
        s = plan.sample(t)
        contacts, contact_rates = s.p_W_contacts.copy(), s.v_W_contacts.copy()
        stance = s.stance.copy()
        for h, toe in FEET:  # a foot is in stance if either of its points is
            stance[[h, toe]] = bool(stance[h] or stance[toe])
        if not np.all(stance):
            m = self.measured
            H = m.A_G @ v
            landing = self.landing.targets(
                p_W_com_est=m.p_W_com,
                v_W_com_est=H[:3] / m.mass,
                p_W_contacts_est=m.p_W_contacts,
                v_W_contacts_est=(m.J_W_contacts @ v).reshape(4, 3),
                p_W_com_mpc=s.p_W_com,
                v_W_com_mpc=s.v_W_com,
                p_W_contacts_mpc=s.p_W_contacts,
                v_W_contacts_mpc=s.v_W_contacts,
            )
            swing = ~stance
            contacts[swing] = landing.p_W_contacts[swing]
            contact_rates[swing] = landing.v_W_contacts[swing]
        target = CentroidalTarget(
            p_W_com=s.p_W_com,
            v_W_com=s.v_W_com,
            h=s.h,
            p_W_contacts=contacts,
            v_W_contacts=contact_rates,
            R_W_torso_nominal=self.R_star,
        )
        return target, stance
