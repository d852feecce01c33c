"""
Write MCAP bags in rosbag2's layout (ros2 bag, Foxglove and rosbags open them).

The MCAP file follows rosbag2_storage_mcap (Jazzy): profile ``ros2``; one schema per
type (:mod:`quad_smc_nn.bag.schema`); channels with message encoding ``cdr`` and the
metadata ``offered_qos_profiles`` and ``topic_type_hash``; a ``rosbag2`` metadata
record at close; chunked, uncompressed by default. Writing needs only mcap and PyYAML.
"""

import errno
import os
import time
from typing import Dict, Optional, Sequence

from mcap.writer import CompressionType, Writer
from quad_smc_nn.bag.schema import (BagError, dump_yaml, message_definition, METADATA_FILE,
                                    METADATA_VERSION, ROS_DISTRO, split_type_name)
from quad_smc_nn.files import atomic_write

PROFILE = 'ros2'
LIBRARY = 'quad_smc_nn bag writer (mcap-python)'
COMPRESSIONS = {'none': CompressionType.NONE, 'zstd': CompressionType.ZSTD,
                'lz4': CompressionType.LZ4}
DEFAULT_CHUNK_SIZE = 1024 * 1024
RESERVE_FILE = '.reserve'  # the disk the finalization needs, held while recording
# Beyond one chunk, the room the finalization takes: the summary (about 100 B per chunk:
# 512 KiB cover a 5 GB bag of 1 MiB chunks), the records at close and metadata.yaml.
FINALIZATION_ROOM = 512 * 1024
RECORD = 'quad_smc_nn_record'  # the MCAP metadata record of what the recording lacks


class _Topic:
    __slots__ = ('name', 'type_name', 'qos', 'type_hash', 'channel_id', 'count')

    def __init__(self, name, type_name, qos, type_hash, channel_id):
        self.name, self.type_name, self.qos = name, type_name, qos
        self.type_hash, self.channel_id, self.count = type_hash, channel_id, 0


