"""Reading /proc without starting anything (quad_smc_nn/procs.py)."""

import os

from quad_smc_nn import procs


def test_the_fields_start_after_the_last_parenthesis_of_the_command_name():
    # A command name may hold spaces and parentheses (a thread named "dds.asyn 0 (x)").
    line = '4242 (odd (name) x) S 1 4242 4240 0 -1 4194560 5 0 0 0 7 3 0 0 20 0 1'
    for text in (line, line.encode()):
        fields = procs.stat_fields(text)
        assert fields[0] in ('S', b'S') and int(fields[1]) == 1 and int(fields[3]) == 4240
        assert int(fields[11]) + int(fields[12]) == 10


def test_this_process_is_read_as_itself():
    me = [p for p in procs.processes() if p.pid == os.getpid()]
    assert len(me) == 1
    assert (me[0].ppid, me[0].pgid, me[0].sid) == (os.getppid(), os.getpgid(0), os.getsid(0))
    assert procs.alive(os.getpid()) and procs.cpu_seconds(os.getpid()) > 0.0
    assert procs.stat(os.getpid(), os.getpid())[0] in 'RSD'  # the main thread


def test_a_process_that_is_gone_is_not_alive():
    assert not procs.alive(2 ** 22 + 1)  # above the kernel's pid_max limit
