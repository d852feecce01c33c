"""
The local Ray instance of a command that was given no cluster: a head in a session of its own.

``ray.init(address='local')`` starts Ray's processes (GCS, raylet, agents) in the
command's process group, so a group's SIGTERM (a CI job's timeout, ``systemctl stop``)
reached them too: they died under the command, which then waited for them, 9 s after a
campaign's stop line and 30 s during ``ray.init``, and two of Ray's agents were left
running. Here ``ray start --head --block`` runs in a session of its own under a small
keeper (this module's ``main``), and the command connects to it as to any cluster. The
keeper holds the reading end of a pipe whose writing end only the command holds: when the
command closes it (its stop) or dies (killed, even by SIGKILL), the keeper kills every
process of its session (Ray's agents outlived their raylet's SIGKILL by 30 s and more;
its workers run in groups of their own), then exits. The results are the driver's, kept
already.
"""

import atexit
import logging
import os
import select
import signal
import socket
import subprocess
import sys
import tempfile
import time
from typing import List, Optional

from quad_smc_nn import procs

START_TIMEOUT = 120.0  # s: the head's GCS answering (3.3 s here with the connection)
OWNER = 'QUAD_RAY_HEAD_OF'  # in the environment of the head's processes: the command's pid
TOKEN = os.path.join('~', '.ray', 'auth_token')  # Ray's default token file


def ensure_auth_token(env: dict) -> None:
    """
    Create Ray's authentication token unless there is one (``ray get-auth-token --generate``).

    Ray 2.61 authenticates every client with a token; ``ray.init()`` creates it when it
    starts Ray itself, but ``ray start --head`` refuses to start without one ("Token
    authentication is enabled but no authentication token was found"), so on a machine
    where Ray never ran the local head failed. A token given by ``RAY_AUTH_TOKEN`` or
    ``RAY_AUTH_TOKEN_PATH``, or auth turned off (``RAY_AUTH_MODE=disabled``), is left as it is.
    """
    if (env.get('RAY_AUTH_MODE') == 'disabled' or env.get('RAY_AUTH_TOKEN')
            or env.get('RAY_AUTH_TOKEN_PATH')
            or os.path.exists(os.path.expanduser(TOKEN))):
        return
    subprocess.run([sys.executable, '-m', 'ray.scripts.scripts', 'get-auth-token', '--generate'],
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL,
                   env=env, timeout=START_TIMEOUT, check=False)


def free_port() -> int:
    """Return a TCP port free on 127.0.0.1 now."""
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


class LocalHead:
    """``ray start --head --block`` on 127.0.0.1 in its own session, stopped by :meth:`stop`."""

    def __init__(self, cpus: Optional[int], env: dict, stops=None):
        ensure_auth_token(env)
        self.port = free_port()
        self.address = f'127.0.0.1:{self.port}'
        ray_start = ['start', '--head', '--port', str(self.port), '--node-ip-address',
                     '127.0.0.1', '--include-dashboard=false', '--disable-usage-stats',
                     '--block'] + (['--num-cpus', str(cpus)] if cpus else [])
        descriptor, self.log = tempfile.mkstemp(prefix='quad_smc_nn_ray_head_', suffix='.log')
        watched, self._lifeline = os.pipe()  # (both ends kept from every other child)
        try:
            with os.fdopen(descriptor, 'wb') as stream:
                self.process = subprocess.Popen(
                    [sys.executable, '-m', __name__, str(watched), *ray_start], stdout=stream,
                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, pass_fds=(watched,),
                    env={**env, OWNER: str(os.getpid())}, start_new_session=True)
        finally:
            os.close(watched)
        try:
            self._wait_for_gcs(stops)
        except BaseException:
            self.stop()
            raise

    def _wait_for_gcs(self, stops) -> None:
        deadline = time.monotonic() + START_TIMEOUT
        while True:
            if stops is not None:
                stops.check()
            if self.process.poll() is not None:
                raise RuntimeError(f'the local Ray head ended (exit {self.process.returncode}): '
                                   f'{self._last_line()}')
            try:
                socket.create_connection(('127.0.0.1', self.port), timeout=1.0).close()
                return
            except OSError:
                if time.monotonic() > deadline:
                    raise RuntimeError(f'the local Ray head did not answer in {START_TIMEOUT:g} s'
                                       f': {self._last_line()}') from None
                time.sleep(0.05)

    def _last_line(self) -> str:
        try:
            with open(self.log, errors='replace') as stream:
                lines = [x.strip() for x in stream if x.strip()]
        except OSError:
            return self.log
        return lines[-1] if lines else self.log

    def stop(self) -> None:
        """Kill the head and what it started (the keeper kills its session), drop its log."""
        if self._lifeline is not None:
            os.close(self._lifeline)  # the keeper kills its session and exits
            self._lifeline = None
        try:
            self.process.wait(timeout=10.0)
        except subprocess.TimeoutExpired:
            os.killpg(self.process.pid, signal.SIGKILL)
            self.process.wait()
        try:
            os.unlink(self.log)
        except OSError:
            pass


