"""The MPC stage of the jumping loop: which reference, which warm start, per MPC tick (ROS-free).

Driven by the supervisor's :class:`~cdm_planner.supervisor.PhaseState`, shared by the
in-process loop and ``mpc_node`` (supervised), so both solve the same problems:

* a jump's first MPC tick solves cold (``cold_iterations``) on its plan
  (:class:`~cdm_mpc.reference.PlanReference`), later ticks one real-time iteration
  (``iterations``) from the previous solution shifted by one knot;
* in launch and flight the window is the plan's at plan time t − shift (the supervisor
  re-aligns it at the measured takeoff), shifted on the ground to where the feet stand at
  the jump's first tick (:func:`anchored`);
* from the measured touchdown on, :class:`~cdm_mpc.reference.LandingReference`: stand up
  where the robot landed, to the plan's final CoM height.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from cdm_mpc.fast_solver import FastMpc
from cdm_mpc.problem import MpcInputError, MpcReference, MpcSolution, MpcState
from cdm_mpc.reference import LandingReference, PlanReference
from cdm_planner.kinodynamic import Trajectory
from cdm_planner.online import place_in_world
from cdm_planner.supervisor import PhaseState


def anchored(plan: Trajectory, rho_W: np.ndarray) -> Trajectory:
    """The plan shifted in x, y so that its first knot's contact points are centred on ``rho_W`` (4, 3).

    A jump queued behind another is placed where that one was planned to end, but the
    robot lands elsewhere: 12 cm short after the first forward jump of Case 2, and the
    second launch, chasing a CoM reference 12 cm ahead of the feet, left the ground with
    0.24 m/s of the planned 1.1 m/s upward.
    """
    offset = np.asarray(rho_W, dtype=float)[:, 0:2].mean(axis=0) - plan.rho[0, :, 0:2].mean(axis=0)
    return place_in_world(plan, offset, 0.0)


def grounded(state: MpcState, contact: np.ndarray) -> MpcState:
    """``state`` with the points in ``contact`` (4,) put on the ground (ρ_z = 0).

    A point in contact may not move in the MPC ((5d)) and pays w_ground ρ_z² at every knot,
    so a measured height would be held over the whole horizon. At a forward_1.0 touchdown
    the toes touched first with the heels 3.4 cm up (foot pitched): that penalty was 23 000
    of the cost's 24 700 (IPOPT and the fast solver agree on the optimum). Grounded, the
    cost is 1 400; the landing still fails there, for another reason (the feet land behind
    the CoM), and the outcomes of Cases 1–3 did not change.
    """
    contact = np.asarray(contact, dtype=bool)
    if not contact.any():
        return state
    rho = np.array(state.rho, dtype=float)
    rho[contact, 2] = 0.0
    return dataclasses.replace(state, rho=rho)


class JumpMpc:
    def __init__(self, mpc: FastMpc, iterations: int = 1, cold_iterations: int = 10, anchor: bool = True) -> None:
        self.mpc, self.config = mpc, mpc.config
        self.iterations, self.cold_iterations, self.anchor = iterations, cold_iterations, anchor
        self.jump_id = 0
        self.reference: PlanReference | None = None
        self.landing: LandingReference | None = None
        self.previous: MpcSolution | None = None

    def window(self, t: float, state, phase: PhaseState, plan: Trajectory) -> MpcReference:
        """The reference window of tick t (switches plan and landing references as the phase says)."""
        if not phase.active:
            raise MpcInputError(f"no jump is current at t={t:.3f} s: the jump MPC has nothing to track")
        if phase.jump_id != self.jump_id or self.reference is None:
            if self.anchor:
                plan = anchored(plan, state.rho)
            self.reference = PlanReference(plan, phase.t_start, self.config, self.mpc.dynamics.inertia)
            self.jump_id, self.previous, self.landing = phase.jump_id, None, None
        if phase.phase == "landing":
            if self.landing is None:
                p_xy_stand = plan.r[-1, 0:2] - plan.rho[-1, :, 0:2].mean(axis=0)  # the plan's standing posture
                self.landing = LandingReference(state, t, float(plan.r[-1, 2]), self.config, p_xy_stand=p_xy_stand)
            return self.landing.window(t)
        self.landing = None
        return self.reference.window(t - phase.shift)

    def solve(self, t: float, state, phase: PhaseState, plan: Trajectory) -> tuple[MpcSolution, MpcReference]:
        """One MPC tick: (solution, the window it tracked). The solution is the next warm start."""
        window = self.window(t, state, phase, plan)
        return self.solve_window(t, state, window), window

    def solve_window(self, t: float, state, window: MpcReference) -> MpcSolution:
        """The solve of :meth:`solve` on a window :meth:`window` returned for this tick."""
        warm = self.previous is not None
        solution = self.mpc.solve(
            grounded(state, window.contact[0]),
            window,
            initial=self.previous.shifted() if warm else None,
            max_iterations=self.iterations if warm else self.cold_iterations,
        )
        if not (np.isfinite(solution.x).all() and np.isfinite(solution.u).all()):
            raise MpcInputError(f"non-finite MPC solution at t={t:.3f} s")
        self.previous = solution
        return solution


def plan_channels(
    mpc: FastMpc,
    solution: MpcSolution,
    contact: np.ndarray,
    t: float,
    quat_WB: np.ndarray | None = None,
    **meta: object,
) -> tuple[dict[str, np.ndarray], dict[str, object]]:
    """The /mpc/plan payload of a solution from the state at t (:mod:`cdm_planner.reference_codec` channels).

    Channels, each (N+1, width) as the codec decodes them: t (from knot 0), stance, r, rd,
    h, L, rho, f (inputs live on intervals: the last force is held for knot N), and where the
    window has one (a plan's, not the landing's) quat_WB, the plan's torso orientation
    (``MpcReference.quat_WB``); metadata kind, state_stamp, t_start and ``meta``.
    """
    n = solution.x.shape[0]
    f = np.einsum("ij,kpj->kpi", mpc.dynamics.edges, solution.beta)
    f = np.vstack([f, f[-1:]])
    channels = {
        "t": np.arange(n) * mpc.config.dt,
        "stance": np.asarray(contact).astype(float),
        "r": solution.r,
        "rd": solution.rd,
        "h": solution.h,
        "L": solution.L,
        "rho": solution.rho.reshape(n, 12),
        "f": f.reshape(n, 12),
    }
    if quat_WB is not None:
        channels["quat_WB"] = quat_WB
    channels = {name: np.asarray(values, dtype=float).reshape(n, -1) for name, values in channels.items()}
    return channels, {"kind": "mpc_plan", "state_stamp": float(t), "t_start": float(t), **meta}
