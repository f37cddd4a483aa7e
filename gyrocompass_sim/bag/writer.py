"""Writing bags in the rosbag2 (Jazzy) MCAP layout.

A bag is a directory ``NAME/`` holding ``NAME_0.mcap`` (``NAME_1.mcap``, ... after splits) and,
once the writer is closed, ``metadata.yaml``. Each MCAP file has

* profile ``ros2``; one ``ros2msg`` schema per type, holding the full concatenated definition
  (:mod:`gyrocompass_sim.bag.schema`); one ``cdr`` channel per topic, with channel metadata
  ``offered_qos_profiles`` (the YAML string rosbag2 writes, the same profiles as metadata.yaml)
  and ``topic_type_hash`` (RIHS01);
* zstd-compressed chunks with message indexes, statistics, chunk/metadata indexes and summary
  offsets (the mcap writer's defaults);
* a metadata record ``gyrocompass_sim.config`` right after the header, holding the simulation
  configuration: one entry per parameter, the key being the parameter name and the value its
  JSON text (``json.dumps``; non-finite floats as ``NaN``/``Infinity``);
* a metadata record ``rosbag2`` before the summary, keys ``serialized_metadata`` (the bag
  description as metadata.yaml holds it, without the top-level key, as of this file's close)
  and ``ROS_DISTRO``.

Durability: the writer ends the chunk in progress (and hands it to the OS) whenever it holds
``flush_interval_ns`` of message log time, ``chunk_size`` bytes or ``chunk_max_messages``
messages; :meth:`BagWriter.flush_if_due` does the same from a timer when messages stop coming.
A killed writer therefore loses at most the chunk in progress, and ``gyrocompass check
--salvage`` rebuilds the rest. :attr:`BagWriter.chunks_ended` counts the chunks handed to the
OS, so that a recorder can tell its publishers what is on disk.

Splitting: a new file starts before a message whose log time is ``split_max_duration_ns`` or
more after the first message of the current file, or at the first chunk boundary at which the
current file holds ``split_max_bytes`` or more (so a file exceeds it by less than a chunk).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any, Iterable, Mapping

import mcap
from mcap.writer import CompressionType, Writer

import gyrocompass_sim
from gyrocompass_sim.bag import metadata as metadata_mod
from gyrocompass_sim.bag import qos as qos_mod
from gyrocompass_sim.bag import schema as schema_mod
from gyrocompass_sim.bag.errors import BagError, BagExistsError, UnknownTopicError
from gyrocompass_sim.bag.metadata import BagMetadata, FileInfo, TopicInfo
from gyrocompass_sim.bag.profile import MESSAGE_ENCODING, PROFILE, ROSBAG2_RECORD_NAME, SCHEMA_ENCODING
from gyrocompass_sim.sim.records import CONFIG_RECORD_NAME, config_record_name
from gyrocompass_sim.bag.qos import QosProfile

LIBRARY = f'gyrocompass_sim {gyrocompass_sim.__version__} (mcap-python {mcap.__version__})'

# Opcode, record length, channel id, sequence, log and publish time of an MCAP Message record.
_MESSAGE_RECORD_OVERHEAD_BYTES = 1 + 8 + 2 + 4 + 8 + 8
_NEVER = 2**64  # later than any uint64 log time


def _json_default(value: Any) -> Any:
    if hasattr(value, 'tolist'):  # numpy scalars and arrays
        return value.tolist()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return dataclasses.asdict(value)
    if isinstance(value, (set, frozenset)):
        return sorted(value)
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f'configuration value {value!r} of type {type(value).__name__} '
                    'cannot be stored as JSON')


def encode_config(config: Mapping[str, object]) -> dict[str, str]:
    """The ``gyrocompass_sim.config`` record's map: parameter name -> JSON text of its value."""
    return {str(name): json.dumps(value, default=_json_default, sort_keys=True)
            for name, value in config.items()}


# What a configuration record may hold, checked before a value is decoded: the simulation's own
# is about 4 KiB (some 60 parameters); a value nests no deeper than a list.
MAX_CONFIG_RECORD_CHARS = 1 << 20
MAX_CONFIG_VALUE_CHARS = 1 << 16
MAX_CONFIG_NESTING = 8


