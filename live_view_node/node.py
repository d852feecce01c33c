"""
live_view_node: the running graph served to Foxglove over its WebSocket protocol.

An observer (docs/graph.md, "Observers"): it reads a topic while a viewer subscribes to
it (and /clock while anyone watches), best effort, keep last 10, so it never holds a writer nor, in
lockstep, the flight, and it sends the viewers
at most ``live_view.max_rate`` messages per second of sim time per topic (the bag gets
every one). Each topic is a channel: message encoding ``cdr`` (the bytes as they came),
schema encoding ``ros2msg`` with the full definition (nested types after a line of
``=``, as foxglove_bridge and MCAP write them); the sim time is each message's log time
(its header's stamp, else the newest /clock) and /clock the server's time (so the app's
timeline follows sim time). Each viewer has a
bounded queue (``live_view.backlog``): a viewer that stalls loses its oldest messages.
The graph's parameters are the server's: a value set from the app goes to the node,
which validates it as for ``ros2 param set``; a refusal is a status line in the app.
A port in use or a host it cannot bind: one line, exit 2.
"""

import collections
import struct
import threading
import time
from typing import Dict, List

import foxglove
from foxglove.websocket import Capability, ServerListener, StatusLevel
from quad_smc_nn.bag.reader import message_class
from quad_smc_nn.bag.schema import BagError, message_definition
from quad_smc_nn.core.params import ParameterError
from quad_smc_nn.core.plugins import first_line
from quad_smc_nn.protocols.live import (Address, Decimator, NO_AUTHENTICATION, parameter_name,
                                        split_parameter)
from quad_smc_nn.protocols.recorder import is_hidden
from quad_smc_nn.ros import topics
from quad_smc_nn.ros.parameters import LiveParameters, NODE_PARAMETERS
from quad_smc_nn.ros.runtime import run_node
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

VIEWER_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                        history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
STAMPED = 'std_msgs/Header header'  # a definition that begins so: its stamp is the log time
STATUS_PERIOD = 0.05  # s (wall): how soon a refusal reaches the viewers, a topic is read
REPLY_TIMEOUT = 2.0  # s: how long a viewer's parameter request waits for a node's answer


def first_field(definition: str) -> str:
    """Return the first field of a message definition ('TYPE NAME'), comments left out."""
    for line in definition.splitlines():
        line = ' '.join(line.split('#', 1)[0].split())
        if line:
            return line
    return ''


def _wait(future, timeout: float = REPLY_TIMEOUT):
    """Return a future's result once the executor (the main thread) completed it, or None."""
    done = threading.Event()
    future.add_done_callback(lambda _: done.set())
    return future.result() if done.wait(timeout) else None


class Viewers(ServerListener):
    """The server's listener: what a viewer asks of the graph."""

    def __init__(self, node: 'LiveViewNode'):
        self.node = node
        self.count = 0

    def on_subscribe(self, client, channel) -> None:  # noqa: D102 (the SDK's protocol)
        self.count += 1
        with self.node.lock:
            self.node.watching[channel.topic] = self.node.watching.get(channel.topic, 0) + 1

    def on_unsubscribe(self, client, channel) -> None:  # noqa: D102
        with self.node.lock:
            self.node.watching[channel.topic] = self.node.watching.get(channel.topic, 1) - 1

    def on_get_parameters(self, client, param_names, request_id=None):  # noqa: D102
        return self.node.parameters_of(param_names)

    def on_set_parameters(self, client, parameters, request_id=None):  # noqa: D102
        return self.node.set_from_viewer(parameters)


