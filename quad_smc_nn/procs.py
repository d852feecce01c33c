"""
The live processes of this machine, from /proc.

For the tests and benchmarks that find a graph's node processes (by command line,
domain or process group) and read their state.
"""

import os
from typing import Dict, Iterator, List, NamedTuple


class Process(NamedTuple):
    """One live process: pid, command line, parent, group, session; its environment on demand."""

    pid: int
    argv: List[str]
    pgid: int
    ppid: int = 0
    sid: int = 0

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


def stat_fields(text) -> list:
    """
    Return the fields of a ``/proc/<pid>/stat`` line (str or bytes) after the command name.

    Field 0 is the state (``R``, ``S``, ``Z``...), 1 the parent, 2 the group, 3 the
    session, 11 and 12 the user and system CPU ticks, 37 and 38 the real-time priority
    and the policy (proc(5), counted from the state). The command name is in parentheses
    and may hold spaces and parentheses itself: the fields start after the last one.
    """
    return text.rsplit(b')' if isinstance(text, bytes) else ')', 1)[1].split()


def stat(pid: int, thread: int = 0) -> list:
    """Return :func:`stat_fields` of a process (or one of its threads); OSError if gone."""
    path = f'/proc/{pid}/task/{thread}/stat' if thread else f'/proc/{pid}/stat'
    with open(path) as stream:
        return stat_fields(stream.read())


def alive(pid: int) -> bool:
    """Return whether process ``pid`` runs (neither gone nor a zombie)."""
    try:
        return stat(pid)[0] not in ('Z', 'X')
    except (OSError, IndexError):
        return False


def cpu_seconds(pid: int) -> float:
    """Return a process's user + system CPU time (s) from /proc/<pid>/stat."""
    fields = stat(pid)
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
            fields = stat(int(entry))
        except (OSError, IndexError):
            continue
        if fields[0] not in ('Z', 'X'):
            yield Process(int(entry), argv, int(fields[2]), int(fields[1]), int(fields[3]))
