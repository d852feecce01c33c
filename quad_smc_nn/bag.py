"""
Write and read MCAP bags in rosbag2's layout (ros2 bag, Foxglove and rosbags open them).

A bag is a directory holding ``<name>_0.mcap`` and ``metadata.yaml``, as
``ros2 bag record -s mcap`` leaves it. The MCAP file follows rosbag2_storage_mcap
(Jazzy): profile ``ros2``; one schema per type, named ``pkg/msg/Type``, encoding
``ros2msg``, whose text is built the way rosbag2_cpp's
``LocalMessageDefinitionSource`` builds it; channels with message encoding ``cdr``
and the metadata ``offered_qos_profiles`` and ``topic_type_hash``; a ``rosbag2``
metadata record at close; chunked, uncompressed by default.

Writing needs only mcap and PyYAML. Decoding messages (``read_messages``) imports
the rclpy message modules lazily.
"""

import importlib
import os
import re
import time
from typing import Dict, Iterable, Iterator, List, NamedTuple, Optional, Sequence, Tuple

from ament_index_python.packages import get_package_share_directory
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
import yaml

ROS_DISTRO = 'jazzy'
# rosbag2's metadata version in Jazzy (offered_qos_profiles as a YAML list).
METADATA_VERSION = 9
PROFILE = 'ros2'
LIBRARY = 'quad_smc_nn bag writer (mcap-python)'
METADATA_FILE = 'metadata.yaml'
DELIMITER = '=' * 80
COMPRESSIONS = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
                'lz4': CompressionType.LZ4}
DEFAULT_CHUNK_SIZE = 1024 * 1024

# rosbag2_cpp's MSG_FIELD_TYPE_REGEX: the first token of each line (before an optional
# array suffix and whitespace) is a field or constant type.
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string'))
_NAME = r'[a-zA-Z][a-zA-Z0-9_]*'
_TYPE_NAME = re.compile(rf'^({_NAME})/(?:({_NAME})/)?({_NAME})$')
# rmw's infinite duration, as rmw_time_t {sec, nsec}.
INFINITE_NS = 9223372036854775807


class BagError(Exception):
    """A bag cannot be written or read (the message is one line for the user)."""


def split_type_name(type_name: str) -> Tuple[str, str, str]:
    """Split 'pkg/Type' or 'pkg/msg/Type' into (package, namespace, type)."""
    match = _TYPE_NAME.match(type_name)
    if not match:
        raise BagError(f'invalid message type name {type_name!r}')
    package, namespace, name = match.groups()
    return package, namespace or 'msg', name


def _msg_text(type_name: str) -> str:
    package, namespace, name = split_type_name(type_name)
    try:
        share = get_package_share_directory(package)
    except (LookupError, ValueError) as exc:
        raise BagError(f'no installed package {package!r} for {type_name} '
                       f'(is AMENT_PREFIX_PATH set?): {exc}') from None
    path = os.path.join(share, namespace, name + '.msg')
    try:
        with open(path, encoding='utf-8', newline='') as stream:
            return stream.read()
    except OSError:
        raise BagError(f'no .msg file for {type_name} at {path}') from None


def msg_dependencies(text: str, package: str) -> List[str]:
    """
    Return the non-primitive field types of a .msg text, as rosbag2 finds them.

    Unqualified names are taken to be in ``package``; the result is sorted and
    unique (rosbag2 keeps them in a std::set).
    """
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        found.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(found)


def message_definition(type_name: str) -> str:
    """
    Return the ``ros2msg`` schema text of a type, as rosbag2 (Jazzy) stores it.

    The type's own .msg text as installed, then for each dependency, depth first and
    each once: a newline, a line of 80 '=', a line 'MSG: pkg/Type', and that type's
    text (rosbag2_cpp LocalMessageDefinitionSource::get_full_text).
    """
    seen = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise BagError(f'max recursion depth resolving the definition of {type_name}')
        text = _msg_text(name)
        result = text
        for dependency in msg_dependencies(text, split_type_name(name)[0]):
            if dependency not in seen:
                seen.add(dependency)
                result += f'\n{DELIMITER}\nMSG: {dependency}\n' + append(dependency, depth - 1)
        return result

    return append(type_name, 50)


