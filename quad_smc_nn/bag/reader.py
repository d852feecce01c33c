"""
Read MCAP bags: finalized ones through their index, crashed ones up to the last chunk.

Decoding messages (``read_messages``) imports the rclpy message modules lazily.
"""

import importlib
import os
import struct
from typing import Dict, Iterable, Iterator, List, NamedTuple, Optional, Tuple

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from quad_smc_nn.bag.schema import BagError, METADATA_FILE, split_type_name
import yaml

MAGIC = b'\x89MCAP0\r\n'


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
    if magic != MAGIC:
        raise BagError(f'{path}: not an MCAP file')


class RawMessage(NamedTuple):
    """One message as stored: topic, type name, times (ns) and CDR bytes."""

    topic: str
    type_name: str
    log_time: int
    publish_time: int
    data: bytes


# MCAP record opcodes (the MCAP specification) that the scan below reads.
_SCHEMA, _CHANNEL, _MESSAGE, _CHUNK, _DATA_END, _FOOTER = 0x03, 0x04, 0x05, 0x06, 0x0F, 0x02
_RECORD = struct.Struct('<BQ')  # opcode, body length
_MESSAGE_HEAD = struct.Struct('<HIQQ')  # channel id, sequence, log time, publish time
_IDS = struct.Struct('<HH')
_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')
_CHUNK_HEAD = 28  # start time, end time, uncompressed size (u64 each), crc (u32)


def _records(view, start: int, end: int) -> Iterator[Tuple[int, int, int]]:
    """Yield (opcode, body start, body end) of the complete records in view[start:end]."""
    while start + 9 <= end:
        opcode, length = _RECORD.unpack_from(view, start)
        body = start + 9
        start = body + length
        if start > end:
            return  # a record cut short (a crashed recording): the scan ends
        yield opcode, body, start


def _scan(path: str) -> Optional[Tuple[Dict[int, Tuple[int, str]], Dict[int, str],
                                       List[Tuple[int, int, int, bytes]]]]:
    """
    Return (channels, schemas, messages) of an MCAP file in file order, or None.

    The messages as (channel id, log time, publish time, CDR bytes); channels as id ->
    (schema id, topic); schemas as id -> type name. It reads the records themselves:
    :func:`iter_raw` over the 105,949 messages of a 60 s flight's bag took 0.13-0.22 s
    here, against 0.84 s through the mcap library's reader, and a flight's bag is read
    three times (the orchestrator's checks, then its evaluation). None when a
    chunk is compressed or a record is not as the specification says: the mcap
    library reads such a file. Like the library's streaming reader it ends at the
    first record cut short (a crashed recording keeps its complete chunks).
    """
    with open(path, 'rb') as stream:
        view = memoryview(stream.read())
    channels: Dict[int, Tuple[int, str]] = {}
    schemas: Dict[int, str] = {}
    messages: List[Tuple[int, int, int, bytes]] = []

    def take(opcode: int, body: int, end: int) -> None:
        if opcode == _MESSAGE:
            channel, _, log_time, publish_time = _MESSAGE_HEAD.unpack_from(view, body)
            messages.append((channel, log_time, publish_time, bytes(view[body + 22:end])))
        elif opcode == _CHANNEL:
            channel, schema = _IDS.unpack_from(view, body)
            size, = _U32.unpack_from(view, body + 4)
            channels[channel] = (schema, str(view[body + 8:body + 8 + size], 'utf-8'))
        elif opcode == _SCHEMA:
            schema, = _U16.unpack_from(view, body)
            size, = _U32.unpack_from(view, body + 2)
            schemas[schema] = str(view[body + 6:body + 6 + size], 'utf-8')

    try:
        for opcode, body, end in _records(view, len(MAGIC), len(view)):
            if opcode == _CHUNK:
                size, = _U32.unpack_from(view, body + _CHUNK_HEAD)
                if size:  # the compression's name ('' is none): the library reads it
                    return None
                start = body + _CHUNK_HEAD + 4 + size + 8
                length, = _U64.unpack_from(view, start - 8)
                if start + length > end:
                    return None
                for inner in _records(view, start, start + length):
                    take(*inner)
            elif opcode in (_DATA_END, _FOOTER):
                break
            else:
                take(opcode, body, end)
    except (struct.error, UnicodeDecodeError):
        return None
    return channels, schemas, messages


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
    scanned = _scan(path)
    if scanned is not None:
        channels, schemas, messages = scanned
        if ordered and _is_finalized(path) is not None:  # as the index orders them
            messages = sorted(messages, key=lambda m: m[1])
        for channel_id, log_time, publish_time, data in messages:
            schema_id, topic = channels.get(channel_id, (None, None))
            if topic is None or (wanted and topic not in wanted):
                continue
            yield RawMessage(topic, schemas.get(schema_id, ''), log_time, publish_time, data)
        return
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


