"""Weld bag reading, writing and analysis with rosbags (no rclpy)."""

from __future__ import annotations
