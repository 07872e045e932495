"""The MPC's plan as the IK reads it: channels by name, sampled at control ticks (ROS-free).

/mpc/plan (:mod:`cdm_planner.reference_codec`, ``kind=mpc_plan``) carries knots 10 ms apart
with channels ``t, stance, r, rd, h, L, rho, f`` and, in a jump's launch and flight, the
plan's torso orientation ``quat_WB``; the control loop runs faster (2 ms), so the IK
interpolates linearly between knots (the orientation by slerp) and takes ρ̇ from the
bracketing knots.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kuavo_description.model import interpolate_quaternions

REQUIRED = {"t": 1, "stance": 4, "r": 3, "rd": 3, "h": 3, "rho": 12}
OPTIONAL = {"f": 12, "quat_WB": 4}


class PlanRejected(ValueError):
    """A plan lacks channels, has the wrong widths, non-finite values or unordered knots."""


@dataclass(frozen=True)
class PlanSample:
    """The plan at one instant, world frame.

    Attributes:
        p_W_com, v_W_com, h: r, ṙ, h (3,) each.
        p_W_contacts, v_W_contacts: ρ, ρ̇ (4, 3).
        stance: contact schedule of the interval holding the instant (4,) bool.
        f_W_contacts: the planned contact forces of that interval (4, 3) [N], or None if the
            plan has no ``f`` channel.
    """

    p_W_com: np.ndarray
    v_W_com: np.ndarray
    h: np.ndarray
    p_W_contacts: np.ndarray
    v_W_contacts: np.ndarray
    stance: np.ndarray
    f_W_contacts: np.ndarray | None = None


@dataclass(frozen=True)
class MpcPlan:
    """One /mpc/plan: knot times are absolute (``t_start`` + the ``t`` channel) [s]."""

    t: np.ndarray  # (K,)
    stance: np.ndarray  # (K, 4) bool
    r: np.ndarray  # (K, 3)
    rd: np.ndarray  # (K, 3)
    h: np.ndarray  # (K, 3)
    rho: np.ndarray  # (K, 4, 3)
    state_stamp: float  # time of the state the MPC solved from [s]
    f: np.ndarray | None = None  # (K, 4, 3) contact forces, piecewise constant over the knot intervals
    quat_WB: np.ndarray | None = None  # (K, 4) the planner's torso orientation (x, y, z, w), unit

    @classmethod
    def from_channels(cls, channels: dict[str, np.ndarray], meta: dict[str, str]) -> MpcPlan:
        missing = [n for n in REQUIRED if n not in channels]
        if missing:
            raise PlanRejected(f"plan lacks channels {missing}")
        wrong = [f"{n}[{channels[n].shape[1]}≠{w}]" for n, w in REQUIRED.items() if channels[n].shape[1] != w]
        if wrong:
            raise PlanRejected(f"plan channels have the wrong widths: {wrong}")
        if meta.get("kind") != "mpc_plan":
            raise PlanRejected(f"expected kind=mpc_plan, got {meta.get('kind')!r}")
        try:
            t_start = float(meta["t_start"])
            state_stamp = float(meta.get("state_stamp", t_start))
        except (KeyError, ValueError) as exc:
            raise PlanRejected(f"plan metadata lacks a numeric t_start/state_stamp: {exc}") from exc
        optional = [n for n in OPTIONAL if n in channels]
        wrong = [f"{n}[{channels[n].shape[1]}≠{OPTIONAL[n]}]" for n in optional if channels[n].shape[1] != OPTIONAL[n]]
        if wrong:
            raise PlanRejected(f"plan channels have the wrong widths: {wrong}")
        values = np.concatenate([channels[n].ravel() for n in [*REQUIRED, *optional]] + [[t_start, state_stamp]])
        if not np.isfinite(values).all():
            raise PlanRejected("plan has non-finite values")
        if "quat_WB" in optional and np.abs(np.linalg.norm(channels["quat_WB"], axis=1) - 1.0).max() > 1e-6:
            raise PlanRejected("plan channel quat_WB has quaternions that are not unit")
        t = t_start + channels["t"][:, 0]
        if t.size < 2 or np.any(np.diff(t) <= 0.0):
            raise PlanRejected("plan needs at least 2 knots with increasing times")
        return cls(
            t=t,
            stance=channels["stance"] > 0.5,
            r=channels["r"],
            rd=channels["rd"],
            h=channels["h"],
            rho=channels["rho"].reshape(-1, 4, 3),
            state_stamp=state_stamp,
            f=channels["f"].reshape(-1, 4, 3) if "f" in optional else None,
            quat_WB=channels["quat_WB"].copy() if "quat_WB" in optional else None,
        )

    def sample(self, t: float, rate_span: int = 1, hold_stance: bool = False) -> PlanSample:
        """Linear interpolation at t (held at the ends).

        ρ̇ is the mean over ``rate_span`` knots from the interval holding t: the MPC's first
        Δρ moves a foot from where it was measured toward its reference at up to the step
        bound (3 m/s), and the landing law's derivative terms amplified that one-knot rate
        into a 1 rad swing of the landing direction.

        ``hold_stance``: the points in stance over the interval stay at its first knot, rate 0.
        The interval's force acts there, but the MPC's Δρ of a foot that lifts at the next knot
        is free, so interpolated they would rise before the interval ends
        (:attr:`~momentum_ik.config.CmikConfig.stance_feet`).
        """
        t = min(max(float(t), float(self.t[0])), float(self.t[-1]))  # scalar min/max: np.clip costs ~10 µs
        i = min(max(int(np.searchsorted(self.t, t, side="right")) - 1, 0), self.t.size - 2)
        span = self.t[i + 1] - self.t[i]
        a = (t - self.t[i]) / span
        j = min(i + max(1, rate_span), self.t.size - 1)

        def lerp(x: np.ndarray) -> np.ndarray:
            return (1.0 - a) * x[i] + a * x[i + 1]

        stance = self.stance[i].copy()
        p_W_contacts = lerp(self.rho)
        v_W_contacts = (self.rho[j] - self.rho[i]) / (self.t[j] - self.t[i])
        if hold_stance:
            p_W_contacts[stance], v_W_contacts[stance] = self.rho[i][stance], 0.0
        return PlanSample(
            p_W_com=lerp(self.r),
            v_W_com=lerp(self.rd),
            h=lerp(self.h),
            p_W_contacts=p_W_contacts,
            v_W_contacts=v_W_contacts,
            stance=stance,
            f_W_contacts=None if self.f is None else self.f[i].copy(),
        )

    def torso_orientation(self, t: float) -> np.ndarray | None:
        """The planner's torso orientation (x, y, z, w) at t, slerped between the knots (held
        at the ends); None if the plan has no ``quat_WB`` channel. Apart from :meth:`sample`,
        which runs every tick: the slerp costs ≈ 80 µs, and only ``torso_nominal`` "planned"
        needs it."""
        if self.quat_WB is None:
            return None
        t = min(max(float(t), float(self.t[0])), float(self.t[-1]))
        i = min(max(int(np.searchsorted(self.t, t, side="right")) - 1, 0), self.t.size - 2)
        return interpolate_quaternions([t], self.t[i : i + 2], self.quat_WB[i : i + 2])[0]

    def _next_stance_knots(self, t: float) -> list[int | None]:
        """Per contact point, the index of its next stance knot from the interval holding t (None if none)."""
        i = min(max(int(np.searchsorted(self.t, float(t), side="right")) - 1, 0), self.t.size - 1)
        knots: list[int | None] = []
        for point in range(4):
            ahead = np.flatnonzero(self.stance[i:, point])
            knots.append(i + int(ahead[0]) if ahead.size else None)
        return knots

    def touchdown_legs(self, t: float) -> np.ndarray:
        """ξ = r − ρ (4, 3) of each contact point at its next stance knot after t (the last knot if none).

        The MPC plans the swing feet from where they were measured toward its landing; its
        leg vector at touchdown is the landing posture Eq. (22) steers the feet to.
        """
        xi = np.empty((4, 3))
        for point, k in enumerate(self._next_stance_knots(t)):
            k = self.t.size - 1 if k is None else k
            xi[point] = self.r[k] - self.rho[k, point]
        return xi

    def touchdown_times(self, t: float) -> np.ndarray:
        """Time [s] (4,) of each contact point's next stance knot after t; NaN if none."""
        return np.array([np.nan if k is None else self.t[k] for k in self._next_stance_knots(t)])
