"""
Helpers for the graph tests: start the real nodes, observe them over real DDS.

Every process (the nodes and this one's observer) runs with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a domain of its own (:func:`next_domain`),
and each node's environment has AMENT_PREFIX_PATH set to the venv prefix.
"""

import math
import os
from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import threading
import time

from domains import next_domain  # noqa: F401 (the tests take it from here)
import numpy as np
from quad_smc_nn.ros import dds
from quad_smc_nn.ros.parameters import ros_args

ROOT = Path(__file__).resolve().parents[1]
VENV = Path(sys.prefix)
NODES = ('trajectory_node', 'smc_nn_controller_node', 'quad_sim_node')
RETRY = 1.0  # s: Observer.set_parameters asks again after this long unanswered
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'  # this process's observer too
dds.use_profile(os.environ)


def node_env(domain: int) -> dict:
    """Return the environment of a node process in ``domain`` (loopback, our DDS profile)."""
    return dds.graph_env(domain)


def run_once(node: str, params: dict, domain: int, timeout: float = 60.0):
    """Run one node to completion; return (returncode, stdout, stderr)."""
    done = subprocess.run([str(VENV / 'bin' / node), *ros_args(params)], env=node_env(domain),
                          capture_output=True, text=True, timeout=timeout)
    return done.returncode, done.stdout, done.stderr


class Graph:
    """The three nodes as child processes; :meth:`stop` sends SIGINT, then SIGKILL."""

    def __init__(self, domain: int, params: dict, per_node=None, nodes=NODES,
                 before_sim=None):
        self.domain, self.processes, self.logs = domain, {}, {}
        per_node = per_node or {}
        try:
            for node in nodes:
                if node == 'quad_sim_node' and before_sim is not None:
                    before_sim()
                log = tempfile.TemporaryFile(mode='w+')
                merged = {'use_sim_time': True, **params, **per_node.get(node, {})}
                self.processes[node] = subprocess.Popen(
                    [str(VENV / 'bin' / node), *ros_args(merged)], env=node_env(domain),
                    stdout=log, stderr=subprocess.STDOUT, text=True)
                self.logs[node] = log
        except BaseException:
            self.stop()  # a failed before_sim must not leave the nodes started so far running
            raise

    def output(self, node: str) -> str:
        """Return what a node printed so far."""
        log = self.logs[node]
        log.seek(0)
        return log.read()

    def alive(self) -> bool:
        """Whether every node is still running."""
        return all(p.poll() is None for p in self.processes.values())

    def stop(self):
        """Stop every node: SIGINT, up to 10 s to exit, then SIGKILL."""
        for p in self.processes.values():
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        deadline = time.monotonic() + 10.0
        for p in self.processes.values():
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


def stop_bringup(proc: subprocess.Popen, grace: float = 60.0):
    """
    End a ``quad_bringup`` process that is still running as a user would: SIGINT.

    It then stops its nodes itself (each runs in a session of its own, so a SIGKILL of
    quad_bringup alone would leave them flying); SIGKILL only after ``grace`` s.
    """
    if proc.poll() is not None:
        return
    proc.send_signal(signal.SIGINT)
    try:
        proc.communicate(timeout=grace)  # drains its pipes, so a full one cannot hold it
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    except ValueError:  # its pipes were already closed by the caller
        try:
            proc.wait(timeout=grace)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def wait_for(condition, timeout: float, what, poll: float = 0.05):
    """
    Poll ``condition()`` until it is true; raise AssertionError after ``timeout`` s.

    ``what`` names the awaited condition: a string, or a callable returning one, called
    at the timeout (so the message shows the state then, not at the start).
    """
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(poll)
    what = what() if callable(what) else what
    raise AssertionError(f'timed out after {timeout:g} s waiting for {what}')


