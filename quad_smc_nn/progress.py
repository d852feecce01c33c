"""
A dependency-free progress bar for long runs (studies, flights through the graph).

On a terminal it redraws one line; elsewhere (CI logs, pipes) it prints a line
at most every ``every`` seconds, so logs stay short but show that work goes on.
"""

import sys
import time
from typing import Optional, TextIO


class Progress:
    """
    Report ``done`` of ``total`` units with rate and time left.

    ``initial`` units were done before (a resumed campaign): the rate and the time
    left count only the work done since.
    """

    def __init__(self, total: float, label: str, unit: str = '', stream: Optional[TextIO] = None,
                 every: float = 5.0, width: int = 30, initial: float = 0.0):
        self.total, self.label, self.unit = float(total), label, unit
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, 'isatty') and self.stream.isatty()
        self.every, self.width = every, width
        self.start = time.monotonic()
        self._last = -float('inf')
        self.initial = self.done = float(initial)

    def line(self) -> str:
        """Return the text of the bar as it stands, without a newline."""
        fraction = min(1.0, self.done / self.total) if self.total > 0 else 1.0
        elapsed = time.monotonic() - self.start
        filled = int(round(fraction * self.width))
        bar = '#' * filled + '-' * (self.width - filled)
        new = self.done - self.initial
        rate = new / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.done) / rate if rate > 0 else float('nan')
        return (f'{self.label} [{bar}] {self.done:.6g}/{self.total:.6g}{self.unit} '
                f'{100 * fraction:5.1f}%  {rate:.3g}{self.unit}/s, {elapsed:6.1f} s elapsed, '
                f'{left:6.1f} s left')

    def update(self, done: float, force: bool = False):
        """Set progress to ``done`` units; draw if due."""
        self.done = done
        now = time.monotonic()
        if self.tty:
            if force or now - self._last >= 0.1:
                self.stream.write('\r' + self.line())
                self.stream.flush()
                self._last = now
        elif force or now - self._last >= self.every:
            self.stream.write(self.line() + '\n')
            self.stream.flush()
            self._last = now

    def close(self):
        """Draw the final state and end the line."""
        self.update(self.done, force=True)
        if self.tty:
            self.stream.write('\n')
            self.stream.flush()
