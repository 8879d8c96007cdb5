"""The node's settings from parameter values: defaults valid, bad values rejected with reasons."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import yaml

from fpj_sim.core.settings import build_settings
from fpj_sim.errors import SimError

CONFIG = Path(__file__).resolve().parents[2] / "fpj_sim" / "config" / "pehd_6082.yaml"


def _values(**changes: Any) -> dict[str, Any]:
    values = yaml.safe_load(CONFIG.read_text())["machine"]["ros__parameters"]
    values.update(changes)
    return values


def test_yaml_values_build_and_map_to_the_core() -> None:
    settings = build_settings(_values(noise_scale=0.0, faults="force:nan:1"))
    assert settings.clock_mode == "realtime"
    assert settings.lockstep_participants == ("force_mpc", "temperature_mpc", "tj_estimator")
    assert settings.machine.sensors.noise_scale == 0.0
    assert settings.machine.faults.faults[0].kind == "nan"
    assert build_settings(_values(lockstep_participants=[""])).lockstep_participants == ()


@pytest.mark.parametrize(
    ("changes", "reason"),
    [
        ({"clock_mode": "fast"}, "clock_mode 'fast' unknown"),
        ({"material": "wood"}, "unknown material 'wood'"),
        ({"watchdog_force_hold_s": 2.0}, "need 0 < hold < abort"),
        ({"faults": "force:dropout:1"}, "not possible on force"),
        ({"fault_time_base": "wall"}, "time base 'wall' unknown"),
        ({"lockstep_participants": ["a", "a"]}, "repeats a name"),
    ],
)
def test_bad_parameters_rejected_with_reason(changes: dict[str, Any], reason: str) -> None:
    with pytest.raises(SimError, match=reason):
        build_settings(_values(**changes))
