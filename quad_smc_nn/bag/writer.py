"""
Write MCAP bags in rosbag2's layout (ros2 bag, Foxglove and rosbags open them).

The MCAP file follows rosbag2_storage_mcap (Jazzy): profile ``ros2``; one schema per
type (:mod:`quad_smc_nn.bag.schema`); channels with message encoding ``cdr`` and the
metadata ``offered_qos_profiles`` and ``topic_type_hash``; a ``rosbag2`` metadata
record at close; chunked, uncompressed by default. Writing needs only mcap and PyYAML.
"""

import os
import time
from typing import Dict, Optional, Sequence

from mcap.writer import CompressionType, Writer
from quad_smc_nn.bag.schema import (BagError, dump_yaml, message_definition, METADATA_FILE,
                                    METADATA_VERSION, ROS_DISTRO, split_type_name)

PROFILE = 'ros2'
LIBRARY = 'quad_smc_nn bag writer (mcap-python)'
COMPRESSIONS = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
                'lz4': CompressionType.LZ4}
DEFAULT_CHUNK_SIZE = 1024 * 1024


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
            metadata={'offered_qos_profiles': dump_yaml(qos) if qos else '',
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
            self._writer.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(metadata),
                                                  'ROS_DISTRO': ROS_DISTRO})
            self._writer.finish()
        finally:
            self._stream.close()
        temporary = os.path.join(self.path, METADATA_FILE + '.tmp')
        with open(temporary, 'w', encoding='utf-8') as stream:
            stream.write(dump_yaml({'rosbag2_bagfile_information': metadata}))
        os.replace(temporary, os.path.join(self.path, METADATA_FILE))
