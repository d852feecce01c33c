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