class _UnbufferedStream:
    """
    A file the mcap Writer writes through to the OS: each finished chunk survives kill -9.

    With a ``reserve`` it also holds that much disk in a file of its own beside it. The
    first write that fails (a full disk) deletes it and writes on into its room, once:
    the chunk in hand and the finalization (summary, records, metadata.yaml) then fit,
    and ``error`` says what happened; a second failure is raised.
    """

    def __init__(self, path: str, reserve_path: str = '', reserve: int = 0):
        self._raw = open(path, 'xb', buffering=0)
        self._reserve_path = ''
        self.error: Optional[OSError] = None
        self.reserve_error: Optional[OSError] = None  # the reserve could not be made
        if reserve > 0:
            try:
                fd = os.open(reserve_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
                try:
                    os.posix_fallocate(fd, 0, reserve)
                finally:
                    os.close(fd)
                self._reserve_path = reserve_path
            except OSError as error:
                self.reserve_error = error
                _remove(reserve_path)

    def write(self, data) -> int:
        view = memoryview(data)
        while view:
            try:
                view = view[self._raw.write(view):]
            except OSError as error:
                if self.error is not None or not self.release():
                    raise
                self.error = error  # the rest goes into the reserve's room
        return len(data)

    def release(self) -> bool:
        """Delete the reserve (its room is the finalization's); return whether there was one."""
        if not self._reserve_path:
            return False
        _remove(self._reserve_path)
        self._reserve_path = ''
        return True

    def tell(self) -> int:
        return self._raw.tell()

    def flush(self) -> None:
        """Do nothing: every write already reached the OS."""

    def close(self) -> None:
        self._raw.close()


def _remove(path: str) -> None:
    try:
        os.remove(path)
    except OSError:
        pass


class BagWriter:
    """
    Write a rosbag2-layout bag directory: ``<name>_0.mcap`` plus ``metadata.yaml``.

    The mcap Writer keeps the open chunk in memory and writes each finished chunk
    straight to the OS, so a killed recorder loses the open chunk (and what had not yet
    reached it) only. ``close`` (idempotent) writes the ``rosbag2`` metadata record, the
    summary and footer, then ``metadata.yaml``. A write that fails (a full disk) ends the
    writing: :meth:`write` returns False from then on, ``write_error`` says why, and the
    room held for it (``reserve``, by default one chunk and :data:`FINALIZATION_ROOM`)
    lets ``close`` finalize what was written.
    """

    def __init__(self, path: str, compression: str = 'none',
                 chunk_size: int = DEFAULT_CHUNK_SIZE, reserve: Optional[int] = None):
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
        if reserve is None:
            reserve = chunk_size + FINALIZATION_ROOM
        self._stream = _UnbufferedStream(self.mcap_path, os.path.join(self.path, RESERVE_FILE),
                                         reserve)
        self._writer = Writer(self._stream, chunk_size=chunk_size,
                              compression=COMPRESSIONS[compression])
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._schemas: Dict[str, int] = {}
        self._topics: Dict[str, _Topic] = {}
        self._start_ns: Optional[int] = None
        self._end_ns = 0
        self.closed = False
        self.write_error = ''  # why the writing ended early (a full disk), if it did
        self.finalized = False  # close() wrote the summary and footer
        self._broken = False  # a write failed inside a record: the file cannot be finished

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
              publish_time_ns: Optional[int] = None, sequence: int = 0) -> bool:
        """Write one CDR-serialized message of a registered topic; return False if it was not."""
        if self.closed or self.write_error:
            return False
        entry = self._topics[topic]
        if log_time_ns is None:
            log_time_ns = time.time_ns()
        if self._start_ns is None or log_time_ns < self._start_ns:
            self._start_ns = log_time_ns
        if log_time_ns > self._end_ns:
            self._end_ns = log_time_ns
        try:
            self._writer.add_message(
                channel_id=entry.channel_id, log_time=log_time_ns, data=data,
                publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
                sequence=sequence)
        except OSError as error:  # even the reserve's room was not enough
            self._broken = True
            self.write_error = _describe(error)
            return False
        entry.count += 1
        if self._stream.error is not None:  # written into the reserve's room: the last one
            self.write_error = _describe(self._stream.error)
        return True

    @property
    def counts(self) -> Dict[str, int]:
        """Return the number of messages written per topic."""
        return {name: entry.count for name, entry in self._topics.items()}

    @property
    def reserve_error(self) -> str:
        """Return why the room for the finalization could not be held ('' if it was)."""
        error = self._stream.reserve_error
        return _describe(error) if error is not None else ''

    def bag_metadata(self, custom_data: Optional[Dict[str, str]] = None) -> Dict:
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
            'custom_data': dict(custom_data) if custom_data else None,
            'ros_distro': ROS_DISTRO,
        }

    def flush(self) -> None:
        """End the open chunk now (it reaches the OS); the file stays open."""
        if not self.closed and not self.write_error:
            try:
                self._writer.flush()
            except OSError as error:
                self._broken, self.write_error = True, _describe(error)

    def close(self, record: Optional[Dict[str, str]] = None) -> bool:
        """
        Finalize the MCAP file and write metadata.yaml; return whether the file was finalized.

        ``record`` (strings): what the recording lacks, written as the MCAP metadata
        record :data:`RECORD` and as metadata.yaml's ``custom_data``. A file whose
        writing broke inside a record is left as it is: readers read it up to its last
        complete chunk.
        """
        if self.closed:
            return self.finalized
        self.closed = True
        metadata = self.bag_metadata(record)
        try:
            if not self._broken:
                if record:
                    self._writer.add_metadata(RECORD, dict(record))
                self._writer.add_metadata('rosbag2', {'serialized_metadata': dump_yaml(metadata),
                                                      'ROS_DISTRO': ROS_DISTRO})
                self._writer.finish()
                self.finalized = True
        except OSError as error:
            self.write_error = self.write_error or _describe(error)
        finally:
            self._stream.close()
            self._stream.release()
        try:
            atomic_write(os.path.join(self.path, METADATA_FILE),
                         dump_yaml({'rosbag2_bagfile_information': metadata}))
        except OSError as error:
            self.write_error = self.write_error or _describe(error)
        return self.finalized


def _describe(error: OSError) -> str:
    name = errno.errorcode.get(error.errno, '') if error.errno else ''
    return f'{error.strerror or error}{f" ({name})" if name else ""}'


# What the graph's bag takes, measured on its bags (MCAP record and index included): the
# six per-sample streams besides /clock 2,130 B per control sample, /clock 90 B per tick,
# a marker array 1,200 B (two writers), a path 60 B per pose. Paths and markers are
# counted at their sim-time rates, an upper bound for lockstep (wall-rate limited): a
# 60 s lockstep bag of 31.7 MB is estimated at 46 MB, a 15 s realtime one of 9.2 MB at
# 12.3 MB (with the finalization's room, held while recording).
SAMPLE_BYTES, TICK_BYTES, MARKER_BYTES, POSE_BYTES = 2130, 90, 1200, 60


def estimated_size(duration: float, control_rate: float, physics_rate: float,
                   realtime: bool, path_rate: float = 10.0, path_length: int = 300,
                   marker_rate: float = 20.0, chunk_size: int = DEFAULT_CHUNK_SIZE) -> int:
    """Return the bytes a flight's bag takes on disk, about, with the finalization's room."""
    samples = duration * control_rate + 1
    ticks = duration * (physics_rate if realtime else control_rate)
    n = duration * path_rate  # paths (at most: lockstep also keeps them to path_rate wall)
    poses = n * n / 2 if n <= path_length else path_length * (n - path_length / 2)
    paths = poses * POSE_BYTES
    markers = duration * marker_rate * 2 * MARKER_BYTES  # at most: wall rate, sim duration
    return int(samples * SAMPLE_BYTES + ticks * TICK_BYTES + paths + markers
               + chunk_size + FINALIZATION_ROOM)
