"""
One source per input: a node follows one publisher of a topic and refuses the others.

Each message is taken with its writer's GID (:mod:`quad_smc_nn.ros.take`; rclpy 7.1.6
does not give it), which the ROS graph names (node and GID of each publisher).

The rule (docs/graph.md, "One commander"):

- which source: the node named by the node's ``*_source`` parameter when one is set
  (any of its publishers), else the first publisher heard from;
- handover: when the followed source leaves the graph or stays silent for
  ``HANDOVER`` s (wall), the next source heard from is followed: one with the
  configured name when one is set, else one not refused before the handover (a
  restarted controller, or the silent one coming back), never a source already
  refused;
- a message is judged only once it is well formed (the node checks it first), so a
  source of malformed messages never becomes the followed one;
- with a configured name, a publisher the graph has not named yet is held back
  (counted as unnamed, neither followed nor refused) for up to ``NAMING_TIME`` s;
- every refused source is reported once (node name and GID) and its messages counted.

This is arbitration among cooperating nodes, not security: any local process on the
domain can publish (DDS Security: docs/security.md).
"""

import collections
import time
from typing import Dict, List, Optional, Tuple

HANDOVER = 0.5  # s (wall) of silence after which the followed source may be replaced
NAMING_TIME = 1.0  # s (wall) a publisher may stay unnamed by the graph before it is judged
UNKNOWN = '_NODE_NAME_UNKNOWN_'  # what rmw says of an endpoint whose node it has not heard


class Arbiter:
    """Follow one writer of a topic; :meth:`accept` each message's publisher GID."""

    def __init__(self, topic: str, preferred: str = '', handover: float = HANDOVER,
                 naming_time: float = NAMING_TIME):
        self.topic, self.preferred = topic, preferred
        self.handover, self.naming_time = handover, naming_time
        self.followed: Optional[bytes] = None
        self.heard = 0.0  # when the followed source was last heard from
        self.handovers = 0  # sources followed after the first
        self.publishers: Dict[bytes, str] = {}  # GID -> node name, as the graph last said
        self.first_heard: Dict[bytes, float] = {}
        self.refused: Dict[bytes, int] = collections.Counter()  # GID -> messages refused
        self.unnamed = 0  # messages held back while their publisher was not named
        self.new_reports: List[bytes] = []  # GIDs refused and not reported yet
        self._reported: set = set()
        self._closed: set = set()  # sources that may not take over (refused before)
        self._last_followed: Optional[bytes] = None

    def update_graph(self, endpoints: List[Tuple[str, bytes]]) -> None:
        """Take the topic's publishers now: (node name, GID) each."""
        self.publishers = {bytes(gid): name for name, gid in endpoints if name != UNKNOWN}
        known = {bytes(gid) for _, gid in endpoints}
        if self.followed is not None and self.followed not in known:
            self._release()

    def knows(self, gid: bytes) -> bool:
        """Return whether the graph named this GID (else read the graph first)."""
        return bytes(gid) in self.publishers

    def _release(self):
        """Drop the followed source (it left or fell silent): the refused ones stay refused."""
        self._closed = set(self.refused)
        self.followed = None

    def _may_follow(self, gid: bytes) -> bool:
        if self.preferred:
            return self.publishers.get(gid) == self.preferred
        return gid not in self._closed

    def accept(self, gid: bytes, now: Optional[float] = None) -> bool:
        """Return whether a message of this publisher GID comes from the followed source."""
        gid, now = bytes(gid), time.monotonic() if now is None else now
        first = self.first_heard.setdefault(gid, now)
        if gid == self.followed:
            self.heard = now
            return True
        if (self.preferred and gid not in self.publishers
                and now - first < self.naming_time):
            self.unnamed += 1  # the graph has not named it yet: judged once it has
            return False
        if self.followed is not None and now - self.heard > self.handover:
            self._release()  # silent for too long: another may take over
        if self.followed is None and self._may_follow(gid):
            self.handovers += self._last_followed not in (None, gid)
            self.followed = self._last_followed = gid
            self.heard = now
            return True
        self.refused[gid] += 1
        if gid not in self._reported:
            self._reported.add(gid)
            self.new_reports.append(gid)
        return False

    def due_reports(self, now: Optional[float] = None) -> List[bytes]:
        """Pop the refused GIDs to report now: named by the graph, or unnamed for long."""
        now = time.monotonic() if now is None else now
        due = [g for g in self.new_reports
               if g in self.publishers or now - self.first_heard[g] >= self.naming_time]
        self.new_reports = [g for g in self.new_reports if g not in due]
        return due

    @property
    def refused_total(self) -> int:
        """Return the number of messages refused."""
        return sum(self.refused.values())

    def describe(self, gid: bytes) -> str:
        """Return 'node (GID 01..)' of a publisher."""
        return f'{self.publishers.get(gid, "an unnamed publisher")} (GID {gid.hex()})'

    def followed_name(self) -> str:
        """Return the followed source's description ('' while none)."""
        return self.describe(self.followed) if self.followed is not None else ''

    def diagnostics(self) -> dict:
        """Return the /diagnostics values of the arbitration (the source, what was refused)."""
        return {'command_source': self.followed_name(),
                'commands_refused': str(self.refused_total), 'refused_sources': self.summary()}

    def summary(self) -> str:
        """Return 'refused N from A, M from B' or 'none refused'."""
        if not self.refused:
            return 'none refused'
        return 'refused ' + ', '.join(f'{n} from {self.describe(g)}'
                                      for g, n in self.refused.items())