def _duration(nanoseconds: int) -> Dict[str, int]:
    return {'sec': nanoseconds // 1_000_000_000, 'nsec': nanoseconds % 1_000_000_000}


def _policy(value, default: str) -> str:
    """Return a QoS policy as rmw's string ('reliable', 'keep_last', ...)."""
    if isinstance(value, str):
        return value
    name = getattr(value, 'name', None)
    return name.lower() if name else default


def qos_profile_dict(qos=None) -> Dict:
    """
    Return one QoS profile in rosbag2's Jazzy (metadata version 9) form.

    ``qos`` is an rclpy QoSProfile (duck-typed: enums with a name, durations with
    ``nanoseconds``), or None for rosbag2's default offer (reliable, volatile, keep
    last 10, infinite durations). Every key rosbags requires is present.
    """
    if qos is None:
        return {'history': 'keep_last', 'depth': 10, 'reliability': 'reliable',
                'durability': 'volatile', 'deadline': _duration(INFINITE_NS),
                'lifespan': _duration(INFINITE_NS), 'liveliness': 'automatic',
                'liveliness_lease_duration': _duration(INFINITE_NS),
                'avoid_ros_namespace_conventions': False}
    return {
        'history': _policy(qos.history, 'unknown'),
        'depth': int(qos.depth),
        'reliability': _policy(qos.reliability, 'unknown'),
        'durability': _policy(qos.durability, 'unknown'),
        'deadline': _duration(int(qos.deadline.nanoseconds)),
        'lifespan': _duration(int(qos.lifespan.nanoseconds)),
        'liveliness': _policy(qos.liveliness, 'unknown'),
        'liveliness_lease_duration': _duration(int(qos.liveliness_lease_duration.nanoseconds)),
        'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions),
    }


def _dump(data) -> str:
    return yaml.safe_dump(data, default_flow_style=False, sort_keys=False)


class _Topic:
    __slots__ = ('name', 'type_name', 'qos', 'type_hash', 'channel_id', 'count')

    def __init__(self, name, type_name, qos, type_hash, channel_id):
        self.name, self.type_name, self.qos = name, type_name, qos
        self.type_hash, self.channel_id, self.count = type_hash, channel_id, 0


class _UnbufferedStream:
    """A file the mcap Writer writes through to the OS: each finished chunk survives kill -9."""

    def __init__(self, path: str):
        self._raw = open(path, 'xb', buffering=0)

    def write(self, data) -> int:
        view = memoryview(data)
        while view:
            view = view[self._raw.write(view):]
        return len(data)

    def tell(self) -> int:
        return self._raw.tell()

    def flush(self) -> None:
        """Do nothing: every write already reached the OS."""

    def close(self) -> None:
        self._raw.close()


class BagWriter:
    """
    Write a rosbag2-layout bag directory: ``<name>_0.mcap`` plus ``metadata.yaml``.

    The mcap Writer keeps the open chunk in memory and writes each finished chunk
    straight to the OS, so a killed recorder loses the open chunk (and what had not yet
    reached it) only. ``close`` (idempotent) writes the ``rosbag2`` metadata record, the
    summary and footer, then ``metadata.yaml``.
    """

    def __init__(self, path: str, compression: str = 'none',
                 chunk_size: int = DEFAULT_CHUNK_SIZE):
        if compression not in COMPRESSIONS:
            raise BagError(f'compression must be one of {sorted(COMPRESSIONS)}, '
                           f'not {compression!r}')
        if chunk_size <= 0:
            raise BagError(f'chunk_size must be positive, not {chunk_size}')
        self.path = os.path.abspath(path)
        if os.path.exists(self.path) and (not os.path.isdir(self.path)
                                          or os.listdir(self.path)):
            raise BagError(f'output {self.path} exists and is not an empty directory')
        os.makedirs(self.path, exist_ok=True)
        self.name = os.path.basename(self.path.rstrip(os.sep))
        self.file_name = f'{self.name}_0.mcap'
        self.mcap_path = os.path.join(self.path, self.file_name)
        self.compression = compression
        self._stream = _UnbufferedStream(self.mcap_path)
        self._writer = Writer(self._stream, chunk_size=chunk_size,
                              compression=COMPRESSIONS[compression])
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._schemas: Dict[str, int] = {}
        self._topics: Dict[str, _Topic] = {}
        self._start_ns: Optional[int] = None
        self._end_ns = 0
        self.closed = False

    def __enter__(self):
        return self

    def __exit__(self, *exc_info):
        self.close()

    def add_topic(self, topic: str, type_name: str, offered_qos: Sequence[Dict] = (),
                  type_hash: str = '') -> int:
        """
        Register a topic (once) and return its channel id.

        ``offered_qos`` is a list of ``qos_profile_dict`` results, one per publisher;
        ``type_hash`` is the ``RIHS01_...`` string of the type.
        """
        if topic in self._topics:
            return self._topics[topic].channel_id
        package, namespace, name = split_type_name(type_name)
        type_name = f'{package}/{namespace}/{name}'
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding='ros2msg',
                data=message_definition(type_name).encode('utf-8'))
        qos = [dict(profile) for profile in offered_qos]
        channel_id = self._writer.register_channel(
            topic=topic, message_encoding='cdr', schema_id=self._schemas[type_name],
            metadata={'offered_qos_profiles': _dump(qos) if qos else '',
                      'topic_type_hash': type_hash})
        self._topics[topic] = _Topic(topic, type_name, qos, type_hash, channel_id)
        return channel_id

    def write(self, topic: str, data: bytes, log_time_ns: Optional[int] = None,
              publish_time_ns: Optional[int] = None, sequence: int = 0) -> None:
        """Write one CDR-serialized message of a registered topic (times in ns)."""
        entry = self._topics[topic]
        if log_time_ns is None:
            log_time_ns = time.time_ns()
        if self._start_ns is None or log_time_ns < self._start_ns:
            self._start_ns = log_time_ns
        if log_time_ns > self._end_ns:
            self._end_ns = log_time_ns
        self._writer.add_message(
            channel_id=entry.channel_id, log_time=log_time_ns, data=data,
            publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
            sequence=sequence)
        entry.count += 1

    @property
    def counts(self) -> Dict[str, int]:
        """Return the number of messages written per topic."""
        return {name: entry.count for name, entry in self._topics.items()}

    def bag_metadata(self) -> Dict:
        """Return rosbag2's ``rosbag2_bagfile_information`` for what was written so far."""
        count = sum(entry.count for entry in self._topics.values())
        start = self._start_ns or 0
        duration = self._end_ns - start if count else 0
        return {
            'version': METADATA_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': entry.name, 'type': entry.type_name,
                                    'serialization_format': 'cdr',
                                    'offered_qos_profiles': entry.qos,
                                    'type_description_hash': entry.type_hash},
                 'message_count': entry.count}
                for entry in self._topics.values()],
            # MCAP compresses chunks inside the file: rosbag2 leaves these empty.
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self.file_name],
            'files': [{'path': self.file_name,
                       'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration},
                       'message_count': count}],
            'custom_data': None,
            'ros_distro': ROS_DISTRO,
        }

    def flush(self) -> None:
        """End the open chunk now (it reaches the OS); the file stays open."""
        if not self.closed:
            self._writer.flush()

    def close(self) -> None:
        """Finalize the MCAP file (metadata record, summary, footer) and write metadata.yaml."""
        if self.closed:
            return
        self.closed = True
        metadata = self.bag_metadata()
        try:
            self._writer.add_metadata('rosbag2', {'serialized_metadata': _dump(metadata),
                                                  'ROS_DISTRO': ROS_DISTRO})
            self._writer.finish()
        finally:
            self._stream.close()
        temporary = os.path.join(self.path, METADATA_FILE + '.tmp')
        with open(temporary, 'w', encoding='utf-8') as stream:
            stream.write(_dump({'rosbag2_bagfile_information': metadata}))
        os.replace(temporary, os.path.join(self.path, METADATA_FILE))