def init_driver(ray, address: str, options: dict) -> None:
    """
    Connect this command to the Ray cluster at ``address`` as its driver, its signals kept.

    Ray's core worker installs a C++ failure handler for SIGTERM among its crash signals:
    a SIGTERM in its reach (during ``ray.init``, to a thread started before it) was logged
    "SIGTERM received" and aborted the command after its stop line (exit -6). The driver
    goes without it, by Ray's own switch (``RAY_DISABLE_FAILURE_SIGNAL_HANDLER``, made for
    drivers whose runtime has signal handlers of its own, as the JVM), and ``ray.init``
    runs aside (:func:`quad_smc_nn.protocols.stops.aside`): it leaves the command's
    handlers and starts its threads with both signals blocked. Its warning that it set no
    SIGTERM handler there is the point, so it is not shown.
    """
    from ray._private import ray_constants
    from quad_smc_nn.protocols.stops import aside
    ray_constants.RAY_DISABLE_FAILURE_SIGNAL_HANDLER = True  # (read at each core worker's start)
    worker_log = logging.getLogger('ray._private.worker')
    worker_log.addFilter(_no_handler_warning)
    try:
        aside(ray.init, address=address, log_to_driver=False, logging_level='WARNING', **options)
    finally:
        worker_log.removeFilter(_no_handler_warning)


def _no_handler_warning(record: logging.LogRecord) -> bool:
    return 'SIGTERM handler is not set' not in record.getMessage()


def disconnect_at_exit(ray, head: Optional[LocalHead] = None) -> None:
    """
    At exit, before Ray's own exit handler: disconnect ``ray``, then stop ``head``.

    Disconnected so, in the command's own time, ``ray.shutdown()`` took 0.28 s; left to
    Ray's exit handler, the driver's shutdown took about 6 s against a head of its own
    (a 125-flight campaign, 2026-12-21). The command's SIGINT and SIGTERM dispositions
    are put back afterwards: after the shutdown a third SIGTERM of the hunt ended a
    stopped study by the signal's default (exit -15, after its stop line).
    """
    atexit.register(_disconnect, ray, head)  # (atexit runs the later ones first)


def _disconnect(ray, head: Optional[LocalHead]) -> None:
    kept = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        if ray.is_initialized():
            ray.shutdown()
    finally:
        for signum, handler in kept.items():
            if handler is not None:
                signal.signal(signum, handler)
        if head is not None:
            head.stop()


def session_members(session: int) -> List[int]:
    """Return the pids of the live processes of ``session`` (from /proc)."""
    return [p.pid for p in procs.processes() if p.sid == session]


def main(argv: Optional[List[str]] = None) -> int:
    """Keep ``ray ARGS`` until the command's pipe closes; then kill this session; exit."""
    argv = sys.argv[1:] if argv is None else argv
    watched, ray_args = int(argv[0]), argv[1:]
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, signal.SIG_IGN)  # the command decides, by its pipe
    head = subprocess.Popen([sys.executable, '-m', 'ray.scripts.scripts', *ray_args])
    while head.poll() is None and not select.select([watched], [], [], 0.2)[0]:
        pass
    me = os.getpid()
    for pid in session_members(os.getsid(0)):
        if pid != me:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
    return head.wait() if head.returncode is not None else 0


if __name__ == '__main__':
    sys.exit(main())