class Observer:
    """An rclpy node in this process (own context, own domain) that records topics raw."""

    def __init__(self, domain: int, names=None, sources: bool = False):
        import rclpy
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rclpy.signals import SignalHandlerOptions
        from quad_smc_nn.ros import topics
        from quad_smc_nn.ros.runtime import make_executor
        self.types = self._types()
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node('graph_observer', context=self.context)
        self.records = {}
        self.failure = ''  # the traceback that stopped the spin thread, if any
        # sources: also keep each record's source timestamp (the writer's system clock, ns)
        # in self.published; this takes the SingleThreadedExecutor (message info).
        self.sources, self.published = sources, {}
        self.lock = threading.Lock()
        for topic in names or self.types:
            if topic == topics.CLOCK:
                qos = topics.clock_subscription_qos()
            elif topic == topics.PATH:
                qos = topics.qos(topic)
            else:
                qos = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)
            self.records[topic], self.published[topic] = [], []
            self.node.create_subscription(self.types[topic], topic, self._recorder(topic), qos,
                                          raw=True)
        self.executor = make_executor(self.context, 'single' if sources else 'events')
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    @staticmethod
    def _types():
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import WrenchStamped
        from nav_msgs.msg import Odometry, Path
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Float64MultiArray
        from trajectory_msgs.msg import MultiDOFJointTrajectory
        from quad_smc_nn.ros import topics
        return {topics.ODOM: Odometry, topics.REFERENCE: MultiDOFJointTrajectory,
                topics.COMMAND: JointState, topics.CONTROL_INPUTS: WrenchStamped,
                topics.DISTURBANCE: WrenchStamped, topics.TELEMETRY: Float64MultiArray,
                topics.PATH: Path, topics.DIAGNOSTICS: DiagnosticArray, topics.CLOCK: Clock}

    def _recorder(self, topic):
        store, published = self.records[topic], self.published[topic]

        def record(data):
            store.append((time.monotonic(), data))

        def record_with_source(data, info):
            published.append(info['source_timestamp'])
            store.append((time.monotonic(), data))
        return record_with_source if self.sources else record

    def _spin(self):
        import traceback
        from rclpy.executors import ExternalShutdownException
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.1)
        except ExternalShutdownException:
            pass
        except Exception:  # noqa: B902 - say it: a silent stop looks like a silent graph
            if self.context.ok():
                self.failure = traceback.format_exc()
                print(f'graph_observer stopped spinning:\n{self.failure}', file=sys.stderr)

    def matched(self, topics, timeout: float = 30.0):
        """Wait until each topic's subscription of the observer has a matched publisher."""
        subs = {s.topic_name: s for s in self.node.subscriptions}
        wait_for(lambda: all(subs[t].get_publisher_count() > 0 for t in topics), timeout,
                 f'publishers of {", ".join(topics)}')

    def count(self, topic: str) -> int:
        """Return how many messages of a topic arrived."""
        return len(self.records[topic])

    def messages(self, topic: str):
        """Return the deserialized messages of a topic, in arrival order."""
        assert not self.failure, f'the observer stopped spinning: {self.failure}'
        from rclpy.serialization import deserialize_message
        kind = self.types[topic]
        return [deserialize_message(data, kind) for _, data in list(self.records[topic])]

    def last(self, topic: str):
        """Return the last message of a topic, or None."""
        from rclpy.serialization import deserialize_message
        if not self.records[topic]:
            return None
        return deserialize_message(self.records[topic][-1][1], self.types[topic])

    def diagnostics(self, name_prefix: str) -> dict:
        """Return the key/values of the newest diagnostics status whose name starts so."""
        for msg in reversed(self.messages('/diagnostics')):
            for status in msg.status:
                if status.name.startswith(name_prefix):
                    return {kv.key: kv.value for kv in status.values}
        return {}

    def last_stamp(self, topic: str) -> float:
        """Return the header stamp (s) of the last message of a topic (-1 if none)."""
        msg = self.last(topic)
        return -1.0 if msg is None else msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9

    def publisher(self, kind, topic: str):
        """Create a publisher on the observer node with the graph's QoS of that topic."""
        from quad_smc_nn.ros import topics
        return self.node.create_publisher(kind, topic, topics.qos(topic))

    def get_parameters(self, node: str, names, timeout: float = 30.0) -> list:
        """Return the values (string or double) of parameters of a node, through its service."""
        from rclpy.parameter_client import AsyncParameterClient
        client = AsyncParameterClient(self.node, node)
        if not client.wait_for_services(timeout_sec=timeout):
            raise AssertionError(f'{node}: parameter services not available')
        got = client.get_parameters(list(names))
        wait_for(got.done, 10, f'get_parameters on {node}')
        return [v.string_value or v.double_value for v in got.result().values]

    def set_parameters(self, node: str, values: dict, timeout: float = 10.0):
        """Set parameters of a node through its service; return the SetParametersResults."""
        from rclpy.parameter import Parameter
        from rclpy.parameter_client import AsyncParameterClient
        client = AsyncParameterClient(self.node, node)
        if not client.wait_for_services(timeout_sec=timeout):
            raise AssertionError(f'{node}: parameter services not available')
        parameters = [Parameter(k, value=v) for k, v in values.items()]
        # A service just discovered may drop a request or its reply (the server's reply
        # writer not matched yet): ask again each RETRY s, as PeerParameter does; setting the
        # same values twice is the same as once.
        deadline = time.monotonic() + timeout
        while True:
            future = client.set_parameters(parameters)
            try:
                wait_for(future.done, min(RETRY, max(0.0, deadline - time.monotonic())),
                         f'set_parameters on {node}')
                return future.result().results
            except AssertionError:
                if time.monotonic() >= deadline:
                    raise AssertionError(f'timed out after {timeout:g} s waiting for '
                                         f'set_parameters on {node}') from None

    def close(self):
        """Shut the observer down."""
        self.context.try_shutdown()
        self.thread.join(timeout=5.0)
        self.node.destroy_node()