# Reading ------------------------------------------------------------------------------


def mcap_file(path: str) -> str:
    """Return the .mcap file of a bag directory (or the path itself if it is a file)."""
    if os.path.isdir(path):
        meta = os.path.join(path, METADATA_FILE)
        if os.path.isfile(meta):
            try:
                with open(meta, encoding='utf-8') as stream:
                    info = yaml.safe_load(stream)['rosbag2_bagfile_information']
                names = info['relative_file_paths']
            except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
                raise BagError(f'{meta}: unreadable rosbag2 metadata ({exc})') from None
            if len(names) != 1:
                raise BagError(f'{path}: {len(names)} files in the bag; one is supported')
            candidate = os.path.join(path, os.path.basename(names[0]))
        else:
            found = sorted(name for name in os.listdir(path) if name.endswith('.mcap'))
            if len(found) != 1:
                raise BagError(f'{path}: expected one .mcap file, found {len(found)}')
            candidate = os.path.join(path, found[0])
    else:
        candidate = path
    if not os.path.isfile(candidate):
        raise BagError(f'{candidate}: no such file')
    return candidate


def _is_finalized(path: str):
    """Return the file's Summary if it was finalized (footer, summary), else None."""
    with open(path, 'rb') as stream:
        try:
            return make_reader(stream).get_summary()
        except (McapError, EOFError, ValueError, OSError, KeyError, IndexError):
            return None