def decode_config(record: Mapping[str, str]) -> dict[str, object]:
    """The inverse of :func:`encode_config`.

    Raises:
        BagError: (one line) for a value that is not JSON, and, before anything is decoded, for
            a record over MAX_CONFIG_RECORD_CHARS in all, a name or value over
            MAX_CONFIG_VALUE_CHARS, or a value nested deeper than MAX_CONFIG_NESTING.
    """
    total = sum(len(name) + len(text) for name, text in record.items())
    if total > MAX_CONFIG_RECORD_CHARS:
        raise BagError(f'the {CONFIG_RECORD_NAME} record holds {total} characters; at most '
                       f'{MAX_CONFIG_RECORD_CHARS} are read')
    out = {}
    for name, text in record.items():
        shown = repr(name[:40]) + ('...' if len(name) > 40 else '')
        if len(name) > MAX_CONFIG_VALUE_CHARS or len(text) > MAX_CONFIG_VALUE_CHARS:
            raise BagError(f'the {CONFIG_RECORD_NAME} record holds a name or value of {max(len(name), len(text))} '
                           f'characters at {shown}; at most {MAX_CONFIG_VALUE_CHARS} are read')
        if max(text.count('['), text.count('{')) > MAX_CONFIG_NESTING and _nesting(text) > MAX_CONFIG_NESTING:
            raise BagError(f'the {CONFIG_RECORD_NAME} record holds a value for {shown} nested deeper than '
                           f'{MAX_CONFIG_NESTING} levels')
        try:
            out[name] = json.loads(text)
        except ValueError:
            raise BagError(f'the {CONFIG_RECORD_NAME} record holds a value for {shown} that is not JSON: '
                           f'{text[:40]!r}') from None
    return out


def _nesting(text: str) -> int:
    """How deep the JSON text's arrays and objects nest (brackets inside strings not counted)."""
    depth = deepest = 0
    in_string = escaped = False
    for c in text:
        if in_string:
            if escaped:
                escaped = False
            elif c == '\\':
                escaped = True
            elif c == '"':
                in_string = False
        elif c == '"':
            in_string = True
        elif c in '[{':
            depth += 1
            deepest = max(deepest, depth)
        elif c in ']}':
            depth -= 1
    return deepest


@dataclasses.dataclass(frozen=True)
class _Topic:
    name: str
    type_name: str
    offered_qos_profiles: tuple[QosProfile, ...]
    type_hash: str
    schema_text: str


class _File:
    """One MCAP file being written."""

    def __init__(self, path: Path, chunk_size: int, compression: CompressionType) -> None:
        self.path = path
        self.stream = open(path, 'xb')  # noqa: SIM115 - closed in close()
        # Chunks are ended by BagWriter, never by the mcap writer's own size rule.
        # The data-section CRC covers what the chunk CRCs do not (chunk headers, message indexes).
        self.mcap = Writer(self.stream, chunk_size=_NEVER, compression=compression, enable_data_crcs=True)
        self.mcap.start(profile=PROFILE, library=LIBRARY)
        self.chunk_size = chunk_size
        self.schema_ids: dict[str, int] = {}
        self.channel_ids: dict[str, int] = {}
        self.counts: dict[int, int] = {}
        self.first_ns = _NEVER
        self.last_ns = -1
        self.message_count = 0

    def info(self) -> FileInfo:
        if not self.message_count:
            return FileInfo(self.path.name, 0, 0, 0)
        return FileInfo(self.path.name, self.first_ns, self.last_ns - self.first_ns,
                        self.message_count)


