"""Fixtures of the recording tests."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest


@pytest.fixture
def make_recorder(ros_context: Any, executor: Any) -> Callable[..., Any]:
    """``make_recorder(output_dir, **parameters)``: a weld recorder on the test's executor.

    Discovery runs every 50 ms unless ``discovery_period_s`` is given.
    """
    from rclpy.parameter import Parameter

    from fpj_recording.weld_recorder_node import WeldRecorder

    def make(output_dir: Path, **parameters: Any) -> Any:
        values = {"output_dir": str(output_dir), "discovery_period_s": 0.05, **parameters}
        overrides = [Parameter(name, value=value) for name, value in values.items()]
        recorder = WeldRecorder(context=ros_context, parameter_overrides=overrides)
        executor.add_node(recorder)
        return recorder

    return make
