"""
The graph's rules as plain classes: fed events and times, returning decisions.

No rclpy and no files here (tools/import_graph.py checks it): each rule is tested without
ROS, and a node only turns messages into events and decisions into publishes.
"""

from typing import NamedTuple


class Say(NamedTuple):
    """A line for a node's log: its level ('info', 'warning', 'error', 'fatal'), its text."""

    level: str
    line: str
