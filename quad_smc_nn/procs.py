"""
The live processes of this machine, from /proc.

For the tests and benchmarks that find a graph's node processes (by command line,
domain or process group) and read their state.
"""

import os
from typing import Dict, Iterator, List, NamedTuple


class Process(NamedTuple):
    """One live process: pid, command line, process group, and its environment on demand."""

    pid: int
    argv: List[str]
    pgid: int

    def environ(self) -> List[str]:
        """Return its environment as ``NAME=value`` strings ([] once it has exited)."""
        try:
            with open(f'/proc/{self.pid}/environ', 'rb') as f:
                return f.read().decode(errors='replace').split('\0')
        except OSError:
            return []

    def runs(self, executable: str) -> bool:
        """Whether its command line runs ``executable`` (by base name)."""
        return any(os.path.basename(arg) == executable for arg in self.argv)


def cpu_seconds(pid: int) -> float:
    """Return a process's user + system CPU time (s) from /proc/<pid>/stat."""
    with open(f'/proc/{pid}/stat') as stream:
        fields = stream.read().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def thread_files(pid: int, name: str) -> Dict[int, bytes]:
    """
    Return {tid: the bytes of /proc/<pid>/task/<tid>/<name>} of a process's threads.

    Threads that end meanwhile are left out; empty once the process has ended.
    """
    found = {}
    try:
        tids = os.listdir(f'/proc/{pid}/task')
    except OSError:
        return found
    for tid in tids:
        try:
            with open(f'/proc/{pid}/task/{tid}/{name}', 'rb') as stream:
                found[int(tid)] = stream.read()
        except OSError:
            continue
    return found


def processes() -> Iterator[Process]:
    """Yield every live process (zombies and processes that vanish meanwhile are left out)."""
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/cmdline', 'rb') as f:
                argv = f.read().decode(errors='replace').split('\0')
            with open(f'/proc/{entry}/stat') as f:
                fields = f.read().rsplit(')', 1)[1].split()
        except OSError:
            continue
        if fields[0] != 'Z':
            yield Process(int(entry), argv, int(fields[2]))
