"""Pure core of fpj_sim: no rclpy, no message classes."""

from __future__ import annotations
