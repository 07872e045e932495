"""The jump supervisor: the jump sequence and the phases, switched by measured contact (ROS-free).

Phases: stance → launch → flight → landing → stance. A queued jump becomes current at its
``t_start`` (launch); takeoff and touchdown are *measured* (debounced foot contact), and
the plan's clock is re-aligned to them (``shift``), so an early or late touchdown is a
touchdown. From touchdown on, a foot that has touched the ground stays a stance foot until
the landing ends (``stance_feet``): a foot that bounces off for a few milliseconds after the
impact is held on the ground rather than handed back to the landing law as a swing foot.
The landing ends when the plan's horizon, shifted, is over; then the next queued
jump may start. A *chained* jump (``at_touchdown``, a plan that starts at the touchdown knot
of the jump before it, :attr:`cdm_planner.jumps.JumpSpec.start_from`) starts at that jump's
measured touchdown instead: its launch is the landing, so the robot carries the landing's
speed into the next takeoff rather than stopping in between. The in-process loop and
``supervisor_node`` run this same object, and every consumer (MPC, IK, WBC) acts on its
:class:`PhaseState` of the tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cdm_planner.kinodynamic import Trajectory

PHASES = ("stance", "launch", "flight", "landing")


@dataclass
class JumpRecord:
    """What happened in one jump (times in sim seconds, heights in m).

    The supervisor fills name, jump_id, t_start, takeoff, touchdown and the CoM height before;
    the run's analysis fills the rest from the trace.
    """

    name: str
    t_start: float
    jump_id: int = 0
    takeoff: float | None = None
    touchdown: float | None = None
    com_height_before: float = float("nan")
    com_apex: float = float("nan")
    foot_clearance: float = 0.0
    distance: float = 0.0
    peak_tilt: float = float("nan")  # [deg] torso tilt from takeoff until the next jump starts (or the run ends)
    no_fall: bool = False  # touched down and not fallen before the next jump starts (or the run ends)
    landed: bool = False  # no fall, peak tilt below the landing bound, both feet down at the end


@dataclass(frozen=True)
class PhaseState:
    """The supervisor's decision for one control tick (what /supervisor/phase carries).

    Attributes:
        stamp: the state tick [s].
        phase: one of :data:`PHASES`.
        contact: measured foot contact (left, right).
        jump_id: the current jump's id (0: none current).
        jumps: jumps started so far.
        t_start: the current jump's plan start [s] (nan: none).
        shift: plan time = t − t_start − shift [s].
        active_since: the tick the current jump became current [s] (nan: none).
        touchdown: the measured touchdown of the current jump [s] (nan: none yet).
        stance_feet: the feet (left, right) the controllers treat as stance: both in stance and
            launch, none in flight, in landing each foot that has touched down since the touchdown.
    """

    stamp: float
    phase: str
    contact: np.ndarray
    jump_id: int = 0
    jumps: int = 0
    t_start: float = math.nan
    shift: float = 0.0
    active_since: float = math.nan
    touchdown: float = math.nan
    stance_feet: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.stance_feet is None:
            feet = {"flight": np.zeros(2, bool), "landing": np.asarray(self.contact, bool)}.get(self.phase)
            object.__setattr__(self, "stance_feet", np.ones(2, bool) if feet is None else feet.copy())

    @property
    def active(self) -> bool:
        """A jump is current (launch, flight or landing)."""
        return self.jump_id != 0


@dataclass(frozen=True)
class QueuedJump:
    """A placed plan with its start; ``takeoff`` and ``touchdown`` are the plan's own [s, sim time].

    The plan's ballistic phase starts at its last stance knot (a knot's force acts over the
    interval after it, and the planner keeps the takeoff knot's at zero, ``JumpSpec.pushing``)
    and ends at the first stance knot after the flight.
    """

    name: str
    plan: Trajectory  # placed in the world
    t_start: float
    jump_id: int
    takeoff: float = math.inf
    touchdown: float = math.inf
    at_touchdown: bool = False  # chained: starts at the measured touchdown of the jump before it

    @classmethod
    def of(cls, name: str, plan: Trajectory, t_start: float, jump_id: int, at_touchdown: bool = False) -> QueuedJump:
        flight_knots = np.flatnonzero(~plan.stance)
        if not flight_knots.size:
            return cls(name, plan, t_start, jump_id, at_touchdown=at_touchdown)
        takeoff = t_start + plan.t[flight_knots[0] - 1]
        touchdown = t_start + plan.t[flight_knots[-1] + 1]
        return cls(name, plan, t_start, jump_id, takeoff, touchdown, at_touchdown)


class JumpSupervisor:
    """Jump sequence and phases, switched by measured contact (debounced).

    Takeoff: no foot in contact for ``debounce`` seconds, no earlier than ``early`` before
    the plan's takeoff. Touchdown: a foot in contact for ``debounce`` seconds, no earlier
    than ``min_flight`` after takeoff. MuJoCo's contacts flickered for a tick or two under the
    launch's 2 m g push; without the debounce one flicker ended the push. The phase switches
    when the debounce is over, but the event is dated at its first tick (``JumpRecord``'s
    takeoff and touchdown, the plan's re-timing, a chained jump's start): dated at the
    debounce's end, the plan ran 6 ms late through every flight and landing, and the landing
    law's touchdown leg vector came from a CoM 6 ms further down its fall (1.2 cm at 2 m/s).
    """

    def __init__(
        self,
        jumps: list[tuple[str, Trajectory, float]] = (),
        debounce: float = 0.006,
        early: float = 0.05,
        min_flight: float = 0.1,
    ) -> None:
        self.queue: list[QueuedJump] = []
        self.current: QueuedJump | None = None
        self.phase = "stance"
        self.records: list[JumpRecord] = []
        self.debounce, self.early, self.min_flight = debounce, early, min_flight
        self._since: float | None = None  # when the awaited contact condition started holding
        self.shift = 0.0  # plan time = t − t_start − shift: re-aligned at measured takeoff and touchdown
        self.active_since = math.nan
        self.landed_feet = np.zeros(2, dtype=bool)  # feet down since the touchdown (landing phase)
        self.dropped: list[QueuedJump] = []  # chained jumps whose jump before them had ended
        self._next_id = 1
        for name, plan, t_start in jumps:
            self.add(name, plan, t_start)

    def add(
        self, name: str, plan: Trajectory, t_start: float, jump_id: int | None = None, at_touchdown: bool | None = None
    ) -> QueuedJump:
        """Queue a placed plan to start at ``t_start`` [s] (after the jumps already queued).

        ``at_touchdown``: a chained jump; it starts at the measured touchdown of the jump queued
        (or current) before it, and ``t_start`` is only the planned time of that touchdown
        (None: chained if the plan's spec starts from another jump's touchdown).
        """
        if at_touchdown is None:
            at_touchdown = plan.spec.start_from is not None
        if not math.isfinite(t_start):
            raise ValueError(f"t_start must be finite, got {t_start}")
        jump_id = self._next_id if jump_id is None else int(jump_id)
        if jump_id <= 0:
            raise ValueError(f"jump_id must be positive, got {jump_id}")
        before = self.queue or (self.current is not None and self.phase in ("launch", "flight"))
        if at_touchdown and not before:
            raise ValueError(f"chained jump {name} has no jump before it whose touchdown it could start at")
        self._next_id = max(self._next_id, jump_id) + 1
        queued = QueuedJump.of(name, plan, float(t_start), jump_id, at_touchdown)
        self.queue.append(queued)
        return queued

    def knows(self, jump_id: int) -> bool:
        ids = [j.jump_id for j in self.queue] + [r.jump_id for r in self.records]
        return jump_id in ids

    def _held(self, condition: bool, t: float) -> bool:
        if not condition:
            self._since = None
            return False
        if self._since is None:
            self._since = t
        return t - self._since >= self.debounce - 1e-9

    def _begin(self, jump: QueuedJump, t: float, com_height: float) -> None:
        self.current = jump
        self.records.append(JumpRecord(jump.name, jump.t_start, jump.jump_id, com_height_before=com_height))
        self.phase, self._since, self.shift, self.active_since = "launch", None, 0.0, t

    def update(self, t: float, contact: np.ndarray, com_height: float = math.nan) -> str:
        """Advance the phase at time t with the measured foot contact (left, right)."""
        while self.current is None and self.queue and self.queue[0].at_touchdown:
            # Its jump before it ended without a touchdown to start at (it came after the
            # touchdown): a chained plan cannot start from standing.
            self.dropped.append(self.queue.pop(0))
        if self.current is None and self.queue and t >= self.queue[0].t_start:
            self._begin(self.queue.pop(0), t, com_height)
        if self.current is None:
            return self.phase
        plan, t_start = self.current.plan, self.current.t_start
        record = self.records[-1]
        takeoff_time, touchdown_time = self.current.takeoff, self.current.touchdown
        if self.phase == "launch":
            if self._held(not contact.any(), t) and t >= takeoff_time - self.early:
                onset = self._since
                self.phase, record.takeoff, self._since = "flight", onset, None
                self.shift = onset - takeoff_time
        elif self.phase == "flight":
            if self._held(bool(contact.any()), t) and self._since - record.takeoff >= self.min_flight:
                onset = self._since
                self.phase, record.touchdown, self._since = "landing", onset, None
                self.shift = onset - touchdown_time  # the plan's landing started at the onset
                self.landed_feet = np.zeros(2, dtype=bool)
                if self.queue and self.queue[0].at_touchdown:  # the next jump's launch started then
                    chained = self.queue.pop(0)
                    self._begin(QueuedJump.of(chained.name, chained.plan, onset, chained.jump_id, True), t, com_height)
        elif self.phase == "landing" and t >= t_start + self.shift + plan.t[-1]:
            self.phase, self.current, self.active_since = "stance", None, math.nan
        if self.phase == "landing":
            self.landed_feet |= np.asarray(contact, dtype=bool)
        return self.phase

    def state(self, t: float, contact: np.ndarray) -> PhaseState:
        """The decision of the last :meth:`update` (call it with the same t and contact)."""
        contact = np.asarray(contact, dtype=bool).copy()
        if self.current is None:
            return PhaseState(t, self.phase, contact, jumps=len(self.records))
        record = self.records[-1]
        stance_feet = {"flight": np.zeros(2, bool), "landing": self.landed_feet.copy()}
        stance_feet = stance_feet.get(self.phase, np.ones(2, bool))
        return PhaseState(
            stamp=t,
            phase=self.phase,
            contact=contact,
            jump_id=self.current.jump_id,
            jumps=len(self.records),
            t_start=self.current.t_start,
            shift=self.shift,
            active_since=self.active_since,
            touchdown=math.nan if record.touchdown is None else record.touchdown,
            stance_feet=stance_feet,
        )