class LiveViewNode(Node):
    """Serve every topic and the nodes' parameters to Foxglove clients."""

    def __init__(self):
        super().__init__('live_view_node')
        self.params = LiveParameters(self, NODE_PARAMETERS['live_view_node'])
        options = self.params['live_view']
        address = Address(options.host, options.port)
        if not address.loopback:
            self.get_logger().warning(NO_AUTHENTICATION.format(host=options.host))
        self.viewers = Viewers(self)
        try:
            self.server = foxglove.start_server(
                name='quad_smc_nn live view', host=options.host, port=options.port,
                capabilities=[Capability.Time, Capability.Parameters],
                server_listener=self.viewers, supported_encodings=['cdr'],
                message_backlog_size=options.backlog)
        except Exception as error:  # noqa: B902 - a port in use, an address not ours: exit 2
            raise ParameterError(f'live_view: cannot serve on {options.host}:{options.port}: '
                                 f'{first_line(error)}') from None
        self.decimator = Decimator(options.max_rate)
        self.channels: Dict[str, object] = {}
        self.stamped: set = set()  # topics whose messages begin with a std_msgs/Header
        self.skipped: set = set()
        self.param_clients: Dict[str, AsyncParameterClient] = {}
        self.lock = threading.Lock()  # the nodes known, read by the server's threads
        self.status: collections.deque = collections.deque()  # lines for the viewers
        self.classes: Dict[str, type] = {}  # topic -> its message class
        self.readers: Dict[str, object] = {}  # topic -> its subscription, while watched
        self.watching: Dict[str, int] = {}  # topic -> the viewers subscribed to it
        self.read_ever: set = set()  # the topics read at some time (the final line)
        self.discover()
        self.create_timer(options.discovery_period, self.discover)
        self.create_timer(STATUS_PERIOD, self._tick)
        self.get_logger().info(f'serving the graph to Foxglove at '
                               f'{address.url(self.server.port)} (open it in the app: Open '
                               'connection, Foxglove WebSocket)')

    def discover(self) -> None:
        """Serve every topic with a publisher not served yet; know every node of the graph."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self.channels or topic in self.skipped or is_hidden(topic):
                continue
            if not self.get_publishers_info_by_topic(topic):
                continue
            try:
                cls, definition = message_class(types[0]), message_definition(types[0])
            except (BagError, ImportError, AttributeError, OSError) as error:
                self.get_logger().warning(f'not serving {topic} ({types[0]}): {error}')
                self.skipped.add(topic)
                continue
            schema = foxglove.Schema(name=types[0], encoding='ros2msg',
                                     data=definition.encode())
            self.channels[topic] = foxglove.Channel(topic, schema=schema,
                                                    message_encoding='cdr')
            if first_field(definition) == STAMPED:
                self.stamped.add(topic)
            self.classes[topic] = cls
        own = self.get_fully_qualified_name()
        with self.lock:
            for name, namespace in self.get_node_names_and_namespaces():
                full = f'{namespace.rstrip("/")}/{name}'
                if full != own and not name.startswith('_') and full not in self.param_clients:
                    self.param_clients[full] = AsyncParameterClient(self, full)

    def _read(self, topic: str) -> None:
        self.read_ever.add(topic)
        self.readers[topic] = self.create_subscription(
            self.classes[topic], topic, lambda data, t=topic: self.forward(t, data), VIEWER_QOS,
            raw=True)

    def _follow_viewers(self) -> None:
        """Read a topic while a viewer subscribes to it, not otherwise (foxglove_bridge's way)."""
        with self.lock:
            wanted = {t for t, n in self.watching.items() if n > 0}
        if wanted:  # and /clock while anyone watches: the server's time
            wanted.add(topics.CLOCK)
        for topic in wanted - set(self.readers):
            if topic in self.classes:
                self._read(topic)
        for topic in set(self.readers) - wanted:
            self.destroy_subscription(self.readers.pop(topic))

    def forward(self, topic: str, data: bytes) -> None:
        """Send one message to the viewers, logged at the sim time (if it is due)."""
        if topic == topics.CLOCK or topic in self.stamped:  # CDR: a 4-byte encapsulation
            sec, nanosec = struct.unpack_from('<iI', data, 4)  # header, int32 s, uint32 ns
            t = sec * 1_000_000_000 + nanosec
        else:  # no stamp of its own: the newest /clock
            t = self.get_clock().now().nanoseconds
        if not self.decimator.due(topic, t):
            return
        self.channels[topic].log(bytes(data), log_time=t)
        if topic == topics.CLOCK:
            self.server.broadcast_time(t)

    # Parameters: the server's threads ask; the executor (main thread) answers.

    def parameters_of(self, names: List[str]) -> list:
        """Return the named parameters of the graph's nodes (every one when none is named)."""
        wanted: Dict[str, List[str]] = {}
        for full in names:
            try:
                node, name = split_parameter(full)
            except ValueError:
                continue
            wanted.setdefault(f'/{node}', []).append(name)
        with self.lock:
            clients = dict(self.param_clients)
        out = []
        for node, client in clients.items():
            if names and node not in wanted:
                continue
            if not client.services_are_ready():
                continue
            asked = wanted.get(node)
            if asked is None:
                listed = _wait(client.list_parameters())
                asked = list(listed.result.names) if listed is not None else []
            got = _wait(client.get_parameters(asked)) if asked else None
            if got is None:
                continue
            for name, value in zip(asked, got.values):
                native = parameter_value_to_python(value)
                if native is not None:
                    out.append(foxglove.Parameter(parameter_name(node, name), value=native))
        return out

    def set_from_viewer(self, parameters) -> list:
        """Set parameters from a viewer through each node's own validation; return them now."""
        names = []
        for p in parameters:
            names.append(p.name)
            try:
                node, name = split_parameter(p.name)
            except ValueError as error:
                self.say(str(error))
                continue
            client = self._client_of(f'/{node}')
            if client is None:
                self.say(f'{p.name}: no node /{node}')
                continue
            result = _wait(client.set_parameters([Parameter(name, value=p.get_value())]))
            if result is None:
                self.say(f'{p.name}: /{node} did not answer')
            elif not result.results[0].successful:
                self.say(f'{p.name}: refused: {result.results[0].reason}')
        return self.parameters_of(names)

    def _client_of(self, node: str, timeout: float = REPLY_TIMEOUT):
        """Return the parameter client of ``node`` once discovery knows it and its services."""
        deadline = time.monotonic() + timeout
        while True:
            with self.lock:
                client = self.param_clients.get(node)
            if client is not None and client.wait_for_services(
                    timeout_sec=max(0.0, deadline - time.monotonic())):
                return client
            if time.monotonic() >= deadline:
                return None
            time.sleep(0.05)  # the next discovery (a timer of the main thread) may find it

    def say(self, line: str) -> None:
        """Queue a status line for the viewers (the server takes none inside its callbacks)."""
        self.status.append(line)
        self.get_logger().warning(line)

    def _tick(self) -> None:
        self._follow_viewers()
        while self.status:
            self.server.publish_status(self.status.popleft(), StatusLevel.Warning)

    def finish(self, executor) -> None:
        """Stop the server; say what went to the viewers (run_node calls it once)."""
        self.server.stop()
        dropped = sum(self.decimator.dropped.values())
        self.get_logger().info(f'served {len(self.channels)} topics to {self.viewers.count} '
                               f'subscriptions, read {len(self.read_ever)} of them '
                               f'({", ".join(sorted(self.read_ever))}); {dropped} messages '
                               'thinned out by max_rate')


def main(args=None):
    """Run live_view_node; use_sim_time defaults to true (a later -p overrides it)."""
    return run_node(LiveViewNode, 'live_view_node', args, use_sim_time=True)


if __name__ == '__main__':
    raise SystemExit(main())
