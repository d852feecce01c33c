"""
The newest /clock, taken when asked: no callback per tick, no stale queue.

A reader on a node of its own that no executor spins: DDS keeps the newest tick
(keep last 1), and :meth:`ClockReader.now` takes it on demand. The orchestrator
follows sim time with it, and a realtime controller judges a state's age against
it (the node's own ROS clock is only as fresh as its last /clock callback, which a
busy executor may not have run yet).
"""

import time

from quad_smc_nn.protocols.control import FRESH_CLOCK
from quad_smc_nn.ros import topics, wire


class ClockReader:
    """The newest sim time on /clock of a context (ns), 0 before the first tick."""

    def __init__(self, context, name: str):
        import rclpy
        from rosgraph_msgs.msg import Clock
        self._type = Clock
        self.node = rclpy.create_node(name, context=context, start_parameter_services=False)
        self._subscription = self.node.create_subscription(
            Clock, topics.CLOCK, lambda data: None, topics.clock_subscription_qos(), raw=True)
        self._ns = 0
        self.seen = False  # whether a tick has come at all

    def now(self) -> int:
        """Return the newest /clock time received (ns)."""
        with self._subscription.handle:
            taken = self._subscription.handle.take_message(self._type, True)
        if taken is not None:
            self._ns = wire.clock_cdr_nanoseconds(taken[0])
            self.seen = True
        return self._ns

    def fresh(self, ns: int, seconds: float = FRESH_CLOCK) -> int:
        """Return the newest /clock read over the next ``seconds`` s, ``ns`` at least."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            time.sleep(seconds / 10.0)  # ticks come at the physics rate
            ns = max(ns, self.now())
        return ns

    def destroy(self):
        """Destroy the reader's node."""
        self.node.destroy_node()


class DiagnosticsTimeReader:
    """
    Sim time as the sim reports it on /diagnostics (its arrays are stamped in sim time).

    The same interface as :class:`ClockReader` for a follower that needs no more than
    about one update per wall second (the nodes publish /diagnostics at 1 Hz): the
    orchestrator's progress bar. It is not one more reader of /clock, so the sim sends
    each tick to one reader fewer, and this process's middleware receives 1 message a
    second instead of every tick.
    """

    def __init__(self, context, name: str, source: str = 'quad_sim_node'):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.serialization import deserialize_message
        self._type, self._decode, self._source = DiagnosticArray, deserialize_message, source
        self.node = rclpy.create_node(name, context=context, start_parameter_services=False)
        self._subscription = self.node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS, lambda data: None,
            topics.qos(topics.DIAGNOSTICS), raw=True)
        self._ns = 0

    def now(self) -> int:
        """Return the stamp of the sim's latest /diagnostics (ns), 0 before the first."""
        with self._subscription.handle:
            while True:
                taken = self._subscription.handle.take_message(self._type, True)
                if taken is None:
                    break
                msg = self._decode(taken[0], self._type)
                if any(status.name.startswith(self._source) for status in msg.status):
                    stamp = msg.header.stamp
                    self._ns = stamp.sec * 1_000_000_000 + stamp.nanosec  # in order: one writer
        return self._ns

    def destroy(self):
        """Destroy the reader's node."""
        self.node.destroy_node()


class NodeClockFeed:
    """
    A node's ROS clock fed by the node itself, not by rclpy's per-tick /clock callback.

    With ``use_sim_time`` rclpy's TimeSource runs a Python callback for every /clock
    message (1,000 per sim second in realtime) only to keep ``node.get_clock()`` current;
    a node that reads /clock itself (the trajectory node's callback, the controller's
    :class:`ClockReader`) detaches it and calls :meth:`set_time` with each time it takes. The
    clock then says the sim time as fresh as the node's last read; ``use_sim_time``
    still decides whether it is sim or system time (rclpy 7.1.6: ``Node._time_source``).
    """

    def __init__(self, node):
        from rclpy.time import Time
        self._time = Time
        source = getattr(node, '_time_source', None)
        if source is not None:
            source.detach_node()  # destroys its /clock subscription
        self._clock = node.get_clock()

    def set_time(self, ns: int) -> None:
        """Make the node's clock say ``ns`` (sim time) from now on."""
        self._clock.set_ros_time_override(self._time(nanoseconds=ns))
