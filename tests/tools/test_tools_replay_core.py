"""The pure parts of ``fpj-replay``: node names, the lock-step gate and the output diff."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import pytest

from fpj_recording.bag.errors import BagConfigError
from fpj_recording.bag.replay import ReplayGate, diff_outputs, format_diff, parse_nodes


@dataclass
class Msg:
    value: float
    flag: str = ""
    profile: list[float] = field(default_factory=list)
    solve_time_ms: float = 0.0  # wall clock: never compared


def test_node_names_come_in_creation_order_and_are_checked() -> None:
    assert parse_nodes("tj_estimator, force_mpc") == ("force_mpc", "tj_estimator")
    for bad in ("", "machine", "tj_estimator,tj_estimator"):
        with pytest.raises(BagConfigError):
            parse_nodes(bad)


def test_gate_waits_for_acks_beyond_the_tick_and_the_counted_commands() -> None:
    gate = ReplayGate(["force_mpc", "tj_estimator"])
    assert gate.waiting_for(0) == ["force_mpc", "tj_estimator"]
    gate.on_ack("force_mpc", 100, 2)
    gate.on_ack("tj_estimator", 100, 0)
    gate.on_ack("someone_else", 0, 9)  # ignored
    assert gate.waiting_for(50) == ["force_mpc"]  # 0 of 2 commands arrived
    gate.on_command("force_mpc", 2)
    assert gate.waiting_for(50) == []
    assert gate.waiting_for(100) == ["force_mpc", "tj_estimator"]  # next_step must be > t


def test_identical_outputs_are_equal_within_zero() -> None:
    rows = [(1, Msg(1.0, "", [1.0, math.nan])), (2, Msg(math.nan, "x"))]
    other = [(1, Msg(1.0, "", [1.0, math.nan], 5.0)), (2, Msg(math.nan, "x", [], 9.0))]
    (d,) = diff_outputs({"/t": rows}, {"/t": other})
    assert d.equal and d.max_abs == 0.0 and math.isnan(d.first_time_s)
    assert "identical within 0" in format_diff([d])


def test_differences_give_max_rms_and_the_first_time_beyond_the_tolerance() -> None:
    old = [(10**9, Msg(1.0)), (2 * 10**9, Msg(2.0)), (3 * 10**9, Msg(3.0))]
    new = [(10**9, Msg(1.0)), (2 * 10**9, Msg(2.1)), (3 * 10**9, Msg(4.0))]
    (d,) = diff_outputs({"/t": old}, {"/t": new}, tolerance=0.5)
    (value,) = (f for f in d.fields if f.field == "value")
    assert value.max_abs == pytest.approx(1.0)
    assert value.rms == pytest.approx(math.sqrt((0.1**2 + 1.0) / 3))
    assert value.first_time_s == pytest.approx(3.0)  # 0.1 at 2 s is within the tolerance
    assert not d.equal and "DIFFERS" in format_diff([d])
    (loose,) = diff_outputs({"/t": old}, {"/t": new}, tolerance=1.0)
    assert loose.equal


def test_strings_nan_arrays_and_missing_messages() -> None:
    (d,) = diff_outputs(
        {"/t": [(1, Msg(math.nan, "a", [1.0]))]}, {"/t": [(1, Msg(0.0, "b", [1.0, 2.0]))]}
    )
    assert {f.field: f.max_abs for f in d.fields} == {
        "value": math.inf,
        "flag": math.inf,
        "profile": math.inf,
    }
    (gap,) = diff_outputs({"/t": [(1, Msg(1.0)), (2, Msg(1.0))]}, {"/t": [(1, Msg(1.0))]})
    assert not gap.equal and gap.paired == 1  # a recorded message the replay did not give
    (edge,) = diff_outputs({"/t": [(2, Msg(1.0))]}, {"/t": [(1, Msg(7.0)), (2, Msg(1.0))]})
    assert edge.equal and edge.outside_span == 1  # before the recorded span: not compared
    with pytest.raises(BagConfigError):
        diff_outputs({}, {}, tolerance=-1.0)
