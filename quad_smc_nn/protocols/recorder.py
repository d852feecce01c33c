"""
What the recorder decides (mcap_recorder_node; docs/recording.md), without ROS.

- :class:`TopicSelection`: which topics are recorded (named, excluded, hidden);
- :func:`adapted_qos`: the QoS of a topic's reader, adapted to its publishers' offers as
  rosbag2's adaptive QoS does;
- :func:`by_writer_gid`: which readers take their messages with the writers' GIDs;
- :func:`writer_name`: which node a new writer of a topic is;
- :class:`WriteErrorRule`: what the recorder does and says once its bag cannot be written;
- :class:`Drain`: on stop, how long the recorder keeps taking what is still queued;
- :func:`bag_record`, :func:`wrote_line`, :func:`gap_lines`: what it writes into the bag
  and says at the end.

What a recording lacks (the gaps) is :mod:`quad_smc_nn.protocols.recording`'s. The QoS
values are rosbag2's strings (``'reliable'``, ``'keep_all'``: the bag's own form,
quad_smc_nn/bag/schema.py); the node turns them into rclpy's QoSProfile.
"""

import time
from typing import Callable, Dict, Iterable, List, NamedTuple, Optional, Sequence, Tuple

from quad_smc_nn.protocols.recording import Gap, summary_line
import yaml

# Keep-last depth of a best-effort reader: at 1 kHz this covers a 1 s stall without loss.
QUEUE_DEPTH = 1000
# On stop, keep taking queued messages until DRAIN_IDLE_SPINS polls in a row, each after a
# wait of DRAIN_IDLE s, took none (at most DRAIN_BUDGET s).
DRAIN_IDLE, DRAIN_IDLE_SPINS, DRAIN_BUDGET = 0.05, 3, 2.0
GAP_LINES = 20  # the gaps said one per line at the end (the bag's record holds them all)


def is_hidden(topic: str) -> bool:
    """Return whether a topic is hidden: one part of its name starts with '_' (as ROS)."""
    return any(part.startswith('_') for part in topic.split('/') if part)


class TopicSelection:
    """
    Which topics are recorded: the named ones (every one when none is named), less the excluded.

    A hidden topic (``/_private``, ``/a/_b``) is recorded only when named, as ``ros2 bag
    record`` does; an excluded one never, even when named.
    """

    def __init__(self, topics: Iterable[str] = (), exclude: Iterable[str] = ()):
        self.topics, self.exclude = frozenset(topics), frozenset(exclude)

    def selected(self, topic: str) -> bool:
        """Return whether ``topic`` is to be recorded."""
        if topic in self.exclude:
            return False
        if self.topics:
            return topic in self.topics
        return not is_hidden(topic)

    def describe(self) -> str:
        """Return the named topics for a log line ('all' when none is named)."""
        return ', '.join(sorted(self.topics)) or 'all'


class ReaderQoS(NamedTuple):
    """A reader's QoS in rosbag2's strings (quad_smc_nn/bag/schema.py's qos_profile_dict)."""

    history: str  # 'keep_all' or 'keep_last'
    depth: int
    reliability: str  # 'reliable' or 'best_effort'
    durability: str  # 'transient_local' or 'volatile'


def adapted_qos(offers: Sequence[Dict]) -> ReaderQoS:
    """
    Return the reader QoS for a topic's publishers' offers, as rosbag2's adaptive QoS.

    ``offers``: one dict per publisher with rosbag2's ``'reliability'`` and
    ``'durability'`` strings (what the bag's metadata holds). Reliable only if every
    publisher is reliable, transient local only if every publisher is (no publisher: best
    effort and volatile). A reliable topic is kept with KEEP_ALL: a recorder that falls
    behind then slows its writers down instead of losing samples; a best-effort one keeps
    the last ``QUEUE_DEPTH``.
    """
    reliable = bool(offers) and all(o['reliability'] == 'reliable' for o in offers)
    latched = bool(offers) and all(o['durability'] == 'transient_local' for o in offers)
    return ReaderQoS('keep_all' if reliable else 'keep_last', QUEUE_DEPTH,
                     'reliable' if reliable else 'best_effort',
                     'transient_local' if latched else 'volatile')


