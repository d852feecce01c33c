"""
Campaigns of many offline flights: chunks, a resumable result store, engines.

A campaign flies a list of scenarios with a *work* function that takes one chunk
(a list of scenarios that may share a batch of the array core) and whether to fly
it as a batch, and returns one small result (a dict of numbers) per scenario.
Worlds whose group of the whole campaign is smaller than ``min_batch`` fly one by
one (floats beat numpy there); the others fly in batches, whose results do not
depend on the batch's size or company, so a resumed campaign equals an
uninterrupted one bit for bit. :func:`plan` cuts the flights
into chunks: worlds that can share a batch (same sim parameters, same controller
class of the registry) together, sorted so that worlds which exercise the same
parts of the plant (wind, gusts, payload, noise) sit in the same chunk.

:class:`Store` writes each chunk's results as it completes (one JSON line per
flight) beside a manifest keyed by a hash of every scenario; run again with the
same flights, a campaign flies only the missing ones; with other flights it is
refused with one line. The engines: ``local`` (a process pool on this machine)
and ``ray`` (Ray tasks on a local instance or on a cluster at ``address``).
"""

import ctypes
import fcntl
import hashlib
import json
import os
import socket
import sys
import time
from typing import Any, Callable, Dict, Iterator, List, Mapping, Optional, Sequence, Tuple

from quad_smc_nn.analysis.campaign_plan import (  # noqa: F401 (re-exported: the plan)
    batch_key, batched_groups, CampaignError, chunk_size, CHUNKS_PER_WORKER, feature_key,
    MAX_CHUNK, MIN_CHUNK, plan, unbatched_line)
from quad_smc_nn.core.scenario import Scenario
from quad_smc_nn.progress import Progress

ENGINES = ('local', 'ray')
STORE_FORMAT = 1
RESULTS, MANIFEST, LOCK = 'results.jsonl', 'manifest.json', 'lock'
# Ray kept local and quiet unless told otherwise (no usage reports, no dashboard).
RAY_ENV = {'RAY_USAGE_STATS_ENABLED': '0'}

Work = Callable[[List[Scenario], bool], List[Dict[str, Any]]]


def campaign_key(scenarios: Sequence[Scenario]) -> str:
    """Return a hash of every scenario (names and parameters), in order."""
    h = hashlib.sha256(f'format {STORE_FORMAT}\n'.encode())
    for s in scenarios:
        h.update(json.dumps(s.as_dict(), sort_keys=True, default=str).encode())
        h.update(b'\n')
    return h.hexdigest()


def _differences(stored: Mapping[str, Any], given: Mapping[str, Any]) -> List[str]:
    keys = list(dict.fromkeys([*given, *stored]))
    return [f'{k} {given.get(k)!r} here, {stored.get(k)!r} there' for k in keys
            if stored.get(k) != given.get(k)]