def stamps(msgs) -> np.ndarray:
    """Return the header stamp of each message, in seconds."""
    return np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs])


def unique_by_stamp(msgs):
    """Return the messages sorted by stamp, one per stamp (resends dropped)."""
    seen = {}
    for m in msgs:
        seen.setdefault((m.header.stamp.sec, m.header.stamp.nanosec), m)
    return [seen[k] for k in sorted(seen)]


def rate_in_sim_time(msgs, start: float, end: float) -> float:
    """Return messages per sim second whose stamps fall in [start, end)."""
    t = stamps(msgs)
    return float(np.count_nonzero((t >= start) & (t < end - 1e-9)) / (end - start))


def tracking_error(odoms, references, after: float) -> float:
    """Return the max 3D position error (m) of odometry against the reference, t > after."""
    from quad_smc_nn.ros import messages
    refs = {(m.header.stamp.sec, m.header.stamp.nanosec): messages.trajectory_to_reference(m)
            for m in references}
    worst = 0.0
    for m in odoms:
        key = (m.header.stamp.sec, m.header.stamp.nanosec)
        if key in refs and messages.seconds(m.header.stamp) > after:
            p = m.pose.pose.position
            worst = max(worst, math.dist((p.x, p.y, p.z), refs[key].position))
    return worst


def assert_metrics_close(a, b, path=''):
    """Assert that two metric trees are equal, floats to 1e-9 relative or absolute."""
    if isinstance(a, dict):
        assert set(a) == set(b), path
        for key in a:
            assert_metrics_close(a[key], b[key], f'{path}/{key}')
    elif isinstance(a, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_metrics_close(x, y, f'{path}[{i}]')
    elif isinstance(a, float):
        assert abs(a - b) <= 1e-9 * max(1.0, abs(b)), (path, a, b)
    else:
        assert a == b, (path, a, b)
