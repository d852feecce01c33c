"""
What a recording lacks: the messages its writers published that the bag does not hold.

A DDS writer numbers its samples 1, 2, 3, ... and a reliable reader gets them in that
order; a sample the writer no longer had when the reader asked (a realtime writer keeps
the last ``graph.writer_history`` seconds) is skipped, so its number never arrives.
:class:`GapCounter` is fed each message the recorder took, with its writer and number,
and whether it was written (a full disk stops the writing, not the taking); it returns
the gaps: per topic, how many messages are missing between which two recorded ones,
whose stamps (sim time) bound them. Exact for everything between a writer's first and
last message the recorder took; what a writer sent after the recorder's last take (a
killed recorder) is not known here (the orchestrator's bag check knows the flight's
length). No ROS here: the stamps come from a function the recorder passes.
"""

from typing import Callable, Dict, Hashable, List, NamedTuple, Optional


class Gap(NamedTuple):
    """``missing`` messages of ``topic`` between the recorded stamps after_ns and before_ns."""

    topic: str
    missing: int
    after_ns: Optional[int]  # the stamp of the last recorded message before them, if any
    before_ns: Optional[int]  # the stamp of the first recorded one after them, if any
    cause: str  # 'not received' (the reader fell behind) or 'not written' (a write error)
    to_end: bool = False  # nothing of this writer was recorded after them
    writer: str = ''  # the node that published them, if known

    def describe(self) -> str:
        """Return e.g. '/quad/odom: 1,251 messages not received after t = 8.1 s before ...'."""
        after = '' if self.after_ns is None else f' after t = {self.after_ns * 1e-9:.3f} s'
        before = ' to the end' if self.to_end else (
            '' if self.before_ns is None else f' before t = {self.before_ns * 1e-9:.3f} s')
        return f'{self.topic}: {self.missing:,} messages {self.cause}{after}{before}'

    def as_dict(self) -> Dict:
        """Return the gap as plain data (the bag's record)."""
        return {'topic': self.topic, 'missing': self.missing, 'after_s': _seconds(self.after_ns),
                'before_s': _seconds(self.before_ns), 'cause': self.cause,
                'to_end': self.to_end, 'writer': self.writer}


def _seconds(ns: Optional[int]) -> Optional[float]:
    return None if ns is None else round(ns * 1e-9, 9)


class _Stream:
    __slots__ = ('last_sequence', 'last_recorded', 'pending', 'cause')

    def __init__(self, sequence: int):
        self.last_sequence = sequence
        self.last_recorded = None  # the data of the last recorded message
        self.pending = 0  # messages missing since it
        self.cause = ''


class GapCounter:
    """
    Count, per writer of each topic, the messages that are not in the bag (module doc).

    ``stamp_of(topic, data)`` returns a message's stamp (ns) or None; it is called only
    for the two messages around each gap, when :meth:`gaps` is asked. ``writer`` is any
    key of the writer (its GID); None stands for the topic's one writer: a number that
    does not increase then means another writer took its place.
    """

    def __init__(self, stamp_of: Callable[[str, bytes], Optional[int]]):
        self._stamp_of = stamp_of
        self._streams: Dict[tuple, _Stream] = {}
        self._closed: List[tuple] = []  # (topic, writer, missing, after, before, cause)
        self.names: Dict[tuple, str] = {}  # (topic, writer) -> its node's name, if known

    def taken(self, topic: str, writer: Hashable, sequence: int, data: bytes,
              recorded: bool = True) -> bool:
        """
        Count one message taken from ``writer`` (its ``sequence``), recorded or not.

        Return True when the writer is new (the caller may then name it in ``names``).
        """
        key = (topic, writer)
        stream = self._streams.get(key)
        new = stream is None
        if new:
            stream = self._streams[key] = _Stream(sequence)
            skipped = 0
        elif sequence <= stream.last_sequence:  # numbered from 1 again: a new writer
            stream.last_sequence, skipped = sequence, 0
        else:
            skipped = sequence - stream.last_sequence - 1
            stream.last_sequence = sequence
        if skipped:
            self._open(stream, skipped, 'not received')
        if not recorded:
            self._open(stream, 1, 'not written')
            return new
        if stream.pending:
            self._closed.append((topic, writer, stream.pending, stream.last_recorded, data,
                                 stream.cause))
            stream.pending, stream.cause = 0, ''
        stream.last_recorded = data
        return new

    @staticmethod
    def _open(stream: _Stream, count: int, cause: str) -> None:
        if stream.pending and stream.cause != cause:
            cause = 'not received or not written'
        stream.pending += count
        stream.cause = cause

    def gaps(self) -> List[Gap]:
        """Return every gap so far, the open ones (to the end) last, each topic in order."""
        stamp, names = self._stamp_of, self.names
        found = [Gap(topic, missing, None if after is None else stamp(topic, after),
                     stamp(topic, before), cause, False, names.get((topic, writer), ''))
                 for topic, writer, missing, after, before, cause in self._closed]
        for (topic, writer), stream in self._streams.items():
            if stream.pending:
                after = stream.last_recorded
                found.append(Gap(topic, stream.pending,
                                 None if after is None else stamp(topic, after), None,
                                 stream.cause, True, names.get((topic, writer), '')))
        return found

    def last_recorded_ns(self) -> Optional[int]:
        """Return the newest stamp among the last recorded messages of every writer."""
        stamps = [self._stamp_of(topic, stream.last_recorded)
                  for (topic, _), stream in self._streams.items()
                  if stream.last_recorded is not None]
        stamps = [ns for ns in stamps if ns is not None]
        return max(stamps) if stamps else None

    def missing(self) -> Dict[str, int]:
        """Return the number of missing messages per topic (topics with none left out)."""
        totals: Dict[str, int] = {}
        for gap in self.gaps():
            totals[gap.topic] = totals.get(gap.topic, 0) + gap.missing
        return totals


def summary_line(gaps: List[Gap], limit: int = 3) -> str:
    """Return one line for the end of a run: how much is missing, where, per topic."""
    if not gaps:
        return 'the record is complete'
    totals: Dict[str, int] = {}
    for gap in gaps:
        totals[gap.topic] = totals.get(gap.topic, 0) + gap.missing
    starts = [gap.after_ns for gap in gaps if gap.after_ns is not None]
    ends = [gap.before_ns for gap in gaps if gap.before_ns is not None]
    start = f' after t = {min(starts) * 1e-9:.3f} s' if starts else ''
    end = (' to the end' if any(gap.to_end for gap in gaps)
           else f' up to t = {max(ends) * 1e-9:.3f} s' if ends else '')
    span = start + end
    worst = sorted(totals.items(), key=lambda item: (-item[1], item[0]))
    listed = ', '.join(f'{topic} {count:,}' for topic, count in worst[:limit])
    more = f' and {len(worst) - limit} more topics' if len(worst) > limit else ''
    return (f'the record is incomplete: {sum(totals.values()):,} messages of {len(totals)} '
            f'{"topic" if len(totals) == 1 else "topics"} are not in the bag{span} '
            f'({listed}{more}; {len(gaps)} {"gap" if len(gaps) == 1 else "gaps"})')