def _check_header(path: str) -> None:
    with open(path, 'rb') as stream:
        magic = stream.read(8)
    if magic != b'\x89MCAP0\r\n':
        raise BagError(f'{path}: not an MCAP file')


class RawMessage(NamedTuple):
    """One message as stored: topic, type name, times (ns) and CDR bytes."""

    topic: str
    type_name: str
    log_time: int
    publish_time: int
    data: bytes


def _stream_records(path: str) -> Iterator[Tuple[Dict[int, Channel], Dict[int, Schema],
                                                 Message]]:
    """Yield the messages of any MCAP file in file order; a truncated tail ends the scan."""
    channels: Dict[int, Channel] = {}
    schemas: Dict[int, Schema] = {}
    with open(path, 'rb') as stream:
        records = StreamReader(stream).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except (McapError, EOFError, ValueError, KeyError, IndexError, OSError):
                # A crashed recording ends inside a record: keep what came before.
                return
            if isinstance(record, Message):
                yield channels, schemas, record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Schema):
                schemas[record.id] = record


def iter_raw(path: str, topics: Optional[Iterable[str]] = None,
             ordered: bool = True) -> Iterator[RawMessage]:
    """
    Yield the stored messages of a bag directory or .mcap file.

    A finalized file is read through its index, in log-time order (or with
    ``ordered`` False in file order, which is faster); an unfinalized one (a crashed
    recording) with the streaming reader, in file order, up to the last complete chunk.
    """
    path = mcap_file(path)
    _check_header(path)
    wanted = set(topics) if topics else None
    if _is_finalized(path) is not None:
        with open(path, 'rb') as stream:
            for schema, channel, message in make_reader(stream).iter_messages(
                    topics=sorted(wanted) if wanted else None, log_time_order=ordered):
                yield RawMessage(channel.topic, schema.name if schema else '',
                                 message.log_time, message.publish_time, message.data)
        return
    for channels, schemas, message in _stream_records(path):
        channel = channels.get(message.channel_id)
        if channel is None or (wanted and channel.topic not in wanted):
            continue
        schema = schemas.get(channel.schema_id)
        yield RawMessage(channel.topic, schema.name if schema else '',
                         message.log_time, message.publish_time, message.data)


def message_class(type_name: str):
    """Return the rclpy message class of 'pkg/msg/Type' (imports it)."""
    package, namespace, name = split_type_name(type_name)
    try:
        return getattr(importlib.import_module(f'{package}.{namespace}'), name)
    except (ImportError, AttributeError):
        raise BagError(f'no Python message class for {type_name}') from None


