"""Quick tier of the fault campaign: one full (100 mm) weld per case through the real graph.

Every case must show 0 commands outside the machine limits, 0 recorded messages lost, 0
unhandled exceptions and its designed behaviour (docs/safety.md). No case is expected to fail.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import pytest

pytest.importorskip("rclpy")

from fpj_studies.faults import (
    CASES,
    QUICK,
    Action,
    FaultCaseError,
    command_violations,
    get_case,
    lost_messages,
    run_case,
)

SEAM_MM = 100.0


def _domain() -> int:
    """A ROS domain of the fault cases' own, derived from the run's ``FPJ_TEST_DOMAIN_ID``.

    Not the run's domain: the cases restart SIGKILLed nodes, whose rediscovery must not meet
    the participants that earlier tests of the run may still hold in that domain (the
    localhost profile discovers by unicast to a bounded range of participant ports).
    """
    run = int(os.environ.get("FPJ_TEST_DOMAIN_ID", os.environ.get("ROS_DOMAIN_ID", "1")))
    return 1 + (run + 49) % 100


def test_quick_tier_is_a_subset_covering_the_issue() -> None:
    items = {get_case(name).item for name in QUICK}
    assert items == set(range(1, 11)) - {3}  # frozen sensors only in the full campaign
    assert len({c.name for c in CASES}) == len(CASES)


def test_action_validation_rejects_bad_specs() -> None:
    with pytest.raises(FaultCaseError, match="trigger"):
        Action("SOMETIME", 1.0, "abort")
    with pytest.raises(FaultCaseError, match="kind"):
        Action("FEED", 1.0, "explode")
    with pytest.raises(FaultCaseError, match="delay"):
        Action("FEED", -1.0, "abort")


def _header(stamp_s: float, payload: bytes = b"") -> bytes:
    ns = round(stamp_s * 1e9)
    sec, nsec = divmod(ns, 1_000_000_000)
    return b"\x00\x01\x00\x00" + sec.to_bytes(4, "little") + nsec.to_bytes(4, "little") + payload


def test_lost_messages_compares_exact_bytes_inside_the_window() -> None:
    observed = [("/a", _header(1.0, b"x")), ("/a", _header(2.0, b"y")), ("/b", _header(5.0))]
    recorded = [("/a", _header(1.0, b"x")), ("/a", _header(2.0, b"changed"))]
    lost = lost_messages(observed, recorded, (0, round(3e9)))
    assert lost == {"/a": 1}  # /b lies outside the window

    # the zero padding to 4 bytes that a message gets on Fast DDS's UDP path is no loss; a
    # changed byte is
    odd = _header(1.0, b"model\x00")  # 18 bytes: a message that ends with a string
    assert lost_messages([("/d", odd)], [("/d", odd + b"\x00\x00")], (0, round(3e9))) == {}
    changed = [("/d", odd[:-1] + b"\x01\x00\x00")]
    assert lost_messages([("/d", odd)], changed, (0, round(3e9))) == {"/d": 1}


class _Msg:
    def __init__(self, t: float, **fields: float) -> None:
        sec, nsec = divmod(round(t * 1e9), 1_000_000_000)
        self.header = type("H", (), {"stamp": type("S", (), {"sec": sec, "nanosec": nsec})})
        self.__dict__.update(fields)


def test_command_violations_checks_limits_rate_and_applied_state() -> None:
    axis = [
        _Msg(
            1.0,
            phase=2,
            spindle_speed_rpm=500.0,
            spindle_acceleration_rpm_s=0.0,
            plunge_depth_mm=0.4,
            plunge_rate_mm_s=0.0,
        )
    ]
    spindle = [
        _Msg(1.0, mode=1, acceleration_rpm_s=400.0, speed_rpm=540.0),
        _Msg(1.0, mode=1, acceleration_rpm_s=1500.0, speed_rpm=540.0),
        _Msg(1.0, mode=0, speed_rpm=float("nan"), acceleration_rpm_s=0.0),
    ]
    plunge = [_Msg(1.0, depth_mm=0.42), _Msg(1.0, depth_mm=0.5), _Msg(1.0, depth_mm=2.0)]
    found = command_violations(spindle, plunge, axis, tick_s=0.02)  # rate step 0.04 mm
    assert len(found) == 4
    assert any("acceleration 1500" in f for f in found)
    assert any("speed nan" in f for f in found)
    assert any("plunge step +0.100" in f for f in found)
    assert any("plunge depth 2" in f for f in found)
    assert command_violations(spindle[:1], plunge[:1], axis, tick_s=0.02) == []


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.parametrize("name", QUICK)
def test_fault_case(name: str, tmp_path: Path) -> None:
    # the cases' KPI goals were sized on the ideal plant (eq. (7)); on the physical plant our
    # profile misses the temperature goal (docs/sim.md): select the ideal plant explicitly,
    # and the controller's model of it, Table 2 (our default model, with the slow mode, was
    # identified on the physical plant)
    from fpj_control.temperature_mpc_node import model_file

    case = get_case(name)
    case = dataclasses.replace(
        case,
        machine=(*case.machine, ("plant_model", "ideal")),
        temperature_mpc=(*case.temperature_mpc, ("model_path", str(model_file("", "paper")))),
    )
    result = run_case(case, tmp_path, domain_id=_domain(), seam_length_mm=SEAM_MM)
    assert result.outside_limits == 0, result.details
    assert result.lost == 0, result.details
    assert result.exceptions == []
    assert result.failures == [], result.observed
    assert result.phase == get_case(name).expected.phase
