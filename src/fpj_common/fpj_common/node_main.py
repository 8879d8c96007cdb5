"""The Jazzy entry-point idiom, written once for every fpj node."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from fpj_common.dds import use_fpj_dds_profiles


def run_node(node_factory: Callable[[], Node], args: Sequence[str] | None = None) -> None:
    """Initialise rclpy, spin the node until Ctrl-C or shutdown, then clean up.

    Args:
        node_factory: builds the node after ``rclpy.init`` (a node class works).
        args: command line arguments (``--ros-args ...``); ``None`` takes ``sys.argv``.
    """
    use_fpj_dds_profiles()
    rclpy.init(args=args)
    node: Node | None = None
    try:
        node = node_factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