class BagWriter:
    """Writes a bag directory (see the module documentation for the layout).

    Args:
        bag_dir: the bag directory; created, and must not hold files yet.
        config: the simulation's parameters (name -> JSON-serialisable value), stored in
            every file as the ``gyrocompass_sim.config`` metadata record; None stores none.
        split_max_bytes: start a new file once a file holds this many bytes (0: never).
        split_max_duration_ns: start a new file once a file spans this much log time
            (0: never).
        flush_interval_ns: end the chunk in progress once it spans this much log time.
        chunk_size: end the chunk in progress once it holds this many uncompressed bytes.
        chunk_max_messages: end the chunk in progress once it holds this many messages
            (0: no limit).
        compression: chunk compression, ``zstd`` (rosbag2's choice for MCAP), ``lz4`` or
            ``none``.
        metadata_records: further MCAP metadata records (name -> map) written at the start
            of every file, as they are (salvage uses it to keep the records of the original).
        name: the stem of the file names (``<name>_0.mcap``); default: the directory's name.
    """

    def __init__(self, bag_dir: Path | str, *, config: Mapping[str, object] | None = None,
                 split_max_bytes: int = 0, split_max_duration_ns: int = 0,
                 flush_interval_ns: int = 1_000_000_000, chunk_size: int = 1 << 20,
                 chunk_max_messages: int = 0, compression: str = 'zstd',
                 metadata_records: Mapping[str, Mapping[str, str]] | None = None,
                 name: str | None = None) -> None:
        if split_max_bytes < 0 or split_max_duration_ns < 0:
            raise ValueError('split limits must be >= 0 (0 means no split)')
        if flush_interval_ns <= 0 or chunk_size <= 0 or chunk_max_messages < 0:
            raise ValueError('flush_interval_ns and chunk_size must be > 0, chunk_max_messages >= 0')
        compressions = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                        'none': CompressionType.NONE}
        if compression not in compressions:
            raise ValueError(f'compression {compression!r} is not one of {sorted(compressions)}')
        self.bag_dir = Path(bag_dir)
        if self.bag_dir.exists() and (not self.bag_dir.is_dir() or any(self.bag_dir.iterdir())):
            raise BagExistsError(f'{self.bag_dir} already exists and is not an empty directory')
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        self._name = name if name is not None else self.bag_dir.name
        self._records: dict[str, dict[str, str]] = {}
        if config is not None:
            self._records[CONFIG_RECORD_NAME] = encode_config(config)
        for record_name, record in (metadata_records or {}).items():
            if record_name == ROSBAG2_RECORD_NAME or (record_name == CONFIG_RECORD_NAME
                                                      and config is not None):
                raise ValueError(f'metadata record {record_name!r} is written by the writer')
            self._records[record_name] = {str(k): str(v) for k, v in record.items()}
        self._split_max_bytes = split_max_bytes
        self._split_max_duration_ns = split_max_duration_ns
        self._flush_interval_ns = flush_interval_ns
        self._chunk_size = min(chunk_size, split_max_bytes) if split_max_bytes else chunk_size
        self._chunk_max_messages = chunk_max_messages or _NEVER
        self._chunks_ended = 0
        self._compression = compressions[compression]
        self._topics: dict[str, _Topic] = {}
        self._topic_counts: dict[str, int] = {}
        self._finished: list[FileInfo] = []
        self._file: _File | None = None
        self._closed = False
        self._open_file()

    # --- public API -----------------------------------------------------------------------

    def add_topic(self, name: str, type_name: str,
                  qos: QosProfile | Iterable[QosProfile] = qos_mod.RELIABLE, *,
                  type_hash: str | None = None, schema_text: str | None = None) -> None:
        """Register a topic before writing to it.

        Args:
            name: the topic's absolute name.
            type_name: ``pkg/msg/Type``.
            qos: the profile(s) the topic's publishers offer.
            type_hash: RIHS01 hash; default: the installed type's.
            schema_text: full ``ros2msg`` definition; default: the installed type's.
        """
        self._check_open()
        if not name.startswith('/'):
            raise ValueError(f'topic {name!r} must be an absolute name')
        type_name = schema_mod.full_type_name(type_name)
        profiles = (qos,) if isinstance(qos, QosProfile) else tuple(qos)
        topic = _Topic(
            name=name, type_name=type_name, offered_qos_profiles=profiles,
            type_hash=type_hash if type_hash is not None else schema_mod.type_hash(type_name),
            schema_text=(schema_text if schema_text is not None
                         else schema_mod.message_definition(type_name)))
        known = self._topics.get(name)
        if known is not None:
            if known != topic:
                raise BagError(f'topic {name} is already registered as {known.type_name} '
                               'with other QoS, hash or definition')
            return
        self._topics[name] = topic
        self._topic_counts[name] = 0
        assert self._file is not None
        self._register(self._file, topic)

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None, sequence: int = 0) -> bool:
        """Write one serialized (CDR) message; ``log_time_ns`` is the receive time.

        Returns whether the message is in a complete chunk already (this write ended its chunk).
        """
        if log_time_ns >= self._split_deadline_ns:
            self._split_for(log_time_ns)
        file = self._file
        try:
            channel_id = file.channel_ids[topic]
        except (KeyError, AttributeError):
            self._check_open()
            raise UnknownTopicError(f'topic {topic} was not added to the bag') from None
        file.mcap.add_message(channel_id, log_time_ns, data,
                              log_time_ns if publish_time_ns is None else publish_time_ns,
                              sequence)
        file.counts[channel_id] += 1
        file.message_count += 1
        if log_time_ns < file.first_ns:
            file.first_ns = log_time_ns
            if self._split_max_duration_ns:
                self._split_deadline_ns = log_time_ns + self._split_max_duration_ns
        if log_time_ns > file.last_ns:
            file.last_ns = log_time_ns
        if not self._chunk_open:
            self._chunk_open = True
            self._flush_deadline_ns = log_time_ns + self._flush_interval_ns
        self._pending_bytes += len(data) + _MESSAGE_RECORD_OVERHEAD_BYTES
        self._pending_messages += 1
        if self._pending_bytes >= self._chunk_size or log_time_ns >= self._flush_deadline_ns or \
                self._pending_messages >= self._chunk_max_messages:
            self._end_chunk()
            return True
        return False

    def flush(self) -> None:
        """End the chunk in progress now and hand the file's bytes to the OS."""
        self._check_open()
        self._end_chunk()

    def add_metadata(self, name: str, record: Mapping[str, str]) -> None:
        """Write a metadata record into the current file now, and into every later file.

        For what becomes known only while recording (e.g. a recorder fetching the simulation's
        parameters). A name is written once; adding it again with another map is an error.
        """
        self._check_open()
        if name == ROSBAG2_RECORD_NAME:
            raise ValueError(f'metadata record {name!r} is written by the writer')
        record = {str(k): str(v) for k, v in record.items()}
        known = self._records.get(name)
        if known is not None:
            if known != record:
                raise BagError(f'metadata record {name!r} was already written otherwise')
            return
        self._records[name] = record
        assert self._file is not None
        self._file.mcap.add_metadata(name, record)

    def set_config(self, config: Mapping[str, object], namespace: str = '/') -> None:
        """Store the configuration of the compass in ``namespace`` (when it was not known at construction)."""
        self.add_metadata(config_record_name(namespace), encode_config(config))

    def split(self) -> None:
        """Start the next file now (unless the current one holds no message yet)."""
        self._check_open()
        self._split_for(0)

    def flush_if_due(self, now_ns: int) -> bool:
        """End the chunk in progress if its first message is a flush interval older than now.

        For a recorder's timer, so that a chunk does not stay open while no message comes.
        Returns whether a chunk was ended.
        """
        if self._chunk_open and now_ns >= self._flush_deadline_ns:
            self._end_chunk()
            return True
        return False

    def close(self) -> BagMetadata:
        """Finish the current file (summary, footer) and write metadata.yaml; idempotent."""
        if self._closed:
            return self.metadata()
        self._finish_file()
        self._closed = True
        meta = self.metadata()
        metadata_mod.write(self.bag_dir, meta)
        return meta

    def abandon(self) -> None:
        """Stop writing without finishing: no summary, footer or metadata.yaml; idempotent.

        For an error in the middle of a write, after which the counts and the chunk in
        progress may disagree: the bag is left clearly unfinished (``gyrocompass check``
        refuses it and ``check --salvage`` keeps its complete chunks) rather than finished
        with a summary that does not describe it.
        """
        if self._closed:
            return
        self._closed = True
        file, self._file = self._file, None
        if file is not None:
            file.stream.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, exc_type: object, *exc_info: object) -> None:
        """Finish the bag, or, when the block ends in an exception, abandon it."""
        if exc_type is None:
            self.close()
        else:
            self.abandon()

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def chunks_ended(self) -> int:
        """How many times the messages written so far were all handed to the OS (chunk ends, file ends).

        Once it has grown past its value after a write, that message is in a complete chunk,
        which a killed process does not lose.
        """
        return self._chunks_ended

    @property
    def message_count(self) -> int:
        return sum(self._topic_counts.values()) + (
            self._file.message_count if self._file else 0)

    @property
    def file_paths(self) -> list[Path]:
        """The MCAP files written so far, the current one last."""
        paths = [self.bag_dir / f.path for f in self._finished]
        if self._file is not None:
            paths.append(self._file.path)
        return paths

    def metadata(self) -> BagMetadata:
        """The bag description as of now (what metadata.yaml holds after close)."""
        files = tuple(self._finished) + ((self._file.info(),) if self._file else ())
        counts = dict(self._topic_counts)
        if self._file is not None:
            for name, channel_id in self._file.channel_ids.items():
                counts[name] += self._file.counts[channel_id]
        start, duration, count = metadata_mod.summarize_files(files)
        return BagMetadata(
            topics=tuple(TopicInfo(name=t.name, type=t.type_name,
                                   offered_qos_profiles=t.offered_qos_profiles,
                                   type_description_hash=t.type_hash,
                                   message_count=counts[t.name])
                         for t in self._topics.values()),
            files=files, starting_time_ns=start, duration_ns=duration, message_count=count,
            relative_file_paths=tuple(f.path for f in files))

    # --- internals ------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self._closed:
            raise BagError(f'the writer of {self.bag_dir} is closed')

    def _open_file(self) -> None:
        index = len(self._finished)
        path = self.bag_dir / f'{self._name}_{index}.mcap'
        file = _File(path, self._chunk_size, self._compression)
        for name, record in self._records.items():
            file.mcap.add_metadata(name, record)
        for topic in self._topics.values():
            self._register(file, topic)
        self._file = file
        self._chunk_open = False
        self._pending_bytes = 0
        self._pending_messages = 0
        self._flush_deadline_ns = _NEVER
        self._split_deadline_ns = _NEVER

    def _register(self, file: _File, topic: _Topic) -> None:
        schema_id = file.schema_ids.get(topic.type_name)
        if schema_id is None:
            schema_id = file.mcap.register_schema(topic.type_name, SCHEMA_ENCODING,
                                                  topic.schema_text.encode('utf-8'))
            file.schema_ids[topic.type_name] = schema_id
        channel_id = file.mcap.register_channel(
            topic.name, MESSAGE_ENCODING, schema_id,
            {'offered_qos_profiles': qos_mod.dump_profiles(topic.offered_qos_profiles),
             'topic_type_hash': topic.type_hash})
        file.channel_ids[topic.name] = channel_id
        file.counts[channel_id] = 0

    def _end_chunk(self) -> None:
        file = self._file
        assert file is not None
        file.mcap.flush()
        self._chunks_ended += 1
        self._chunk_open = False
        self._pending_bytes = 0
        self._pending_messages = 0
        self._flush_deadline_ns = _NEVER
        if self._split_max_bytes and file.message_count and \
                file.stream.tell() >= self._split_max_bytes:
            self._split_deadline_ns = -1  # split before the next message

    def _split_for(self, log_time_ns: int) -> None:
        """Called when a split deadline is reached; a file without messages is kept."""
        file = self._file
        if file is None:
            self._check_open()
            return
        if not file.message_count:
            self._split_deadline_ns = _NEVER
            return
        self._finish_file()
        self._open_file()

    def _finish_file(self) -> None:
        file = self._file
        assert file is not None
        file.mcap.flush()
        self._file = None
        info = file.info()
        for name, channel_id in file.channel_ids.items():
            self._topic_counts[name] += file.counts[channel_id]
        self._finished.append(info)
        file.mcap.add_metadata(ROSBAG2_RECORD_NAME, {
            'serialized_metadata': metadata_mod.dump_serialized(self.metadata()),
            'ROS_DISTRO': metadata_mod.ROS_DISTRO,
        })
        file.mcap.finish()
        file.stream.flush()
        os.fsync(file.stream.fileno())
        file.stream.close()
        self._chunks_ended += 1


def nanoseconds(seconds: float) -> int:
    """Seconds (e.g. of a parameter) to integer nanoseconds; 0 for 0 or non-finite."""
    if not math.isfinite(seconds) or seconds <= 0:
        return 0
    return int(round(seconds * 1e9))
