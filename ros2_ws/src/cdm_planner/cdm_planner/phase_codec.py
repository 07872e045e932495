"""/supervisor/phase: the supervisor's :class:`~cdm_planner.supervisor.PhaseState` per control tick.

The one encoding, in the container of :mod:`cdm_planner.reference_codec`
(std_msgs/Float64MultiArray, self-describing, versioned): one knot with the channels
``contact[2]`` (measured contact, left and right: 1/0) and ``stance_feet[2]`` (the feet the
controllers treat as stance), and the metadata

``kind=supervisor_phase;stamp_ns=…;phase=…;jump_id=…;jumps=…;t_start=…;shift=…;active_since=…;touchdown=…``

``stamp_ns`` is the state tick it answers in integer nanoseconds (the lockstep key);
times are in seconds of sim time, ``nan`` where there is none (no current jump, no
touchdown yet). Imports message packages only (no rclpy).
"""

from __future__ import annotations

import math

import numpy as np
from std_msgs.msg import Float64MultiArray

from cdm_planner.reference_codec import ReferenceRejected, decode_channels, encode_channels
from cdm_planner.supervisor import PHASES, PhaseState

KIND = "supervisor_phase"
_TIMES = ("t_start", "shift", "active_since", "touchdown")


def phase_to_msg(state: PhaseState) -> Float64MultiArray:
    meta: dict[str, object] = {
        "kind": KIND,
        "stamp_ns": round(state.stamp * 1e9),
        "phase": state.phase,
        "jump_id": int(state.jump_id),
        "jumps": int(state.jumps),
    }
    meta.update({key: float(getattr(state, key)) for key in _TIMES})
    channels = {
        "contact": np.asarray(state.contact, dtype=float).reshape(1, 2),
        "stance_feet": np.asarray(state.stance_feet, dtype=float).reshape(1, 2),
    }
    return encode_channels(channels, meta)


def msg_to_phase(msg: Float64MultiArray) -> tuple[int, PhaseState]:
    """(stamp [ns], state); raises :class:`ReferenceRejected` with the reason."""
    channels, meta = decode_channels(msg)
    if meta.get("kind") != KIND:
        raise ReferenceRejected(f"kind must be {KIND!r}, got {meta.get('kind')!r}")
    if meta.get("phase") not in PHASES:
        raise ReferenceRejected(f"phase {meta.get('phase')!r} is not one of {PHASES}")
    contact, stance_feet = channels.get("contact"), channels.get("stance_feet")
    if contact is None or stance_feet is None or contact.shape != (1, 2) or stance_feet.shape != (1, 2):
        raise ReferenceRejected("the phase message needs contact[2] and stance_feet[2] channels with one knot")
    try:
        stamp = int(meta["stamp_ns"])
        times = {key: float(meta[key]) for key in _TIMES}
        jump_id, jumps = int(meta["jump_id"]), int(meta["jumps"])
    except (KeyError, ValueError) as exc:
        raise ReferenceRejected(f"bad or missing metadata: {exc}") from exc
    if math.isnan(times["shift"]) or jump_id < 0 or jumps < 0:
        raise ReferenceRejected("shift must be a number and the jump counters non-negative")
    state = PhaseState(
        stamp=stamp / 1e9,  # as kuavo_description.state_codec.seconds
        phase=meta["phase"],
        contact=contact[0] > 0.5,
        stance_feet=stance_feet[0] > 0.5,
        jump_id=jump_id,
        jumps=jumps,
        **times,
    )
    return stamp, state