RING_WAIT = 0.002  # s: how long a doorbell waits for its message at the reader


class ArbitratedSubscription:
    """
    A raw subscription that hands on each message with its publisher's GID.

    The messages are taken with their publisher's GID from a reader on a hidden node of
    its own (a name starting with '_', which ``ros2 node list`` leaves out) that no
    executor spins, and handed on, oldest first, to ``callback(data, gid)``: at each
    ring of a keep-last-1 "doorbell" reader the node's executor spins (``doorbell``
    True: a node woken by the messages, as the sim by the commands), or when the node
    calls :meth:`take_pending` (``doorbell`` False: a node that needs the messages
    only when something else wakes it, as the controller its references at each
    state; one DDS reader fewer, and no executor callback per message). The callback
    checks the message and then asks :meth:`admit` whether its source is followed. A
    timer (and any GID the graph has not named yet) reads the graph.
    """

    def __init__(self, node, msg_type, topic: str, depth: int, callback, preferred: str = '',
                 graph_period: float = 0.25, doorbell: bool = True):
        import rclpy
        from rclpy.clock import Clock, ClockType
        from quad_smc_nn.ros.take import SourceTaker
        from quad_smc_nn.ros.topics import latest_qos
        self.node, self.topic, self.callback = node, topic, callback
        self.arbiter = Arbiter(topic, preferred)
        name = f'_{node.get_name()}_{topic.strip("/").replace("/", "_")}_reader'
        self._reader_node = rclpy.create_node(name, context=node.context,
                                              start_parameter_services=False)
        reader = self._reader_node.create_subscription(msg_type, topic, lambda data: None,
                                                       latest_qos(depth), raw=True)
        self._taker = SourceTaker(reader)
        self._reader = reader
        self.doorbell = node.create_subscription(
            msg_type, topic, self._ring, latest_qos(1), raw=True) if doorbell else None
        self._polled = 0.0
        node.create_timer(graph_period, self.poll_graph,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))

    def get_publisher_count(self) -> int:
        """Return the number of matched publishers."""
        return self._reader.get_publisher_count()

    def take_pending(self) -> int:
        """Hand on every message queued now; return how many (also done at each doorbell)."""
        count = 0
        while True:
            taken = self._taker.take()
            if taken is None:
                return count
            data, gid, _ = taken
            self.callback(data, gid)
            count += 1

    def _ring(self, _data):
        """
        Take what came at a ring of the doorbell, waiting up to RING_WAIT for it.

        The doorbell and the reader receive each message separately; when the doorbell
        is handed it first, the reader has it a moment later. Not waiting for it left
        the message unread until the next ring: in lockstep a stall until the sim's
        resend, 0.1 s, about once a second of flight.
        """
        if self.take_pending():
            return
        deadline = time.monotonic() + RING_WAIT
        while time.monotonic() < deadline:
            time.sleep(RING_WAIT / 50.0)
            if self.take_pending():
                return

    def admit(self, gid: bytes) -> bool:
        """Return whether a (well-formed) message of this publisher GID is to be used."""
        now = time.monotonic()
        if not self.arbiter.knows(gid) and now - self._polled > 0.01:
            self.poll_graph()  # a new publisher: the graph may name it by now
        if self.arbiter.accept(gid):
            return True
        self._report()
        return False

    def poll_graph(self):
        """Read the topic's publishers from the graph; report newly refused sources."""
        self._polled = time.monotonic()
        self.arbiter.update_graph([(i.node_name, bytes(i.endpoint_gid))
                                   for i in self.node.get_publishers_info_by_topic(self.topic)])
        self._report()

    def _report(self):
        for gid in self.arbiter.due_reports():
            followed = self.arbiter.followed_name() or 'none yet'
            self.node.get_logger().warning(
                f'{self.topic}: not following {self.arbiter.describe(gid)} (one source at a '
                f'time; following {followed}); its messages are refused and counted')

    def destroy(self):
        """Free the taker and destroy the hidden reader's node."""
        self._taker.close()
        self._reader_node.destroy_node()