def read_messages(path: str, topics: Optional[Iterable[str]] = None) -> Iterator[Tuple]:
    """Yield (topic, type_name, log_time_ns, publish_time_ns, message) decoded by rclpy."""
    from rclpy.serialization import deserialize_message
    classes = {}
    for raw in iter_raw(path, topics):
        cls = classes.get(raw.type_name)
        if cls is None:
            cls = classes[raw.type_name] = message_class(raw.type_name)
        yield (raw.topic, raw.type_name, raw.log_time, raw.publish_time,
               deserialize_message(raw.data, cls))


def summary(path: str) -> Dict:
    """
    Describe a bag: per topic its type, count, first/last log time and rate.

    Works on a crashed (unfinalized) recording too, by scanning it with the
    streaming reader; ``finalized`` says which case it was. Times are ns.
    """
    file_path = mcap_file(path)
    _check_header(file_path)
    stats = _is_finalized(file_path)
    topics: Dict[str, Dict] = {}
    compressions = set()
    with open(file_path, 'rb') as stream:
        library = ''
        try:
            header = make_reader(stream).get_header()
            library = header.library
        except (McapError, EOFError, ValueError):
            pass
    for channels, schemas, message in _stream_records(file_path):
        channel = channels[message.channel_id]
        entry = topics.get(channel.topic)
        if entry is None:
            schema = schemas.get(channel.schema_id)
            entry = topics[channel.topic] = {
                'type': schema.name if schema else '', 'count': 0,
                'first_ns': message.log_time, 'last_ns': message.log_time}
        entry['count'] += 1
        entry['first_ns'] = min(entry['first_ns'], message.log_time)
        entry['last_ns'] = max(entry['last_ns'], message.log_time)
    if stats is not None:
        compressions = {index.compression or 'none' for index in stats.chunk_indexes}
        for channel in stats.channels.values():
            if channel.topic not in topics:
                schema = stats.schemas.get(channel.schema_id)
                topics[channel.topic] = {'type': schema.name if schema else '', 'count': 0,
                                         'first_ns': None, 'last_ns': None}
    for entry in topics.values():
        span = (entry['last_ns'] - entry['first_ns']) if entry['count'] > 1 else 0
        entry['rate_hz'] = (entry['count'] - 1) / (span * 1e-9) if span > 0 else 0.0
    firsts = [e['first_ns'] for e in topics.values() if e['first_ns'] is not None]
    lasts = [e['last_ns'] for e in topics.values() if e['last_ns'] is not None]
    start, end = (min(firsts), max(lasts)) if firsts else (None, None)
    result = {
        'path': file_path,
        'finalized': stats is not None,
        'size_bytes': os.path.getsize(file_path),
        'library': library,
        'compression': sorted(compressions),
        'message_count': sum(e['count'] for e in topics.values()),
        'start_ns': start,
        'end_ns': end,
        'duration_s': (end - start) * 1e-9 if firsts else 0.0,
        'topics': dict(sorted(topics.items())),
    }
    if stats is not None and stats.statistics is not None:
        result['statistics_message_count'] = stats.statistics.message_count
    return result


def _is_time(value) -> bool:
    cls = type(value)
    return cls.__module__.startswith('builtin_interfaces.') and cls.__name__ in ('Time',
                                                                                 'Duration')


def flatten_message(msg, prefix: str = '') -> Dict[str, object]:
    """
    Flatten an rclpy message to {column: value}.

    Nested fields are joined with '.' (``pose.pose.position.x``), array items get an
    index (``pose.covariance[0]``, ``points[0].transforms[0].translation.x``), and
    builtin_interfaces Time and Duration become float seconds (``header.stamp``).
    """
    columns: Dict[str, object] = {}

    def visit(value, name):
        if _is_time(value):
            columns[name] = value.sec + value.nanosec * 1e-9
        elif hasattr(value, 'get_fields_and_field_types'):
            for field in value.get_fields_and_field_types():
                visit(getattr(value, field), f'{name}.{field}' if name else field)
        elif isinstance(value, (str, bool, int, float)):
            columns[name] = value
        elif hasattr(value, '__len__'):
            for index, item in enumerate(value):
                visit(item, f'{name}[{index}]')
        else:
            columns[name] = value.item() if hasattr(value, 'item') else value

    visit(msg, prefix)
    return columns
