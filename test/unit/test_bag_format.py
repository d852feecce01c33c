"""The bag layout, checked without DDS: schemas, the writer, three readers, crashes."""

import os
from pathlib import Path

from bag_harness import check_message, index_of, make_message, TOPICS, VENV
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
import pytest
from quad_smc_nn.bag import reader as bag_reader, schema as bag_schema, writer as bag_writer
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
import yaml

os.environ.setdefault('AMENT_PREFIX_PATH', str(VENV))
SHARE = VENV / 'share'
COUNT = 40
QOS_KEYS = {'history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan',
            'liveliness', 'liveliness_lease_duration', 'avoid_ros_namespace_conventions'}


def installed(name: str) -> str:
    package, kind = name.split('/')
    return (SHARE / package / 'msg' / f'{kind}.msg').read_text()


def expected(root: str, dependencies) -> str:
    """Build rosbag2's text by hand: root text, then a newline, 80 '=', 'MSG: name', text."""
    package, _, kind = root.split('/')
    text = installed(f'{package}/{kind}')
    for name in dependencies:
        text += '\n' + '=' * 80 + '\nMSG: ' + name + '\n' + installed(name)
    return text


# Dependencies in rosbag2's order (each type's field types sorted, depth first, each once),
# written out by hand from the .msg files.
SCHEMAS = {
    'nav_msgs/msg/Odometry': [
        'geometry_msgs/PoseWithCovariance', 'geometry_msgs/Pose', 'geometry_msgs/Point',
        'geometry_msgs/Quaternion', 'geometry_msgs/TwistWithCovariance', 'geometry_msgs/Twist',
        'geometry_msgs/Vector3', 'std_msgs/Header', 'builtin_interfaces/Time'],
    'geometry_msgs/msg/WrenchStamped': [
        'geometry_msgs/Wrench', 'geometry_msgs/Vector3', 'std_msgs/Header',
        'builtin_interfaces/Time'],
    # Unqualified field types (same package): MultiArrayLayout, MultiArrayDimension.
    'std_msgs/msg/Float64MultiArray': ['std_msgs/MultiArrayLayout',
                                       'std_msgs/MultiArrayDimension'],
    # MultiDOFJointTrajectoryPoint[] points: unqualified array type.
    'trajectory_msgs/msg/MultiDOFJointTrajectory': [
        'std_msgs/Header', 'builtin_interfaces/Time',
        'trajectory_msgs/MultiDOFJointTrajectoryPoint', 'builtin_interfaces/Duration',
        'geometry_msgs/Transform', 'geometry_msgs/Quaternion', 'geometry_msgs/Vector3',
        'geometry_msgs/Twist'],
    'rosgraph_msgs/msg/Clock': ['builtin_interfaces/Time'],
}


@pytest.mark.parametrize('type_name', sorted(SCHEMAS))
def test_schema_text_is_rosbag2_layout_of_installed_msg_files(type_name):
    assert bag_schema.message_definition(type_name) == expected(type_name, SCHEMAS[type_name])
    # rosbags parses it to exactly its own Jazzy definitions.
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    for name, definition in get_types_from_msg(bag_schema.message_definition(type_name),
                                               type_name).items():
        assert definition == jazzy.fielddefs[name], name


def test_dependencies_keep_constants_comments_and_array_forms():
    text = ('# a comment naming geometry_msgs/Point\n'
            'uint8 MODE_A=1  # constant\n'
            'Header header\n'
            'geometry_msgs/Point[] points\n'
            'geometry_msgs/Vector3[<=3] bounded\n'
            'builtin_interfaces/Time[2] fixed\n'
            'string<=8 name\n'
            'float64[9] covariance\n')
    assert bag_schema.msg_dependencies(text, 'pkg') == [
        'builtin_interfaces/Time', 'geometry_msgs/Point', 'geometry_msgs/Vector3',
        'pkg/Header']


def test_default_qos_profile_has_every_key_rosbags_needs():
    profile = bag_schema.qos_profile_dict()
    assert set(profile) == QOS_KEYS
    assert profile['deadline'] == {'sec': 9223372036, 'nsec': 854775807}


