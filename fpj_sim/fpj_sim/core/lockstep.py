"""Machine side of the lock-step protocol (docs/design.md, "Time and lock-step").

The machine moves past sim time ``t`` only when, for every named participant, the last ack
has ``next_step > t`` and every command counted in that ack has arrived (the highest
``sequence`` seen from that source is at least the ack's ``commands_sent``). Times are
compared in integer nanoseconds, as on the wire.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from fpj_sim.errors import LockstepError


def to_ns(time_s: float) -> int:
    """Sim time in integer nanoseconds (rounded, like ``builtin_interfaces/Time``)."""
    return round(time_s * 1e9)


@dataclass
class _ParticipantState:
    next_step_ns: int | None = None
    commands_acked: int = 0
    commands_received: int = 0


class LockstepGate:
    """Decides whether the machine may integrate past a sim time."""

    def __init__(self, participants: Sequence[str]) -> None:
        """Gate on ``participants`` (node names; an empty list never waits).

        Raises:
            LockstepError: a name is empty or repeated.
        """
        names = list(participants)
        if any(not name for name in names) or len(set(names)) != len(names):
            msg = f"lock-step participants must be distinct non-empty names: {names}"
            raise LockstepError(msg)
        self.participants = tuple(names)
        self._state = {name: _ParticipantState() for name in names}
        self.timeouts = 0

    def on_ack(self, participant: str, next_step_s: float, commands_sent: int) -> None:
        """Record a ``LockstepAck``; acks of other nodes are ignored."""
        state = self._state.get(participant)
        if state is None:
            return
        state.next_step_ns = to_ns(next_step_s)
        state.commands_acked = max(state.commands_acked, commands_sent)

    def on_command(self, source: str, sequence: int) -> None:
        """Record a command numbered ``sequence`` by ``source`` (other sources are ignored)."""
        state = self._state.get(source)
        if state is not None:
            state.commands_received = max(state.commands_received, sequence)

    def waiting_for(self, time_s: float) -> list[str]:
        """Participants that keep the machine at ``time_s``, with what is missing."""
        t_ns = to_ns(time_s)
        waiting = []
        for name, state in self._state.items():
            acked = state.next_step_ns is not None and state.next_step_ns > t_ns
            if not acked or state.commands_received < state.commands_acked:
                waiting.append(name)
        return waiting

    def may_advance_past(self, time_s: float) -> bool:
        """Whether every participant has acked beyond ``time_s`` and its commands arrived."""
        return not self.waiting_for(time_s)

    def describe_wait(self, time_s: float) -> str:
        """Human-readable reason of a wait (for the timeout warning)."""
        parts = []
        for name in self.waiting_for(time_s):
            state = self._state[name]
            if state.next_step_ns is None:
                parts.append(f"{name}: no ack yet")
            elif state.next_step_ns <= to_ns(time_s):
                parts.append(f"{name}: acked up to {state.next_step_ns * 1e-9:.3f} s")
            else:
                parts.append(f"{name}: {state.commands_received}/{state.commands_acked} commands")
        return "; ".join(parts)

    def record_timeout(self) -> None:
        """Count one wait that ran into the wall-time timeout."""
        self.timeouts += 1
