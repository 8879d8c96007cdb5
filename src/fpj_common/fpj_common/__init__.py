"""Shared plumbing of the fpj nodes: topic names, QoS profiles, node entry points."""

from __future__ import annotations
