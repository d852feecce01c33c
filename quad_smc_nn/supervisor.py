"""
Child processes of the orchestrator: start, watch, stop in order, name the culprit.

No ROS here: a :class:`Supervisor` starts commands in their own process groups
with a given environment, keeps the last stderr lines of each, reports the
first child that died, and stops them all (SIGINT, then SIGTERM, then SIGKILL)
so that nothing is left behind.
"""

import collections
import os
import shutil
import signal
import subprocess
import threading
import time
from typing import Callable, Deque, Dict, List, Optional, Sequence


class LaunchError(RuntimeError):
    """A child could not be started (missing executable, bad environment)."""


# The children run in sessions of their own (a terminal's Ctrl-C, a group's SIGTERM reach
# the orchestrator only, which stops them in order). They get SIGTERM, which stops a node
# cleanly, should the orchestrator itself die (kill -9): util-linux's setpriv sets the
# parent-death signal and execs the node, which keeps it (preexec_fn would run Python in a
# child forked from a process with DDS threads).
SETPRIV = shutil.which('setpriv')


class Child:
    """One started process: its name, command, log file and the tail of its stderr."""

    def __init__(self, name: str, argv: Sequence[str], env: Dict[str, str], log_dir: str,
                 tail_lines: int = 20):
        self.name, self.argv = name, list(argv)
        executable = shutil.which(self.argv[0], path=env.get('PATH'))
        if executable is None:
            raise LaunchError(f'{name}: executable {self.argv[0]!r} not found')
        self.argv[0] = executable
        self.log_path = os.path.join(log_dir, f'{name}.log')
        self._log = open(self.log_path, 'wb')
        self.tail: Deque[str] = collections.deque(maxlen=tail_lines)
        self.log_error: Optional[OSError] = None  # the log file could not be written
        prefix = [SETPRIV, '--pdeathsig', 'TERM', '--'] if SETPRIV else []
        self.process = subprocess.Popen(
            prefix + self.argv, env=env, stdin=subprocess.DEVNULL, stdout=self._log,
            stderr=subprocess.PIPE, start_new_session=True)
        self.started = time.monotonic()
        self._reader = threading.Thread(target=self._read_stderr, daemon=True)
        self._reader.start()

    def _read_stderr(self):
        """
        Copy the child's stderr into its log, and keep its last lines.

        A log that cannot be written (a full disk) is given up, never the reading: a pipe
        left full would stop the child.
        """
        for raw in iter(self.process.stderr.readline, b''):
            if self.log_error is None:
                try:
                    self._log.write(raw)
                    self._log.flush()
                except OSError as error:
                    self.log_error = error
            self.tail.append(raw.decode(errors='replace').rstrip())
        self.process.stderr.close()

    @property
    def pid(self) -> int:
        """Process id."""
        return self.process.pid

    def returncode(self) -> Optional[int]:
        """Return the exit code, or None while it runs."""
        return self.process.poll()

    def signal(self, sig: int):
        """Send ``sig`` to the child's process group (it and anything it started)."""
        try:
            os.killpg(self.process.pid, sig)
        except ProcessLookupError:
            pass

    def wait(self, timeout: float, hurry: Callable[[], bool] = lambda: False) -> Optional[int]:
        """Wait up to ``timeout`` s (less once ``hurry()``); return the exit code or None."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                return self.process.wait(max(0.0, min(0.1, deadline - time.monotonic())))
            except subprocess.TimeoutExpired:
                if hurry() or time.monotonic() >= deadline:
                    return None

    def close(self):
        """Wait for the stderr reader and close the log file."""
        self._reader.join(timeout=2.0)
        try:
            self._log.close()
        except OSError as error:  # the last buffered bytes did not fit (a full disk)
            self.log_error = self.log_error or error

    def describe(self, lines: int = 5) -> str:
        """Return 'name exited with code N' and its last stderr lines, for a report."""
        code = self.returncode()
        if code is None:
            state = 'is still running'
        elif code < 0:
            state = f'was killed by {signal.Signals(-code).name}'
        else:
            state = f'exited with code {code}'
        tail = list(self.tail)[-lines:]
        text = f'{self.name} (pid {self.pid}) {state}'
        if tail:
            text += '; last stderr lines:\n' + '\n'.join(f'    {line}' for line in tail)
        return text


class Supervisor:
    """Starts children, reports the first that dies, stops them all in order."""

    def __init__(self, env: Dict[str, str], log_dir: str):
        self.env, self.log_dir = dict(env), log_dir
        os.makedirs(log_dir, exist_ok=True)
        self.children: Dict[str, Child] = {}

    def start(self, name: str, argv: Sequence[str]) -> Child:
        """Start ``argv`` as child ``name``."""
        if name in self.children:
            raise LaunchError(f'{name}: already started')
        child = Child(name, argv, self.env, self.log_dir)
        self.children[name] = child
        return child

    def dead(self) -> List[Child]:
        """Return the children that have exited, in the order they were started."""
        return [c for c in self.children.values() if c.returncode() is not None]

    def stop(self, order: Optional[Sequence[str]] = None, grace: float = 5.0,
             term_grace: float = 2.0,
             hurry: Callable[[], bool] = lambda: False) -> Dict[str, Optional[int]]:
        """
        Stop every child: SIGINT one by one in ``order``, then SIGTERM, then SIGKILL.

        An entry of ``order`` is a name or a tuple of names stopped together. Each
        entry gets ``grace`` seconds after its SIGINT before the next is signalled
        (so a recorder listed last still receives what the others send while they
        stop). Once ``hurry()`` is true (a second stop signal) nobody is waited for:
        what is left is killed. Returns the exit codes by name.
        """
        steps = [(entry,) if isinstance(entry, str) else tuple(entry) for entry in order or []]
        listed = {name for step in steps for name in step}
        steps += [(n,) for n in self.children if n not in listed]
        for step in steps:
            children = [self.children[n] for n in step if n in self.children
                        and self.children[n].returncode() is None]
            if hurry():
                break
            for child in children:
                child.signal(signal.SIGINT)
            deadline = time.monotonic() + grace
            for child in children:
                child.wait(max(0.0, deadline - time.monotonic()), hurry)
        for sig, wait in ((signal.SIGTERM, term_grace), (signal.SIGKILL, 2.0)):
            alive = [c for c in self.children.values() if c.returncode() is None]
            if hurry() and sig == signal.SIGTERM:
                continue
            for child in alive:
                child.signal(sig)
            for child in alive:
                child.wait(wait, hurry if sig == signal.SIGTERM else (lambda: False))
        for child in self.children.values():
            # Reap leftovers of the group too (a child's own children).
            child.signal(signal.SIGKILL)
            child.close()
        return {n: c.returncode() for n, c in self.children.items()}