RECORD = 'quad_smc_nn_record'  # the recorder's record of what a bag lacks (bag/writer.py)


def record(path: str) -> Optional[Dict]:
    """
    Return what the recorder wrote about the bag's completeness, or None (none written).

    {'complete': bool, 'gaps': [{'topic', 'missing', 'after_s', 'before_s', 'cause',
    'to_end'}, ...], 'write_error': str}: from the MCAP metadata record of a finalized
    file, else from metadata.yaml's custom_data.
    """
    values = None
    file_path = mcap_file(path)
    with open(file_path, 'rb') as stream:
        try:
            for entry in make_reader(stream).iter_metadata():
                if entry.name == RECORD:
                    values = dict(entry.metadata)
        except (McapError, EOFError, ValueError, OSError, KeyError, IndexError):
            values = None
    meta = os.path.join(os.path.dirname(file_path), METADATA_FILE)
    if values is None and os.path.isfile(meta):
        try:
            with open(meta, encoding='utf-8') as stream:
                custom = yaml.safe_load(stream)['rosbag2_bagfile_information'].get(
                    'custom_data')
            if isinstance(custom, dict) and 'complete' in custom:
                values = custom
        except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError):
            values = None
    if values is None:
        return None
    try:
        gaps = yaml.safe_load(values.get('gaps') or '[]') or []
    except yaml.YAMLError:
        gaps = []
    return {'complete': values.get('complete') == 'true', 'gaps': gaps,
            'write_error': values.get('write_error', '')}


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
    from quad_smc_nn.ros.wire import message_stamp_ns
    stamps: Dict[str, set] = {}  # topic -> the distinct sim-time stamps of its messages
    for message in iter_raw(file_path, ordered=False):
        entry = topics.get(message.topic)
        if entry is None:
            entry = topics[message.topic] = {
                'type': message.type_name, 'count': 0,
                'first_ns': message.log_time, 'last_ns': message.log_time}
            stamps[message.topic] = set()
        entry['count'] += 1
        entry['first_ns'] = min(entry['first_ns'], message.log_time)
        entry['last_ns'] = max(entry['last_ns'], message.log_time)
        stamp = message_stamp_ns(message.type_name, message.data)
        if stamp is not None:
            stamps[message.topic].add(stamp)
    if stats is not None:
        compressions = {index.compression or 'none' for index in stats.chunk_indexes}
        for channel in stats.channels.values():
            if channel.topic not in topics:
                schema = stats.schemas.get(channel.schema_id)
                topics[channel.topic] = {'type': schema.name if schema else '', 'count': 0,
                                         'first_ns': None, 'last_ns': None}
    for topic, entry in topics.items():
        span = (entry['last_ns'] - entry['first_ns']) if entry['count'] > 1 else 0
        entry['rate_hz'] = (entry['count'] - 1) / (span * 1e-9) if span > 0 else 0.0
        # In sim time: distinct stamps over their span (a 250 Hz stream recorded in
        # lockstep is 250 Hz, whatever its wall rate; resends count once).
        seen = stamps.get(topic) or ()
        sim_span = (max(seen) - min(seen)) * 1e-9 if len(seen) > 1 else 0.0
        entry['sim_rate_hz'] = (len(seen) - 1) / sim_span if sim_span > 0 else None
        entry['stamps'] = len(seen)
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
    result['record'] = record(path)
    return result