class Store:
    """
    The results of one campaign in a folder, appended chunk by chunk.

    ``manifest.json`` holds the campaign's key, its flight count and the arguments
    that made it (for the one-line refusal); ``results.jsonl`` one line per flight
    ``{"i": index, "name": ..., "result": ...}``. A line cut short by a kill is
    ignored (that flight is flown again). One run at a time: a second one on the same
    folder is refused (an exclusive ``flock`` on ``lock``, released when a run ends).
    """

    def __init__(self, folder: str, scenarios: Sequence[Scenario],
                 arguments: Optional[Mapping[str, Any]] = None):
        self.folder = folder
        self.names = [s.name for s in scenarios]
        self.key = campaign_key(scenarios)
        self.arguments = dict(arguments or {})
        self.done: Dict[int, Dict[str, Any]] = {}
        self._file = self._lock = None

    @property
    def manifest_path(self) -> str:
        """Return the manifest's path."""
        return os.path.join(self.folder, MANIFEST)

    @property
    def results_path(self) -> str:
        """Return the results file's path."""
        return os.path.join(self.folder, RESULTS)

    def check(self) -> None:
        """Raise CampaignError when the folder holds another campaign; change nothing."""
        if not os.path.exists(self.manifest_path):
            return
        try:
            with open(self.manifest_path) as f:
                manifest = json.load(f)
        except (OSError, ValueError) as err:
            raise CampaignError(f'{self.manifest_path} is unreadable ({err}); give another '
                                '--out or remove it') from None
        if manifest.get('key') == self.key:
            return
        diff = _differences(manifest.get('arguments', {}), self.arguments)
        what = '; '.join(diff) if diff else (
            f'{len(self.names)} flights here, {manifest.get("flights")} there, or other '
            'scenarios (the code or a scenario file changed)')
        raise CampaignError(f'{self.folder} holds another campaign ({what}): give another '
                            '--out, or remove it to start again')

    def load(self) -> Dict[int, Dict[str, Any]]:
        """Check, create or load the store; return the results already there by index."""
        self.check()
        os.makedirs(self.folder, exist_ok=True)
        if not os.path.exists(self.manifest_path):
            tmp = self.manifest_path + '.tmp'
            with open(tmp, 'w') as f:
                json.dump({'format': STORE_FORMAT, 'key': self.key, 'flights': len(self.names),
                           'arguments': self.arguments}, f, indent=1, default=str)
            os.replace(tmp, self.manifest_path)
        self._lock = open(os.path.join(self.folder, LOCK), 'a+')
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock.close()
            self._lock = None
            raise CampaignError(f'{self.folder} is in use by another run of this campaign: '
                                'wait for it, or stop it first') from None
        self.done = dict(self._load())
        self._file = open(self.results_path, 'a')
        return self.done

    def _load(self) -> Iterator[Tuple[int, Dict[str, Any]]]:
        if not os.path.exists(self.results_path):
            return
        with open(self.results_path) as f:
            for line in f:
                if not line.endswith('\n'):
                    break  # the last line of a killed run
                record = json.loads(line)
                i = record['i']
                if 0 <= i < len(self.names) and record['name'] == self.names[i]:
                    yield i, record['result']

    def add(self, indices: Sequence[int], results: Sequence[Dict[str, Any]]) -> None:
        """Append one chunk's results and make them durable."""
        lines = ''.join(json.dumps({'i': i, 'name': self.names[i], 'result': r}) + '\n'
                        for i, r in zip(indices, results))
        self._file.write(lines)
        self._file.flush()
        os.fsync(self._file.fileno())
        self.done.update(zip(indices, results))

    def close(self) -> None:
        """Close the results file."""
        if self._file is not None:
            self._file.close()
            self._file = None
        if self._lock is not None:
            self._lock.close()  # releases the flock
            self._lock = None


Job = Tuple[int, List[Scenario], bool]  # (number, scenarios, as a batch)
# glibc's mallopt parameters, and what a worker sets them to.
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3
_KEEP = ((_M_MMAP_THRESHOLD, 32 << 20), (_M_TRIM_THRESHOLD, (1 << 31) - 1),
         (_M_TOP_PAD, 64 << 20))


def keep_memory() -> bool:
    """
    Keep freed memory in this process (glibc malloc; elsewhere nothing changes).

    A chunk's numpy temporaries (arrays over its worlds, above glibc's default mmap
    threshold of 128 kB) are then reused from the heap instead of mapped and
    unmapped for every call, each time faulting fresh pages from the kernel: a
    1,500-world chunk took 469,040 page faults by default and 14,691 so (measured
    with ``/usr/bin/time``). Return whether the allocator took the settings.
    """
    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (AttributeError, OSError):
        return False
    return all(mallopt(param, value) == 1 for param, value in _KEEP)


def _call(job):
    work, number, scenarios, batched = job
    keep_memory()
    cpu = time.process_time()
    results = work(scenarios, batched)
    return number, results, time.process_time() - cpu


