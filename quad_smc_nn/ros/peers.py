"""
What a node learns about the other nodes of its graph: a peer's parameter, asked once.

The sim asks each command publisher for its ``graph.time_mode`` before it flies, so
that a lockstep sim and a realtime controller (or the reverse) never meet silently.
A publisher without the parameter (a plain rclpy node commanding rotor speeds) or
without a parameter service answers nothing, and is flown with.
"""

import time
from typing import List, Optional, Tuple

UNNAMED = '_NODE_NAME_UNKNOWN_'  # the graph's name of a node not known yet
UNNAMED_GRACE = 1.0  # s: how long an unnamed publisher is waited for before it is left out


def named_peers(infos, now: float, unnamed_since: float,
                grace: float = UNNAMED_GRACE) -> Tuple[Optional[List[str]], float]:
    """
    Return (the full names of the nodes behind ``infos`` or None: wait, unnamed since).

    ``unnamed_since`` is when an unnamed endpoint was first seen (0: none yet). An
    endpoint is discovered before its node's name (which comes in a message of its
    own), and the graph names it ``_NODE_NAME_UNKNOWN_`` meanwhile: a question asked
    by that name is never answered (the sim waited for its 5 s timeout before 3 of 22
    flights here). Such an endpoint is waited for ``grace`` s after it was first seen,
    then left out (a writer that is no ROS node).
    """
    names = []
    for info in infos:
        if info.node_name == UNNAMED:
            unnamed_since = unnamed_since or now
            if now - unnamed_since < grace:
                return None, unnamed_since
            continue
        names.append(f'{info.node_namespace.rstrip("/")}/{info.node_name}')
    return names, unnamed_since


def reads_all(node, name: str, topic_names) -> bool:
    """Return whether a node named ``name`` reads every topic of ``topic_names``."""
    return all(name in {i.node_name for i in node.get_subscriptions_info_by_topic(topic)}
               for topic in topic_names)


class PeerParameter:
    """
    One parameter of another node, asked through its parameter service (non-blocking).

    A question unanswered after ``retry`` s is asked again: a service that has just
    been discovered may not have discovered the asker's reply reader yet, and then its
    reply is lost (one sim in a fresh-clone suite waited for the 5 s timeout with every
    peer named). Reading a parameter twice changes nothing.
    """

    def __init__(self, node, peer: str, name: str, timeout: float = 5.0, retry: float = 0.25):
        from rclpy.parameter_client import AsyncParameterClient
        self.peer, self.name, self.retry = peer, name, retry
        self._client = AsyncParameterClient(node, peer)
        self._future = None
        self._asked = 0.0
        self._deadline = time.monotonic() + timeout
        self.value: Optional[str] = None
        self.done = False
        self.questions = 0  # how many times it was asked

    def poll(self) -> bool:
        """Advance the question; return True once answered or given up (see ``value``)."""
        if self.done:
            return True
        now = time.monotonic()
        if self._future is not None and not self._future.done() and (
                now - self._asked > self.retry):
            self._future = None  # its reply may be lost: ask again
        if self._future is None:
            if self._client.services_are_ready():
                self._future = self._client.get_parameters([self.name])
                self._asked = now
                self.questions += 1
        elif self._future.done():
            result = self._future.result()
            values = result.values if result is not None else []
            # A string parameter's value; NOT_SET (type 0) and others give ''.
            self.value = values[0].string_value if values and values[0].type == 4 else ''
            self.done = True
        if not self.done and time.monotonic() > self._deadline:
            self.value, self.done = '', True
        return self.done


class SingleClock:
    """Say once, in one line, when /clock has more than one publisher (two sims)."""

    def __init__(self, node):
        self.node, self.reported = node, False

    def check(self) -> None:
        """Look at /clock's publishers (call from a timer)."""
        from quad_smc_nn.ros.topics import CLOCK
        names = sorted(f'{i.node_namespace.rstrip("/")}/{i.node_name}'
                       for i in self.node.get_publishers_info_by_topic(CLOCK))
        if len(names) > 1 and not self.reported:
            self.reported = True
            self.node.get_logger().error(
                f'{len(names)} publishers of /clock on this domain ({", ".join(names)}): two '
                'sims on one domain is a configuration error; give each graph its own '
                'ROS_DOMAIN_ID')
        elif len(names) <= 1:
            self.reported = False


class TimeModes:
    """
    Ask every publisher of a topic (the sim's commanders) its ``graph.time_mode``.

    :meth:`check` returns None while a question is open (or a publisher is still
    unnamed: :func:`named_peers`), else the line of a mismatch, '' when all agree.
    A publisher without the parameter (a plain ROS node) agrees.
    """

    def __init__(self, node, topic: str, mode: str, who: str):
        self.node, self.topic, self.mode, self.who = node, topic, mode, who
        self.questions = {}  # peer -> PeerParameter of its graph.time_mode
        self.unnamed_since = 0.0  # monotonic time a publisher was first seen unnamed

    def check(self) -> Optional[str]:
        """Advance the questions; return None (not yet), '' (agreed) or the mismatch."""
        peers, self.unnamed_since = named_peers(
            self.node.get_publishers_info_by_topic(self.topic), time.monotonic(),
            self.unnamed_since)
        if peers is None:
            return None
        for peer in peers:
            if peer not in self.questions:
                self.questions[peer] = PeerParameter(self.node, peer, 'graph.time_mode')
        if not all(q.poll() for q in self.questions.values()):
            return None
        for peer, question in self.questions.items():
            if question.value and question.value != self.mode:
                return (f'time mode mismatch: {self.who} is {self.mode} but {peer} is '
                        f'{question.value}; give both the same graph.time_mode')
        return ''
