"""Pure core of fpj_control: no rclpy, no message classes."""

from __future__ import annotations
