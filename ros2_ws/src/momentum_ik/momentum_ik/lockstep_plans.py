"""Which MPC plan each control tick uses in lockstep: ``ik_node``'s rule, ROS-free.

The reference of tick t uses the plan the MPC computed from the state of the last MPC tick
at least ``plan_delay`` before t (the plan's ``state_stamp``). Once a plan has come, the tick
waits for exactly that one, so the same seed gives the same trace; if a later plan is already
there (the MPC skipped the wanted one) or the caller has waited long enough (``late``), the
newest plan not after t is used instead. Times are integer nanoseconds, as the messages'
stamps.

Supervised (the jumping graph), the supervisor's phase of the tick decides too: standing, no
plan is awaited; jumping, only plans solved since jumping began count. Jumping begins when a
jump becomes current from standing and lasts through chained jumps, so a chained jump's
first ticks before its first MPC tick keep the plan of the jump it lands from, as the
in-process loop (:func:`kuavo_bringup.jump_loop.run_jumps`) does.
"""

from __future__ import annotations

from momentum_ik.plan_sampling import MpcPlan


class LockstepPlans:
    """The plans received so far (by state stamp) and the selection rule.

    Attributes:
        late: ticks that gave up waiting for their plan and took the newest one.
        jumping_since: supervised: the stamp [ns] the current stretch of jumps began (None:
            standing).
    """

    def __init__(self, mpc_period: float, plan_delay: float, supervised: bool, max_plans: int = 50) -> None:
        if not (mpc_period > 0.0 and plan_delay >= 0.0 and max_plans > 0):
            raise ValueError("mpc_period must be positive, plan_delay non-negative, max_plans positive")
        self.period, self.delay = round(mpc_period * 1e9), round(plan_delay * 1e9)
        self.supervised, self.max_plans = supervised, max_plans
        self.plans: dict[int, MpcPlan] = {}
        self.late = 0
        self.jumping_since: int | None = None

    def add(self, plan: MpcPlan) -> None:
        """Keep ``plan`` under its state stamp (the oldest beyond ``max_plans`` are dropped)."""
        self.plans[round(plan.state_stamp * 1e9)] = plan
        while len(self.plans) > self.max_plans:
            del self.plans[min(self.plans)]

    def wanted(self, stamp: int) -> int:
        """The state stamp [ns] of the plan tick ``stamp`` uses: the last MPC tick ≤ t − plan_delay."""
        return ((stamp - self.delay) // self.period) * self.period

    def select(self, stamp: int, phase=None, late: bool = False) -> tuple[MpcPlan | None, bool]:
        """(plan, ready) for tick ``stamp`` with its supervisor ``phase`` (a
        :class:`cdm_planner.supervisor.PhaseState`; supervised only): ready is False while
        the wanted plan may still come."""
        earliest, wanted = None, self.wanted(stamp)
        if self.supervised:
            if phase is None or not phase.active:
                return None, True  # standing: no plan awaited
            earliest = self.jumping_since if self.jumping_since is not None else round(phase.active_since * 1e9)
            if wanted < earliest:
                return None, True  # jumping began after the last MPC tick: its first plan is still to come
        elif not self.plans:  # unsupervised: wait only once the MPC has published
            return None, True
        if wanted in self.plans:
            return self.plans[wanted], True
        if (self.plans and max(self.plans) > wanted) or late:  # it will not come (the MPC skipped it) or waited enough
            if late:
                self.late += 1
            older = [s for s in self.plans if s <= stamp and (earliest is None or s >= earliest)]
            return (self.plans[max(older)] if older else None), True
        return None, False

    def advance(self, phase) -> None:
        """After a tick is computed, with its supervisor ``phase``: track the stretch of jumps."""
        if not phase.active:
            self.jumping_since = None
        elif self.jumping_since is None:
            self.jumping_since = round(phase.active_since * 1e9)
