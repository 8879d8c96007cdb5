"""Machine side of the lock-step protocol."""

from __future__ import annotations

import pytest

from fpj_sim.core.lockstep import LockstepGate
from fpj_sim.errors import LockstepError


def test_waits_for_an_ack_beyond_t() -> None:
    gate = LockstepGate(["force_mpc", "temperature_mpc"])
    assert gate.waiting_for(0.0) == ["force_mpc", "temperature_mpc"]
    gate.on_ack("force_mpc", 0.02, 0)
    gate.on_ack("temperature_mpc", 0.1, 0)
    assert gate.may_advance_past(0.0)
    assert gate.waiting_for(0.02) == ["force_mpc"]
    gate.on_ack("force_mpc", 0.04, 0)
    assert gate.may_advance_past(0.02)
    assert not gate.may_advance_past(0.1)


def test_waits_until_the_acked_commands_arrived() -> None:
    gate = LockstepGate(["force_mpc"])
    gate.on_ack("force_mpc", 0.04, 3)
    assert not gate.may_advance_past(0.02)
    gate.on_command("force_mpc", 1)
    assert "1/3 commands" in gate.describe_wait(0.02)
    gate.on_command("force_mpc", 3)
    assert gate.may_advance_past(0.02)
    gate.on_command("force_mpc", 2)  # late, out of order: the highest counts
    assert gate.may_advance_past(0.02)


def test_float_times_compared_in_nanoseconds() -> None:
    gate = LockstepGate(["p"])
    gate.on_ack("p", 0.1 + 0.2, 0)  # 0.30000000000000004
    assert not gate.may_advance_past(0.3)
    gate.on_ack("p", 0.32, 0)
    assert gate.may_advance_past(0.3)


def test_others_ignored_empty_never_waits_and_bad_lists_rejected() -> None:
    gate = LockstepGate([])
    gate.on_ack("x", 1.0, 5)
    gate.on_command("x", 1)
    assert gate.may_advance_past(123.0)
    with pytest.raises(LockstepError, match="distinct"):
        LockstepGate(["a", "a"])
    with pytest.raises(LockstepError, match="non-empty"):
        LockstepGate([""])
    gate.record_timeout()
    assert gate.timeouts == 1
