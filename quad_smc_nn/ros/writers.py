"""
The graph's publishers: no reader can make one fail, in either time mode (docs/graph.md).

Realtime writers keep the last samples (``topics.qos`` with a depth): a publish never
waits for a reader; one the middleware refuses anyway is dropped and counted, never
raised into the node. Lockstep writers keep all: a reader that has not acknowledged
the profile's resource limit of samples makes Fast DDS hold a publish for its
max_blocking_time (0.1 s) and then refuse it. The sim's gate
(:class:`quad_smc_nn.protocols.observers.ObserverGate`) keeps the graph's writers below
that; should one reach it anyway (a foreign reliable reader that stopped reading), the
sample is offered again until it is taken or the node stops: lockstep is virtual time,
so the flight waits, and the wait is said once per stall with the readers' names.
"""

import time

from quad_smc_nn.protocols.observers import StallWatch
from quad_smc_nn.ros import runtime, topics
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

SAY_AFTER = 1.0  # s wall: a lockstep publish held this long is said


class GraphWriter:
    """One topic's publisher with the time mode's history (``depth`` 0: lockstep, keep all)."""

    def __init__(self, node, msg_type, topic: str, depth: int):
        self.node, self.topic, self.lockstep = node, topic, depth == 0
        self.publisher = node.create_publisher(msg_type, topic, topics.qos(topic, depth))
        self.refused = 0  # publishes the middleware refused and that were dropped
        self._watch = StallWatch(f'lockstep: a publish on {topic} waits for its readers to '
                                 'take what they were sent', SAY_AFTER)

    def publish(self, data) -> bool:
        """Publish a message (or its CDR bytes); return False if it was dropped."""
        try:
            self.publisher.publish(data)
            return True
        except _rclpy.RCLError as error:
            if self.lockstep:
                return self._offer_again(data)
            self.refused += 1
            self.node.get_logger().warning(
                f'{self.topic}: the middleware refused a publish ({self.refused} so far: '
                f'{str(error).split(",")[0]}); dropped, the flight goes on',
                throttle_duration_sec=1.0)
            return False

    def _offer_again(self, data) -> bool:
        """Lockstep: publish until the middleware takes it, or the node stops."""
        while not runtime.stopping() and self.node.context.ok():
            line = self._watch.waiting(time.monotonic(), self.readers())
            if line:
                self.node.get_logger().warning(line)
            try:
                self.publisher.publish(data)  # held up to max_blocking_time, then refused
            except _rclpy.RCLError:
                continue
            line = self._watch.ended(time.monotonic())
            if line:
                self.node.get_logger().info(line)
            return True
        self.refused += 1
        return False

    def readers(self) -> str:
        """Return the names of the nodes that read this topic (for a line about a wait)."""
        names = sorted({i.node_name for i in self.node.get_subscriptions_info_by_topic(
            self.topic)})
        return ', '.join(names) or 'no reader named yet'

    def get_subscription_count(self) -> int:
        """Return the number of matched readers."""
        return self.publisher.get_subscription_count()

    def acknowledged(self, timeout: float = 0.0) -> bool:
        """Return whether every reader acknowledged every sample (waiting up to ``timeout``)."""
        from rclpy.duration import Duration
        return self.publisher.wait_for_all_acked(Duration(seconds=timeout))


def writer_depth(graph, rate: float) -> int:
    """Return a stream's history: 0 (keep all) in lockstep, else writer_history at ``rate``."""
    if graph.time_mode == 'lockstep':
        return 0
    return topics.history_depth(graph.writer_history, rate)