def _local(work: Work, jobs: List[Job], processes: int, stops=None):
    """
    Yield (job number, results, CPU s) as the pool finishes them.

    Inline with one process and no ``stops``; with a StopRule the pool is used even for
    one process, so that a stop asked while a chunk flies (it may take a minute) is
    honoured at once: the workers are killed, the chunk in hand lost, the finished ones
    kept, and StopRequested raised. A ProcessPoolExecutor, not a multiprocessing Pool:
    a Pool's idle worker holds its task queue's lock while it waits, and Pool.terminate()
    after that worker was killed waited for the lock forever (the stop hunt's find).
    """
    if stops is None and (processes == 1 or len(jobs) == 1):
        for job in jobs:
            yield _call((work, *job))
        return
    from concurrent.futures import FIRST_COMPLETED, wait
    from quad_smc_nn import workers
    pool = workers.pool(min(processes, len(jobs)), workers.leave_signals_to_parent)
    try:
        pending = {pool.submit(_call, (work, *job)) for job in jobs}
        while pending:
            done, pending = wait(pending, timeout=0.2, return_when=FIRST_COMPLETED)
            for future in done:
                yield future.result()
            if stops is not None:
                stops.check()
    except BaseException:
        workers.stop_pool(pool, hurry=lambda: True)  # a chunk in hand is lost; the finished kept
        raise
    pool.shutdown()


def connect_ray(address: Optional[str] = None, cpus: Optional[int] = None, stops=None):
    """
    Return the ``ray`` module, connected: to ``address`` (or RAY_ADDRESS), else local.

    A local instance (quad_smc_nn/analysis/ray_head.py) gets ``cpus`` CPUs, no dashboard
    and loopback only. A stop asked of ``stops`` meanwhile raises StopRequested.
    """
    for key, value in RAY_ENV.items():
        os.environ.setdefault(key, value)
    try:
        import ray
    except ImportError:
        raise CampaignError('--engine ray needs Ray: ./setup.sh installs it (requirements-dev'
                            '.txt), or pip install -e .[ray]') from None
    if ray.is_initialized():
        return ray
    address = address or os.environ.get('RAY_ADDRESS') or None
    options: Dict[str, Any] = {}
    if address:
        host = _reachable(address)
        if host in ('127.0.0.1', 'localhost'):
            options['_node_ip_address'] = '127.0.0.1'  # a cluster on this machine: loopback
    from quad_smc_nn.analysis.ray_head import disconnect_at_exit, init_driver, LocalHead
    try:
        head = None if address else LocalHead(cpus, {
            k: v for k, v in os.environ.items() if k != 'RAY_ADDRESS'}, stops)
        if head is not None:
            address, options['_node_ip_address'] = head.address, '127.0.0.1'
        try:
            init_driver(ray, address, options)  # the command's signals kept (it says how)
        except BaseException:
            if head is not None:
                head.stop()
            raise
        disconnect_at_exit(ray, head)
        if stops is not None:
            stops.check()  # (a signal during ray.init was recorded)
    except (ConnectionError, RuntimeError, ValueError) as err:
        where = address or 'a local instance'
        raise CampaignError(f'Ray: cannot connect to {where}: {str(err).splitlines()[0]}'
                            ) from None
    return ray


def _reachable(address: str) -> Optional[str]:
    """Return the host of a HOST:PORT address that accepts connections; raise CampaignError."""
    host, _, port = address.rpartition(':')
    if '://' in address or not port.isdigit():
        return None  # 'auto', ray://...: left to Ray
    try:
        socket.create_connection((host, int(port)), timeout=5.0).close()
    except OSError as err:
        raise CampaignError(f'Ray: nothing answers at {address} ({err.strerror or err}): start '
                            'a head there (ray start --head --port PORT) or fix --address'
                            ) from None
    return host


def _ray_call(work, number, scenarios, batched):
    import ray
    return (*_call((work, number, scenarios, batched)),
            ray.get_runtime_context().get_node_id())