def by_writer_gid(taking: bool, publisher_count: Callable[[], int]) -> bool:
    """
    Return whether a reader takes its messages with their writers' GIDs (a ctypes take).

    From the first poll its topic has several publishers on, and for good once ``taking``:
    the gap counter keys each writer's sample numbers by its GID then (one writer alone is
    keyed None, by the cheaper take). ``publisher_count`` is asked only while not taking:
    an rcl call per reader and poll spared.
    """
    return taking or publisher_count() > 1


def writer_name(gid: Optional[bytes], publishers: Iterable[Tuple[str, bytes]]) -> Optional[str]:
    """
    Return the node name of a new writer of a topic, or None when it is not known.

    ``gid``: the writer's GID, or None for the topic's one writer (named only while the
    topic has exactly one publisher); ``publishers``: (node name, GID) of its publishers.
    """
    names = [name for name, key in publishers if gid is None or key == gid]
    return names[0] if names and (gid is not None or len(names) == 1) else None


class WriteErrorRule:
    """
    What the recorder does once its bag cannot be written any more (a full disk).

    The bag is finalized at once with what it holds; then, by ``on_write_error``, the
    recorder goes on counting what it can no longer write (``'continue'``) or stops
    (``'stop'``: lockstep, whose flight would otherwise wait for it). Exit code 3 either way.
    """

    def __init__(self, on_write_error: str):
        self.stops = on_write_error == 'stop'

    @staticmethod
    def error(error: str, wall: float, until_ns: Optional[int]) -> str:
        """Return the write error, with when (wall time, s) and after the messages of when."""
        return (f'{error} at {time.strftime("%H:%M:%S", time.localtime(wall))}'
                + ('' if until_ns is None else
                   f', after the messages of t = {until_ns * 1e-9:.3f} s'))

    def line(self, error: str, messages: int, finalized: bool) -> str:
        """Return the line said once the bag could not be written (``error``: :meth:`error`)."""
        state = ('finalized: every reader reads it' if finalized else
                 'not finalized: readers read it up to its last complete chunk')
        going = ('the recorder stops' if self.stops else
                 'what comes from now on is counted, not written')
        return (f'the bag cannot be written any more ({error}): it holds {messages} messages '
                f'and is {state}; {going}')

    def drains(self, bag_closed: bool) -> bool:
        """Return whether to take what is still queued on stop (not once it stopped)."""
        return not (bag_closed and self.stops)


class Drain:
    """
    On stop: take what is queued until a few polls in a row took nothing, in bounded time.

    Fed the time (s, any monotonic clock) and what each poll took; says whether to poll
    again and how long to wait before (the publishers' last messages arrive meanwhile).
    """

    def __init__(self, start: float, budget: float = DRAIN_BUDGET, idle: float = DRAIN_IDLE,
                 idle_polls: int = DRAIN_IDLE_SPINS):
        self.deadline, self.idle, self.idle_polls = start + budget, idle, idle_polls
        self.idle_in_a_row = 0  # polls in a row that took nothing

    def goes_on(self, now: float) -> bool:
        """Return whether to poll again at ``now``."""
        return self.idle_in_a_row < self.idle_polls and now < self.deadline

    def taken(self, count: int) -> float:
        """Note a poll that took ``count`` messages; return the wait before the next (s)."""
        if count:
            self.idle_in_a_row = 0
            return 0.0
        self.idle_in_a_row += 1
        return self.idle


def bag_record(gaps: List[Gap], write_error: str) -> Dict[str, str]:
    """Return the record of what the bag lacks, as the bag holds it (docs/recording.md)."""
    return {'complete': 'false' if gaps or write_error else 'true',
            'gaps': yaml.safe_dump([g.as_dict() for g in gaps], sort_keys=False),
            'write_error': write_error}


def wrote_line(counts: Dict[str, int], path: str, finalized: bool) -> str:
    """Return the recorder's last line: how many messages of which topics went where."""
    lines = ', '.join(f'{topic}: {count}' for topic, count in sorted(counts.items()))
    return (f'wrote {sum(counts.values())} messages to {path} ({lines or "no topics"})'
            f'{"" if finalized else "; the bag is not finalized"}')


def gap_lines(gaps: List[Gap], limit: int = GAP_LINES) -> List[str]:
    """Return what is said of an incomplete record: the summary, then the first gaps."""
    return [summary_line(gaps)] + [f'  {gap.describe()}' for gap in gaps[:limit]]
