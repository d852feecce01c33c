"""State-to-command latencies of a whole flight, in constant memory."""


class LatencyHistogram:
    """State-to-command latencies of a whole flight in constant memory (10 us bins)."""

    BIN = 1e-5  # s
    BINS = 10_000  # up to 0.1 s; the last bin holds everything above

    def __init__(self):
        self.counts = [0] * (self.BINS + 1)
        self.n, self.max = 0, 0.0

    def add(self, latency: float) -> None:
        """Count one latency (s)."""
        self.counts[min(int(latency / self.BIN), self.BINS)] += 1
        self.n += 1
        self.max = max(self.max, latency)

    def quantile(self, q: float) -> float:
        """Return the upper edge (s) of the bin holding quantile q (0 < q <= 1)."""
        need, seen = q * self.n, 0
        for i, count in enumerate(self.counts):
            seen += count
            if seen >= need:
                return self.max if i == self.BINS else min((i + 1) * self.BIN, self.max)
        return self.max

    def describe(self) -> str:
        """Return 'state-to-command latency p50 X us, p99 Y us, max Z us over N states'."""
        if not self.n:
            return 'no state-to-command latency measured'
        return (f'state-to-command latency p50 {self.quantile(0.5) * 1e6:.0f} us, p99 '
                f'{self.quantile(0.99) * 1e6:.0f} us, max {self.max * 1e6:.0f} us over '
                f'{self.n} states')


class LatencyMeter:
    """
    The sim's state-to-command latency: the wall time from a state's publish to its command.

    :meth:`sent` (the physics thread) and :meth:`answered` (the executor's) may run on two
    threads: a lock guards the pending stamps. The last ``recent`` latencies feed
    /diagnostics; the histogram keeps the whole flight for the final line.
    """

    PENDING = 100  # states awaiting their command, kept at most

    def __init__(self, recent: int = 5000):
        import collections
        import threading
        self._lock = threading.Lock()
        self._sent = {}  # stamp ns -> wall time of the state's publish
        self.recent = collections.deque(maxlen=recent)
        self.histogram = LatencyHistogram()

    def sent(self, ns: int, wall: float) -> None:
        """Note that the state stamped ``ns`` was published at ``wall`` (monotonic s)."""
        with self._lock:
            self._sent[ns] = wall
            if len(self._sent) > self.PENDING:
                self._sent.pop(next(iter(self._sent)))

    def answered(self, ns: int, wall: float) -> None:
        """Count the latency of the command stamped ``ns`` that arrived at ``wall``."""
        with self._lock:
            sent = self._sent.pop(ns, None)
        if sent is not None:
            self.recent.append(wall - sent)
            self.histogram.add(wall - sent)

    def diagnostics(self) -> dict:
        """Return the /diagnostics values (us) of the recent latencies."""
        ordered = sorted(self.recent)
        if not ordered:
            return {'latency_samples': '0', 'latency_p50_us': '', 'latency_p99_us': '',
                    'latency_max_us': ''}
        pick = lambda q: ordered[min(len(ordered) - 1, int(q * len(ordered)))] * 1e6  # noqa
        return {'latency_samples': str(len(ordered)), 'latency_p50_us': f'{pick(0.5):.1f}',
                'latency_p99_us': f'{pick(0.99):.1f}',
                'latency_max_us': f'{ordered[-1] * 1e6:.1f}'}
