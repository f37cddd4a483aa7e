"""Every message type through BagWriter and back: our reader, rosbags (independent), mcap_ros2."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rclpy.serialization import serialize_message

from gyrocompass_sim.bag import metadata as metadata_mod
from gyrocompass_sim.bag import qos as qos_mod
from gyrocompass_sim.bag.check import EmbeddedDecoder
from gyrocompass_sim.bag.reader import BagReader
from tests.bag.samples import SAMPLE_TOPICS, samples
from gyrocompass_sim.bag.schema import message_definition, type_hash
from gyrocompass_sim.bag.writer import BagWriter
from gyrocompass_sim.sim.records import CONFIG_RECORD_NAME

from .compare import differences

ROUNDS = 30
CONFIG = {'latitude_deg': 60.0, 'model': 'koshlyakov', 'segments': [{'kind': 'turn'}],
          'seed': 7, 'nan_value': float('nan')}
# A best-effort topic, to see that each topic keeps its own QoS.
QOS = {topic: qos_mod.SENSOR_DATA if topic == '/gyrocompass/imu' else qos_mod.RELIABLE
       for topic in SAMPLE_TOPICS}


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """A bag holding ROUNDS messages of every type, the samples and their serialized bytes.

    The bytes are kept as written: rclpy's serializer leaves CDR padding uninitialised, so
    serializing a message again may give other padding bytes.
    """
    bag = tmp_path_factory.mktemp('roundtrip') / 'run'
    written = samples(ROUNDS)
    data = [serialize_message(s.message) for s in written]
    with BagWriter(bag, config=CONFIG) as writer:
        for topic, type_name in SAMPLE_TOPICS.items():
            writer.add_topic(topic, type_name, QOS[topic])
        for s, raw in zip(written, data):
            writer.write(s.topic, raw, s.stamp_ns, s.stamp_ns - 500)
    return bag, written, data


def test_our_reader_returns_every_message_unchanged_in_time_order(recorded):
    bag, written, data = recorded
    with BagReader(bag) as reader:
        read = list(reader.messages())
    assert [(m.topic, m.type_name, m.data, m.log_time_ns, m.publish_time_ns) for m in read] == [
        (s.topic, s.type_name, raw, s.stamp_ns, s.stamp_ns - 500)
        for s, raw in zip(written, data)]


@pytest.mark.parametrize('topic', list(SAMPLE_TOPICS))
def test_deserialized_messages_equal_the_written_ones(recorded, topic):
    bag, written, _ = recorded
    with BagReader(bag) as reader:
        got = [msg for _, msg in reader.deserialized([topic])]
    expected = [s.message for s in written if s.topic == topic]
    assert len(got) == len(expected) == ROUNDS
    assert [differences(e, g) for e, g in zip(expected, got)] == [[]] * ROUNDS


def test_rosbags_reads_and_decodes_every_message(recorded):
    """rosbags' AnyReader knows no custom type: it builds them from the MCAP schemas."""
    from rosbags.highlevel import AnyReader

    bag, written, _ = recorded
    expected = {s.stamp_ns: s.message for s in written}
    seen = 0
    with AnyReader([bag]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == SAMPLE_TOPICS
        for connection, timestamp, raw in reader.messages():
            decoded = reader.deserialize(raw, connection.msgtype)
            assert differences(expected[timestamp], decoded) == [], connection.topic
            seen += 1
    assert seen == len(written)


def test_rosbags_sees_the_qos_of_metadata_and_channels_as_one(recorded):
    """rosbags matches metadata.yaml's QoS with the channels' QoS; a mismatch yields no data."""
    from rosbags.highlevel import AnyReader

    bag, _, _ = recorded
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        reliability = {c.topic: c.ext.offered_qos_profiles[0].reliability.name
                       for c in reader.connections}
    assert counts == dict.fromkeys(SAMPLE_TOPICS, ROUNDS)
    assert reliability['/gyrocompass/imu'] == 'BEST_EFFORT'
    assert reliability['/gyrocompass/heading'] == 'RELIABLE'


def test_every_message_decodes_with_its_embedded_schema_alone(recorded):
    bag, written, _ = recorded
    expected = {s.stamp_ns: s.message for s in written}
    (path,) = sorted(bag.glob('*.mcap'))
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        decoders = {}
        for schema, channel, message in reader.iter_messages():
            decoder = decoders.setdefault(schema.id, EmbeddedDecoder(schema.name,
                                                                     schema.data.decode()))
            decoded, consumed = decoder.decode(message.data)
            assert consumed == len(message.data)
            assert differences(expected[message.log_time], decoded) == [], channel.topic


def test_mcap_file_layout_is_rosbag2s(recorded):
    bag, _, _ = recorded
    (path,) = sorted(bag.glob('*.mcap'))
    assert path.name == 'run_0.mcap'
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        header = reader.get_header()
        summary = reader.get_summary()
        records = {m.name: m.metadata for m in reader.iter_metadata()}
    assert header.profile == 'ros2' and header.library.startswith('gyrocompass_sim')
    assert {s.name: s.encoding for s in summary.schemas.values()} == {
        t: 'ros2msg' for t in SAMPLE_TOPICS.values()}
    for schema in summary.schemas.values():
        assert schema.data.decode() == message_definition(schema.name)
    for channel in summary.channels.values():
        assert channel.message_encoding == 'cdr'
        assert channel.metadata['topic_type_hash'] == type_hash(SAMPLE_TOPICS[channel.topic])
        assert channel.metadata['offered_qos_profiles'] == qos_mod.dump_profiles(
            [QOS[channel.topic]])
    assert all(c.compression == 'zstd' for c in summary.chunk_indexes)
    assert summary.statistics.message_count == ROUNDS * len(SAMPLE_TOPICS)
    assert set(records) == {CONFIG_RECORD_NAME, 'rosbag2'}
    assert records['rosbag2']['ROS_DISTRO'] == 'jazzy'
    embedded = yaml.safe_load(records['rosbag2']['serialized_metadata'])
    on_disk = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert embedded == on_disk


def test_config_record_holds_every_parameter_as_json(recorded):
    bag, _, _ = recorded
    with BagReader(bag) as reader:
        config = reader.config
        raw = reader.records[CONFIG_RECORD_NAME]
    assert raw['latitude_deg'] == '60.0' and raw['segments'] == '[{"kind": "turn"}]'
    assert set(config) == set(CONFIG) and math.isnan(config.pop('nan_value'))
    assert config == {k: v for k, v in CONFIG.items() if k != 'nan_value'}


def test_metadata_yaml_is_version_9_with_the_qos_as_a_sequence(recorded):
    bag, written, _ = recorded
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    assert info['ros_distro'] == 'jazzy'
    assert info['compression_format'] == '' and info['compression_mode'] == ''
    assert info['relative_file_paths'] == ['run_0.mcap']
    assert info['message_count'] == len(written)
    start = min(s.stamp_ns for s in written)
    end = max(s.stamp_ns for s in written)
    assert info['starting_time'] == {'nanoseconds_since_epoch': start}
    assert info['duration'] == {'nanoseconds': end - start}
    assert info['files'] == [{'path': 'run_0.mcap',
                              'starting_time': {'nanoseconds_since_epoch': start},
                              'duration': {'nanoseconds': end - start},
                              'message_count': len(written)}]
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    heading = topics['/gyrocompass/heading']
    assert heading['message_count'] == ROUNDS
    assert heading['topic_metadata']['type'] == 'gyrocompass_msgs/msg/Heading'
    assert heading['topic_metadata']['serialization_format'] == 'cdr'
    assert heading['topic_metadata']['offered_qos_profiles'] == [{
        'history': 'unknown', 'depth': 0, 'reliability': 'reliable', 'durability': 'volatile',
        'deadline': {'sec': 9223372036, 'nsec': 854775807},
        'lifespan': {'sec': 9223372036, 'nsec': 854775807},
        'liveliness': 'automatic',
        'liveliness_lease_duration': {'sec': 9223372036, 'nsec': 854775807},
        'avoid_ros_namespace_conventions': False}]
    assert heading['topic_metadata']['type_description_hash'].startswith('RIHS01_')


def _write_heading_bag(path: Path, count: int, period_ns: int, **kwargs) -> None:
    with BagWriter(path, **kwargs) as writer:
        writer.add_topic('/gyrocompass/heading', 'gyrocompass_msgs/msg/Heading')
        for s in samples(count, period_ns=period_ns,
                         topic_types={'/gyrocompass/heading': 'gyrocompass_msgs/msg/Heading'}):
            writer.write(s.topic, serialize_message(s.message), s.stamp_ns)


def test_split_by_duration_gives_files_shorter_than_the_limit(tmp_path):
    # 100 messages 0.1 s apart, split every 2.5 s: files of 25 messages spanning 2.4 s.
    _write_heading_bag(tmp_path / 'b', 100, 100_000_000, split_max_duration_ns=2_500_000_000)
    meta = metadata_mod.read(tmp_path / 'b')
    assert meta.relative_file_paths == tuple(f'b_{i}.mcap' for i in range(4))
    assert [f.message_count for f in meta.files] == [25] * 4
    assert all(f.duration_ns == 2_400_000_000 for f in meta.files)
    with BagReader(tmp_path / 'b') as reader:
        times = [m.log_time_ns for m in reader.messages()]
    assert times == sorted(times) and len(times) == 100
    from rosbags.highlevel import AnyReader

    with AnyReader([tmp_path / 'b']) as reader:
        assert [t for _, t, _ in reader.messages()] == times


def test_a_config_learnt_after_a_split_describes_the_whole_bag(tmp_path):
    with BagWriter(tmp_path / 'b', split_max_duration_ns=1_000_000_000) as writer:
        writer.add_topic('/gyrocompass/heading', 'gyrocompass_msgs/msg/Heading')
        for k in range(30):
            if k == 15:
                writer.set_config({'seed': 5})
            writer.write('/gyrocompass/heading', b'\x00\x01\x00\x00' + bytes(41),
                         k * 100_000_000)
    with BagReader(tmp_path / 'b') as reader:
        assert len(reader.files) == 3
        assert reader.config == {'seed': 5}
        assert CONFIG_RECORD_NAME not in reader.files[0].metadata_records()
        assert CONFIG_RECORD_NAME in reader.files[2].metadata_records()


def test_writing_to_an_unknown_topic_or_after_close_is_an_error(tmp_path):
    from gyrocompass_sim.bag.errors import BagError, BagExistsError, UnknownTopicError

    writer = BagWriter(tmp_path / 'b')
    writer.add_topic('/gyrocompass/heading', 'gyrocompass_msgs/msg/Heading')
    with pytest.raises(UnknownTopicError):
        writer.write('/gyrocompass/imu', b'\x00\x01\x00\x00', 1)
    writer.close()
    with pytest.raises(BagError):
        writer.write('/gyrocompass/heading', b'\x00\x01\x00\x00', 2)
    with pytest.raises(BagExistsError):
        BagWriter(tmp_path / 'b')


def test_split_by_size_keeps_files_near_the_limit(tmp_path):
    limit = 4096
    _write_heading_bag(tmp_path / 'b', 400, 100_000_000, split_max_bytes=limit)
    meta = metadata_mod.read(tmp_path / 'b')
    sizes = [(tmp_path / 'b' / p).stat().st_size for p in meta.relative_file_paths]
    assert len(sizes) > 2 and sum(f.message_count for f in meta.files) == 400
    # A file ends at the first chunk boundary past the limit: it overshoots by less than one
    # chunk (at most `limit` uncompressed bytes) plus its summary and rosbag2 record.
    summary_allowance = 6000
    assert all(size < 2 * limit + summary_allowance for size in sizes)


@pytest.mark.parametrize('interval_ns', [250_000_000, 1_000_000_000])
def test_chunks_span_at_most_the_flush_interval(tmp_path, interval_ns):
    # The message that reaches the interval ends its chunk, so a chunk in progress (what a
    # killed writer loses) always spans less than the interval.
    _write_heading_bag(tmp_path / 'b', 100, 10_000_000, flush_interval_ns=interval_ns)
    with open(tmp_path / 'b' / 'b_0.mcap', 'rb') as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    assert len(chunks) == math.ceil(100 * 10_000_000 / interval_ns)
    assert all(c.message_end_time - c.message_start_time <= interval_ns for c in chunks)



@pytest.mark.parametrize('max_messages', [1, 7, 40])
def test_chunks_hold_at_most_chunk_max_messages(tmp_path, max_messages):
    # 100 messages within one flush interval: only the message limit ends chunks, and the
    # last one ends with the file.
    _write_heading_bag(tmp_path / 'b', 100, 1_000, chunk_max_messages=max_messages)
    with open(tmp_path / 'b' / 'b_0.mcap', 'rb') as stream:
        summary = make_reader(stream).get_summary()
    assert len(summary.chunk_indexes) == math.ceil(100 / max_messages)
    assert summary.statistics.message_count == 100


# Messages 1 us apart, chunks of 4; with splits every 25 us the second file starts at message 25,
# and its first chunk ends at message 28.
@pytest.mark.parametrize('split_max_duration_ns, complete, files', [
    (0, [3, 7, 11, 15, 19, 23, 27], 1),
    (25_000, [3, 7, 11, 15, 19, 23, 28], 2),
])
def test_write_says_when_its_message_is_in_a_complete_chunk(tmp_path, split_max_duration_ns, complete, files):
    # write() is True exactly for the message that ended its chunk; chunks_ended counts every
    # time all earlier messages reached the OS: chunk ends and file ends.
    with BagWriter(tmp_path / 'b', chunk_max_messages=4, split_max_duration_ns=split_max_duration_ns) as writer:
        writer.add_topic('/gyrocompass/heading', 'gyrocompass_msgs/msg/Heading')
        returned, ended = [], []
        for s in samples(30, period_ns=1_000, topic_types={'/gyrocompass/heading': 'gyrocompass_msgs/msg/Heading'}):
            returned.append(writer.write(s.topic, serialize_message(s.message), s.stamp_ns))
            ended.append(writer.chunks_ended)
    assert [k for k, done in enumerate(returned) if done] == complete
    assert ended[-1] == len(complete) + files - 1
    assert len(list((tmp_path / 'b').glob('b_*.mcap'))) == files
