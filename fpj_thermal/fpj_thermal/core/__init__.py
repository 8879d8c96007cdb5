"""Pure core of fpj_thermal: no rclpy, no message classes."""

from __future__ import annotations

from fpj_thermal.core.estimator import EstimatorConfig, ThermalState, ToolPassEstimator
from fpj_thermal.core.fdm import ColumnModel, FdmSolver, SolverConfig, paper_explicit_euler
from fpj_thermal.core.feedforward import FeedForward, FeedForwardConfig
from fpj_thermal.core.materials import PRESETS, Layer, LayerStack, Material, Melting, preset_stack
from fpj_thermal.core.tool_pass import PassResult, ToolPassModel, tool_pass_time_s

__all__ = [
    "PRESETS",
    "ColumnModel",
    "EstimatorConfig",
    "FdmSolver",
    "FeedForward",
    "FeedForwardConfig",
    "Layer",
    "LayerStack",
    "Material",
    "Melting",
    "PassResult",
    "SolverConfig",
    "ThermalState",
    "ToolPassEstimator",
    "ToolPassModel",
    "paper_explicit_euler",
    "preset_stack",
    "tool_pass_time_s",
]
