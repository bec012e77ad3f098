"""The one entry-point shape every node of the suite shares (Jazzy style)."""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.utilities import try_shutdown

from mecanum_kinematics.errors import MecanumError


def spin_node(factory: Callable[[], Node], args: Sequence[str] | None = None) -> int:
    """Initialise rclpy, build the node, spin until Ctrl-C or shutdown, clean up.

    A configuration error while building the node (a bad parameter, a model that fails to
    load) is printed as one line on stderr and gives exit status 1, not a traceback.

    Returns:
        The process exit status.
    """
    rclpy.init(args=list(args) if args is not None else None)
    node: Node | None = None
    try:
        node = factory()
        rclpy.spin(node)
    except MecanumError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        try_shutdown()
    return 0
