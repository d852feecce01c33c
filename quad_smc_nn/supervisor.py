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
from typing import Deque, Dict, List, Optional, Sequence


class LaunchError(RuntimeError):
    """A child could not be started (missing executable, bad environment)."""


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
        self.process = subprocess.Popen(
            self.argv, env=env, stdin=subprocess.DEVNULL, stdout=self._log,
            stderr=subprocess.PIPE, start_new_session=True)
        self.started = time.monotonic()
        self._reader = threading.Thread(target=self._read_stderr, daemon=True)
        self._reader.start()

    def _read_stderr(self):
        for raw in iter(self.process.stderr.readline, b''):
            self._log.write(raw)
            self._log.flush()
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

    def wait(self, timeout: float) -> Optional[int]:
        """Wait up to ``timeout`` s; return the exit code or None."""
        try:
            return self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            return None

    def close(self):
        """Wait for the stderr reader and close the log file."""
        self._reader.join(timeout=2.0)
        self._log.close()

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
             term_grace: float = 2.0) -> Dict[str, Optional[int]]:
        """
        Stop every child: SIGINT one by one in ``order``, then SIGTERM, then SIGKILL.

        An entry of ``order`` is a name or a tuple of names stopped together. Each
        entry gets ``grace`` seconds after its SIGINT before the next is signalled
        (so a recorder listed last still receives what the others send while they
        stop). Returns the exit codes by name.
        """
        steps = [(entry,) if isinstance(entry, str) else tuple(entry) for entry in order or []]
        listed = {name for step in steps for name in step}
        steps += [(n,) for n in self.children if n not in listed]
        for step in steps:
            children = [self.children[n] for n in step if n in self.children
                        and self.children[n].returncode() is None]
            for child in children:
                child.signal(signal.SIGINT)
            deadline = time.monotonic() + grace
            for child in children:
                child.wait(max(0.0, deadline - time.monotonic()))
        for sig, wait in ((signal.SIGTERM, term_grace), (signal.SIGKILL, 2.0)):
            alive = [c for c in self.children.values() if c.returncode() is None]
            for child in alive:
                child.signal(sig)
            for child in alive:
                child.wait(wait)
        for child in self.children.values():
            # Reap leftovers of the group too (a child's own children).
            child.signal(signal.SIGKILL)
            child.close()
        return {n: c.returncode() for n, c in self.children.items()}
