"""
Graph flights as Ray tasks: one flight per task, on one worker machine.

Each task claims a ``ROS_DOMAIN_ID`` no other flight on its machine holds (an
exclusive lock on ``/tmp/quad_smc_nn-domains/<id>.lock``, released when the
task ends, even by a crash), keeps DDS on loopback
(``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``), flies the scenario through the
graph with :class:`bringup_scripts.orchestrator.Run` in a scratch folder and
sends the folder (bag, logs, parameters) back as a tar archive, which the
driver unpacks into its own output folder.
"""

import fcntl
import io
import os
import shutil
import socket
import tarfile
import tempfile
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

from bringup_scripts.orchestrator import Run, RunError
from quad_smc_nn.analysis.campaign import connect_ray
from quad_smc_nn.core.scenario import Scenario

LOCK_DIR = os.path.join(tempfile.gettempdir(), 'quad_smc_nn-domains')
DOMAINS = (1, 101)


def domain_range(spec: Optional[str] = None) -> Tuple[int, int]:
    """Return the (first, last) domains a task may claim: 'a-b' (QUAD_TEST_DOMAINS), else 1-101."""
    spec = os.environ.get('QUAD_TEST_DOMAINS', '') if spec is None else spec
    if not spec:
        return DOMAINS
    first, _, last = spec.partition('-')
    return int(first), int(last or first)


class DomainClaim:
    """
    An exclusive lock on one domain ID of this machine, held until :meth:`release`.

    Never one in ``exclude``, nor (``skip_own``) the process's own ROS_DOMAIN_ID.
    """

    def __init__(self, first: int, last: int, lock_dir: str = LOCK_DIR, exclude=(),
                 skip_own: bool = True):
        os.makedirs(lock_dir, exist_ok=True)
        taken = {str(d) for d in exclude} | (
            {os.environ.get('ROS_DOMAIN_ID', '')} if skip_own else set())
        for domain in range(first, last + 1):
            if str(domain) in taken:
                continue
            f = open(os.path.join(lock_dir, f'{domain}.lock'), 'w')
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                f.close()
                continue
            self.domain, self._file = domain, f
            return
        raise RunError(f'every ROS_DOMAIN_ID in {first}-{last} is taken on {socket.gethostname()}')

    def release(self):
        """Give the domain back."""
        fcntl.flock(self._file, fcntl.LOCK_UN)
        self._file.close()


def _archive(folder: str) -> bytes:
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode='w:gz', compresslevel=1) as tar:
        tar.add(folder, arcname='.')
    return buffer.getvalue()


def graph_task(scenario: Scenario, time_mode: str = 'lockstep', realtime_priority: int = 0,
               domains: Tuple[int, int] = DOMAINS) -> Dict:
    """Ray task: fly ``scenario`` through the graph here; return the result and the folder."""
    import ray
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    claim = DomainClaim(*domains)
    scratch = tempfile.mkdtemp(prefix='quad_graph_task-')
    try:
        out = os.path.join(scratch, 'run')
        try:
            result = Run(scenario, out, time_mode=time_mode, domain=claim.domain, progress=False,
                         realtime_priority=realtime_priority).execute()
            error = None
        except RunError as err:
            result, error = None, str(err)
        return {'result': result, 'error': error, 'archive': _archive(out),
                'node': ray.get_runtime_context().get_node_id(),
                'host': socket.gethostname(), 'domain': claim.domain, 'scratch': out}
    finally:
        claim.release()
        shutil.rmtree(scratch, ignore_errors=True)


def _localize(value, scratch: str, out_dir: str):
    """Replace the worker's scratch folder by the driver's in the paths of a result."""
    if isinstance(value, str):
        return value.replace(scratch, out_dir) if value.startswith(scratch) else value
    if isinstance(value, dict):
        return {k: _localize(v, scratch, out_dir) for k, v in value.items()}
    return value


def unpack(reply: Dict, out_dir: str) -> Dict:
    """Unpack a task's folder into ``out_dir``; return its result with local paths."""
    if os.path.exists(os.path.join(out_dir, 'bag')):
        raise RunError(f'{out_dir}/bag exists: choose another --out')
    os.makedirs(out_dir, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(reply['archive']), mode='r:gz') as tar:
        tar.extractall(out_dir, filter='data')
    if reply['error']:
        raise RunError(f'{reply["error"]} (on {reply["host"]}, domain {reply["domain"]}; '
                       f'its folder is in {out_dir})'.replace(reply['scratch'], out_dir))
    result = _localize(reply['result'], reply['scratch'], out_dir)
    result.update(node=reply['node'], host=reply['host'], domain=reply['domain'])
    return result


def fly_graph(flights: Sequence[Tuple[Scenario, str]], address: Optional[str] = None,
              time_mode: str = 'lockstep', realtime_priority: int = 0,
              cpus: Optional[int] = None, stops=None) -> Iterator[Tuple[int, Dict]]:
    """
    Fly each (scenario, output folder) as one Ray task; yield (index, result) as they end.

    The tasks run in parallel as far as the cluster's CPUs allow (one CPU each). A stop
    asked of ``stops`` (the command's StopRule) cancels the tasks not done (Ray's cancel
    reaches a running one as SIGINT: its Run stops its graph in order) and raises
    StopRequested; the flights that ended before are yielded.
    """
    ray = connect_ray(address, cpus, stops)
    task = ray.remote(num_cpus=1, max_retries=0)(graph_task)
    domains = domain_range()
    pending: Dict = {task.remote(s, time_mode, realtime_priority, domains): i
                     for i, (s, _) in enumerate(flights)}
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.2)
            if stops is not None:
                stops.check()
            if not ready:
                continue
            i = pending.pop(ready[0])
            try:
                reply = ray.get(ready[0])
            except ray.exceptions.RayError as err:
                raise RunError(f'{flights[i][0].name}: the Ray task failed: '
                               f'{str(err).splitlines()[0]}') from None
            yield i, unpack(reply, flights[i][1])
    finally:
        for ref in pending:
            ray.cancel(ref, force=stops is None or stops.hurried)


def nodes_of(results: List[Dict]) -> List[str]:
    """Return the distinct Ray nodes that flew these results."""
    return sorted({r['node'] for r in results})
