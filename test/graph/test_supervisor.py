"""The orchestrator's process supervision, on plain Python children (no ROS)."""

import os
import signal
import sys
import time

import pytest
from quad_smc_nn.supervisor import LaunchError, Supervisor

# A child that writes a marker when it gets SIGINT, then exits 0 (like a ROS node).
POLITE = """
import signal, sys, time
def stop(*_):
    open(sys.argv[1], 'w').write('sigint')
    sys.exit(0)
signal.signal(signal.SIGINT, stop)
print('ready', flush=True)
while True:
    time.sleep(0.05)
"""
# A child that ignores SIGINT and SIGTERM.
STUBBORN = """
import signal, time
signal.signal(signal.SIGINT, signal.SIG_IGN)
signal.signal(signal.SIGTERM, signal.SIG_IGN)
while True:
    time.sleep(0.05)
"""
CRASHING = 'import sys; sys.stderr.write("first\\nboom: bad thing\\n"); sys.exit(3)'


def wait_for(condition, timeout=10.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.02)
    return False


def alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is not alive either.
    with open(f'/proc/{pid}/stat') as f:
        return f.read().split(')')[-1].split()[0] != 'Z'


@pytest.fixture
def supervisor(tmp_path):
    sup = Supervisor(dict(os.environ), str(tmp_path / 'logs'))
    yield sup
    sup.stop(grace=0.5, term_grace=0.5)


def test_missing_executable_is_a_launch_error(supervisor):
    with pytest.raises(LaunchError, match='no_such_program_xyz'):
        supervisor.start('ghost', ['no_such_program_xyz'])


def test_dead_child_is_named_with_its_last_stderr_lines(supervisor):
    child = supervisor.start('crasher', [sys.executable, '-c', CRASHING])
    assert wait_for(lambda: supervisor.dead() == [child])
    child.wait(5.0)
    assert wait_for(lambda: len(child.tail) == 2)
    text = child.describe()
    assert 'crasher' in text and 'exited with code 3' in text and 'boom: bad thing' in text


def test_stop_sends_sigint_in_order_then_escalates(supervisor, tmp_path):
    markers = [tmp_path / f'm{i}' for i in range(2)]
    first = supervisor.start('first', [sys.executable, '-c', POLITE, str(markers[0])])
    second = supervisor.start('second', [sys.executable, '-c', POLITE, str(markers[1])])
    stubborn = supervisor.start('stubborn', [sys.executable, '-c', STUBBORN])
    assert wait_for(lambda: b'ready' in open(first.log_path, 'rb').read()
                    and b'ready' in open(second.log_path, 'rb').read())
    codes = supervisor.stop(order=['second', 'first'], grace=2.0, term_grace=0.5)
    assert codes['first'] == 0 and codes['second'] == 0
    assert codes['stubborn'] == -signal.SIGKILL
    assert all(m.read_text() == 'sigint' for m in markers)
    assert markers[1].stat().st_mtime <= markers[0].stat().st_mtime
    assert not any(alive(c.pid) for c in (first, second, stubborn))


def test_grandchildren_are_stopped_with_their_parent(supervisor, tmp_path):
    pid_file = tmp_path / 'grandchild.pid'
    script = (f'import subprocess, sys, time\n'
              f'p = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])\n'
              f'open({str(pid_file)!r}, "w").write(str(p.pid))\n'
              f'time.sleep(60)\n')
    supervisor.start('parent', [sys.executable, '-c', script])
    assert wait_for(lambda: pid_file.exists() and pid_file.read_text())
    grandchild = int(pid_file.read_text())
    supervisor.stop(grace=1.0, term_grace=0.5)
    assert wait_for(lambda: not alive(grandchild), timeout=5.0)


def test_a_name_starts_once(supervisor):
    supervisor.start('one', [sys.executable, '-c', 'import time; time.sleep(5)'])
    with pytest.raises(LaunchError, match='already'):
        supervisor.start('one', [sys.executable, '-c', 'pass'])