def serialize(topic, i):
    from rclpy.serialization import serialize_message
    return serialize_message(make_message(topic, i))


def write_bag(path, compression='none', chunk_size=4096, close=True):
    writer = bag_writer.BagWriter(str(path), compression=compression, chunk_size=chunk_size)
    for topic, (type_name, _) in TOPICS.items():
        writer.add_topic(topic, type_name, [bag_schema.qos_profile_dict()],
                         'RIHS01_' + '0' * 64)
    for i in range(COUNT):
        for k, topic in enumerate(TOPICS):
            log_time = 1_000_000_000_000 + i * 4_000_000 + k
            writer.write(topic, serialize(topic, i), log_time, log_time - 1000)
    if close:
        writer.close()
        writer.close()  # idempotent
    return writer


@pytest.mark.parametrize('compression', ['none', 'zstd', 'lz4'])
def test_writer_output_reads_back_with_mcap_mcap_ros2_and_rosbags(tmp_path, compression):
    path = tmp_path / 'run'
    write_bag(path, compression)
    assert sorted(os.listdir(path)) == ['metadata.yaml', 'run_0.mcap']
    with open(path / 'run_0.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == COUNT * len(TOPICS)
        assert {c.compression for c in summary.chunk_indexes} == {
            '' if compression == 'none' else compression}
        for schema in summary.schemas.values():
            assert schema.encoding == 'ros2msg'
            assert schema.data.decode() == bag_schema.message_definition(schema.name)
        for channel in summary.channels.values():
            assert channel.message_encoding == 'cdr'
            assert set(yaml.safe_load(channel.metadata['offered_qos_profiles'])[0]) == QOS_KEYS
            assert channel.metadata['topic_type_hash'].startswith('RIHS01_')
        seen = 0
        for _, channel, message, decoded in reader.iter_decoded_messages():
            check_message(channel.topic, decoded, index_of(channel.topic, decoded))
            assert message.publish_time == message.log_time - 1000
            seen += 1
        assert seen == COUNT * len(TOPICS)
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        assert metadata['rosbag2']['ROS_DISTRO'] == 'jazzy'
        info = yaml.safe_load(metadata['rosbag2']['serialized_metadata'])
        assert info['message_count'] == COUNT * len(TOPICS)
    store = get_typestore(Stores.EMPTY)
    with Reader(path) as reader:
        assert reader.message_count == COUNT * len(TOPICS)
        for connection in reader.connections:
            store.register(get_types_from_msg(connection.msgdef.data, connection.msgtype))
            assert connection.msgcount == COUNT
        for connection, _, raw in reader.messages():
            msg = store.deserialize_cdr(raw, connection.msgtype)
            check_message(connection.topic, msg, index_of(connection.topic, msg))
    decoded = list(bag_reader.read_messages(str(path), topics=['/quad/odom']))
    assert [index_of('/quad/odom', m[4]) for m in decoded] == list(range(COUNT))


def test_unclosed_writer_file_gives_its_finished_chunks(tmp_path):
    # The state a kill -9 leaves: the open chunk is only in memory.
    writer = write_bag(tmp_path / 'crash', chunk_size=2048, close=False)
    path = Path(writer.mcap_path)
    info = bag_reader.summary(str(tmp_path / 'crash'))
    assert not info['finalized']
    total = COUNT * len(TOPICS)
    smallest = min(len(serialize(t, 0)) for t in TOPICS) + 31  # Message record overhead
    assert total - 2048 // smallest - 1 <= info['message_count'] < total
    got = [index_of(t, m) for t, _, _, _, m in bag_reader.read_messages(str(path), ['/quad/odom'])]
    assert got == list(range(len(got)))
    writer.close()
    assert bag_reader.summary(str(path))['finalized']


def test_summary_of_a_truncated_finalized_file(tmp_path):
    write_bag(tmp_path / 'cut', chunk_size=2048)
    data = (tmp_path / 'cut' / 'cut_0.mcap').read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) * 2 // 3])
    info = bag_reader.summary(str(cut))
    assert not info['finalized'] and 0 < info['message_count'] < COUNT * len(TOPICS)