def _ray(work: Work, jobs: List[Job], address: Optional[str],
         cpus: Optional[int], nodes: Optional[set] = None, stops=None):
    """Yield (job number, results, CPU s) as Ray tasks finish; record the nodes that ran them."""
    ray = connect_ray(address, cpus, stops)
    remote = ray.remote(num_cpus=1, max_retries=2)(_ray_call)
    pending = [remote.remote(work, *job) for job in jobs]
    try:
        while pending:
            ready, pending = ray.wait(pending, num_returns=1, timeout=0.2)
            if stops is not None:
                stops.check()
            if not ready:
                continue
            number, results, cpu, node = ray.get(ready[0])
            if nodes is not None:
                nodes.add(node)
            yield number, results, cpu
    finally:
        for ref in pending:
            try:
                ray.cancel(ref, force=True)
            except Exception:  # noqa: B902 (a cluster's processes may have ended meanwhile)
                pass


def workers(engine: str, jobs: int, address: Optional[str] = None) -> int:
    """Return how many chunks run at once: ``jobs`` locally, the cluster's CPUs on Ray."""
    if engine == 'ray':
        ray = connect_ray(address, jobs)
        return max(1, int(ray.cluster_resources().get('CPU', 1)))
    return jobs


def run(scenarios: Sequence[Scenario], work: Work, jobs: int = 2,
        chunk: Optional[int] = None, engine: str = 'local', address: Optional[str] = None,
        store: Optional[Store] = None, progress: Optional[str] = 'campaign',
        nodes: Optional[set] = None, min_batch: int = 1,
        stats: Optional[Dict[str, float]] = None, stops=None) -> List[Dict[str, Any]]:
    """
    Fly every scenario with ``work``, chunk by chunk; return the results in order.

    With a ``store`` the results already there are reused and each finished chunk is
    appended to it. ``progress`` is the bar's label (None: no bar). On Ray,
    ``nodes`` collects the IDs of the nodes that ran a chunk; ``stats`` gets the
    chunks flown and the CPU seconds their work took in the workers ('chunks', 'cpu_s').
    ``stops`` (a StopRule): a stop asked meanwhile raises StopRequested once what has
    finished is stored (the same call flies the rest).
    """
    stats = {} if stats is None else stats
    stats.update(chunks=0, cpu_s=0.0)
    if engine not in ENGINES:
        raise CampaignError(f'unknown engine {engine!r}: choose one of {", ".join(ENGINES)}')
    if jobs < 1:
        raise CampaignError(f'jobs must be at least 1, got {jobs}')
    if store is not None:
        store.check()
    if engine == 'ray':
        connect_ray(address, jobs)  # before the store is created: a bad address changes nothing
    done: Dict[int, Dict[str, Any]] = store.load() if store is not None else {}
    try:
        missing = [i for i in range(len(scenarios)) if i not in done]
        bar = Progress(len(scenarios), progress, ' flights', initial=len(done)) if (
            progress) else None
        if missing:
            count = workers(engine, jobs, address)
            chunks = plan(scenarios, missing, chunk or chunk_size(len(missing), count), count)
            batched = batched_groups(scenarios, min_batch)
            line = unbatched_line([scenarios[i] for i in missing])
            if line:
                print(line, file=sys.stderr, flush=True)
            jobs_list = [(n, [scenarios[i] for i in c], batch_key(scenarios[c[0]]) in batched)
                         for n, c in enumerate(chunks)]
            finished = (_local(work, jobs_list, count, stops) if engine == 'local'
                        else _ray(work, jobs_list, address, jobs, nodes, stops))
            for number, results, cpu in finished:
                stats['chunks'] += 1
                stats['cpu_s'] += cpu
                if store is not None:
                    store.add(chunks[number], results)
                else:
                    done.update(zip(chunks[number], results))
                if bar:
                    bar.update(len(done))
        if bar:
            bar.close()
    finally:
        if store is not None:
            store.close()
    return [done[i] for i in range(len(scenarios))]