def test_writer_refuses_a_non_empty_directory(tmp_path):
    (tmp_path / 'file').write_text('x')
    with pytest.raises(bag_schema.BagError, match='not an empty directory'):
        bag_writer.BagWriter(str(tmp_path))
    with pytest.raises(bag_schema.BagError, match='compression'):
        bag_writer.BagWriter(str(tmp_path / 'new'), compression='bz2')


def _library_messages(path, ordered):
    """Return the mcap library's own reading: (topic, type, log time, publish time, data)."""
    with open(path, 'rb') as stream:
        if ordered:
            return [(c.topic, s.name, m.log_time, m.publish_time, m.data)
                    for s, c, m in make_reader(stream).iter_messages(log_time_order=True)]
    out, channels, schemas = [], {}, {}
    with open(path, 'rb') as stream:
        records = StreamReader(stream).records
        while True:
            try:
                record = next(records)
            except (StopIteration, McapError, EOFError):
                return out  # the end, or a record cut short (a crashed recording)
            if isinstance(record, Schema):
                schemas[record.id] = record.name
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                channel = channels[record.channel_id]
                out.append((channel.topic, schemas[channel.schema_id], record.log_time,
                            record.publish_time, record.data))


def _shuffled_bag(path, chunk_size):
    """Write a bag whose log times are not in file order (a recorder takes topics in turns)."""
    writer = bag_writer.BagWriter(str(path), compression='none', chunk_size=chunk_size)
    for topic, (type_name, _) in TOPICS.items():
        writer.add_topic(topic, type_name, [bag_schema.qos_profile_dict()],
                         'RIHS01_' + '0' * 64)
    for i in range(COUNT):
        for k, topic in enumerate(TOPICS):
            log_time = 1_000_000_000_000 + ((i * 7919) % COUNT) * 4_000_000 + (k % 2) * 10
            writer.write(topic, serialize(topic, i), log_time, log_time - 1000)
    writer.close()


@pytest.mark.parametrize('compression', ['none', 'zstd', 'lz4'])
@pytest.mark.parametrize('ordered', [True, False])
def test_the_reader_gives_what_the_mcap_library_reads(tmp_path, compression, ordered):
    # The record scan (uncompressed chunks) or the library (compressed), same messages.
    write_bag(tmp_path / 'run', compression, chunk_size=2048)
    _shuffled_bag(tmp_path / 'shuffled', chunk_size=1500)
    for path in (tmp_path / 'run' / 'run_0.mcap', tmp_path / 'shuffled' / 'shuffled_0.mcap'):
        ours = [tuple(m) for m in bag_reader.iter_raw(str(path), ordered=ordered)]
        assert ours == _library_messages(path, ordered)
        assert len(ours) == COUNT * len(TOPICS)
    assert (bag_reader._scan(str(tmp_path / 'run' / 'run_0.mcap')) is None) == (
        compression != 'none')  # compressed chunks are left to the library


def test_the_reader_of_a_crashed_recording_ends_at_its_last_complete_chunk(tmp_path):
    write_bag(tmp_path / 'cut', chunk_size=2048)
    data = (tmp_path / 'cut' / 'cut_0.mcap').read_bytes()
    chunk_ends = [end for opcode, _, end in bag_reader._records(memoryview(data), 8, len(data))
                  if opcode == 0x06]
    assert len(chunk_ends) > 4
    # Anywhere in the file, and one byte short of a whole chunk.
    for size in (len(data) // 5, len(data) // 2, len(data) * 77 // 100, chunk_ends[3] - 1):
        cut = tmp_path / f'cut-{size}.mcap'
        cut.write_bytes(data[:size])
        ours = [tuple(m) for m in bag_reader.iter_raw(str(cut))]
        assert ours == _library_messages(cut, ordered=False) and 0 < len(ours)
        assert bag_reader.summary(str(cut))['message_count'] == len(ours)
