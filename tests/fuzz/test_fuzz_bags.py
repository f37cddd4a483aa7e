"""Fuzzing bag input: truncations and byte flips of a valid bag against ``gyrocompass check`` and ``replay``.

The bag: 30 s of ``config/default.yaml`` from the batch mode (heading, imu, state, ship motion,
NMEA, stability reports and diagnostics; about 130 kB, a chunk per second). Its MCAP file is
cut at a random length or has one random byte changed; metadata.yaml stays as written.

Never a traceback, never a hang, and the input is never changed (its SHA-256 before and
after). The exit status depends on where the damage is, because of what the check verifies:

* CRCs: the summary section's (with the footer's offsets), and each chunk's uncompressed CRC
  (the chunk's compressed records, and its compression name and CRC field themselves); the
  chunk index, in the CRC'd summary, pins each chunk's offset, length and compressed size; the
  magic at both ends; the header's profile. Damage to any of these: exit 2 (the file is
  truncated, corrupt, or not a ROS 2 bag). A truncation always removes the footer: exit 2.
* Not covered by any CRC, and read by nothing the check compares (the check reads the data
  section through the summary's chunk index, not record by record): the message index records,
  the DataEnd record (its data-section CRC is written as 0, "not computed"), the header's
  library string and record length, each chunk's message_start_time, message_end_time,
  uncompressed_size and records-length fields, and the length prefixes of metadata records.
  Exit 0 is the truth there (the check cannot see it), 2 if it happens to.
* Metadata records (the configuration, the run record, the stability parameters, rosbag2's
  record) carry no CRC: their text is read and compared (the reproduction re-runs the
  configuration; the rosbag2 record is compared with metadata.yaml), so damage there gives a
  difference (exit 1), a refusal (2), or nothing when the changed byte does not matter (0).

The in-process runs (``gyrocompass_sim.cli.main``) are many and cheap; a few runs of the real
command lines as subprocesses, with a timeout, show the same for the processes themselves.
"""

import contextlib
import dataclasses
import hashlib
import io
from pathlib import Path
import shutil
import struct
import subprocess
import sys

from hypothesis import HealthCheck, example, given, settings, strategies as st
import pytest

from gyrocompass_sim import cli

MAGIC = b'\x89MCAP0\r\n'
FOOTER_BYTES = 1 + 8 + 8 + 8 + 4
OP_HEADER, OP_FOOTER, OP_CHUNK, OP_MESSAGE_INDEX, OP_METADATA, OP_DATA_END = 0x01, 0x02, 0x06, 0x07, 0x0C, 0x0F
CHECK_TIMEOUT_S = 60
REPLAY_TIMEOUT_S = 60


@dataclasses.dataclass(frozen=True)
class Layout:
    """Byte ranges [start, end) of the valid file, by what the check makes of damage there."""

    size: int
    unverified: tuple  # exit 0 or 2
    metadata_bodies: tuple  # exit 0, 1 or 2

    def allowed(self, offset: int) -> set:
        if any(a <= offset < b for a, b in self.metadata_bodies):
            return {0, 1, 2}
        if any(a <= offset < b for a, b in self.unverified):
            return {0, 2}
        return {2}


def layout_of(data: bytes) -> Layout:
    """Walk the data section record by record (opcode, uint64 length, body) up to the summary."""
    (summary_start,) = struct.unpack_from('<Q', data, len(data) - len(MAGIC) - FOOTER_BYTES + 9)
    unverified, bodies = [], []
    pos = len(MAGIC)
    while pos < summary_start:
        opcode = data[pos]
        (length,) = struct.unpack_from('<Q', data, pos + 1)
        body, end = pos + 9, pos + 9 + length
        if opcode in (OP_MESSAGE_INDEX, OP_DATA_END):
            unverified.append((pos, end))
        elif opcode == OP_HEADER:
            (profile_len,) = struct.unpack_from('<I', data, body)
            unverified.append((pos + 1, body))  # its record length
            unverified.append((body + 4 + profile_len, end))  # the library string
        elif opcode == OP_METADATA:
            unverified.append((pos + 1, body))
            bodies.append((body, end))
        elif opcode == OP_CHUNK:
            # message_start_time, message_end_time, uncompressed_size (8 each), then the CRC (4),
            # the compression string (uint32 length + bytes), the records' uint64 length.
            unverified.append((body, body + 24))
            (compression_len,) = struct.unpack_from('<I', data, body + 28)
            records_len_at = body + 32 + compression_len
            unverified.append((records_len_at, records_len_at + 8))
        pos = end
    return Layout(len(data), tuple(unverified), tuple(bodies))


def sha256_of(directory: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(directory.iterdir())}


@pytest.fixture(scope='module')
def valid_bag(tmp_path_factory):
    from gyrocompass_sim.batch import run_to_bag
    from gyrocompass_sim.scenario import load_scenario

    bag = tmp_path_factory.mktemp('fuzz_bags') / 'valid'
    config = Path(__file__).resolve().parents[2] / 'config' / 'default.yaml'
    run_to_bag(load_scenario(config, {'duration_s': 30.0}), bag, 0)
    mcap = next(bag.glob('*.mcap'))
    assert run_cli(['check', str(bag)])[0] == 0, 'the unmodified bag must pass'
    data = mcap.read_bytes()
    return bag, mcap.name, data, layout_of(data), sha256_of(bag)


def run_cli(argv: list) -> tuple:
    """``gyrocompass ARGV`` in this process: (exit status, stdout, stderr); an exception escapes."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = cli.main(argv)
        except SystemExit as exc:
            status = exc.code
    return status, out.getvalue(), err.getvalue()


def damaged_copy(valid_bag, tmp_path_factory, content: bytes) -> Path:
    bag, name, _, _, _ = valid_bag
    copy = tmp_path_factory.mktemp('damaged') / 'bag'
    shutil.copytree(bag, copy)
    (copy / name).write_bytes(content)
    return copy


def assert_refused_in_one_line(status, stderr, allowed, where):
    assert status in allowed, f'{where}: exit {status}, expected one of {sorted(allowed)}; stderr {stderr!r}'
    if status == 2:
        assert len(stderr.splitlines()) == 1 and stderr.startswith('gyrocompass '), (where, stderr)


FUZZ = settings(deadline=None, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


@settings(FUZZ, max_examples=100)
@given(where=st.floats(min_value=0.0, max_value=1.0, exclude_max=True), xor=st.integers(1, 255))
@example(where=0.0, xor=1)  # the magic
@example(where=0.9999, xor=0x80)  # the footer
def test_check_on_a_flipped_byte(valid_bag, tmp_path_factory, where, xor):
    _, name, data, layout, _ = valid_bag
    offset = int(where * layout.size)
    damaged = bytearray(data)
    damaged[offset] ^= xor
    bag = damaged_copy(valid_bag, tmp_path_factory, bytes(damaged))
    before = sha256_of(bag)
    status, _, stderr = run_cli(['check', str(bag)])
    assert_refused_in_one_line(status, stderr, layout.allowed(offset), f'byte {offset} ^ {xor:#x}')
    assert sha256_of(bag) == before


@settings(FUZZ, max_examples=25)
@given(where=st.floats(min_value=0.0, max_value=1.0, exclude_max=True))
@example(where=0.0)  # an empty file
def test_check_and_salvage_on_a_truncated_file(valid_bag, tmp_path_factory, where):
    _, name, data, layout, _ = valid_bag
    length = int(where * layout.size)
    bag = damaged_copy(valid_bag, tmp_path_factory, data[:length])
    before = sha256_of(bag)
    status, _, stderr = run_cli(['check', str(bag)])
    assert_refused_in_one_line(status, stderr, {2}, f'cut at {length}')
    # Salvage rebuilds what the complete chunks hold, into a new directory; or refuses.
    status, _, stderr = run_cli(['check', '--salvage', str(bag), '--out', str(bag.parent / 'salvaged')])
    assert_refused_in_one_line(status, stderr, {0, 1, 2}, f'salvage, cut at {length}')
    assert sha256_of(bag) == before


def test_a_corrupt_configuration_record_is_refused_in_one_line(valid_bag, tmp_path_factory):
    """A damaged JSON value in the configuration record: a difference or a refusal, not a traceback."""
    _, name, data, layout, _ = valid_bag
    key = b'"start.latitude_deg"'  # in the record the values are JSON texts, e.g. '45.0'
    at = data.find(b'45.0')
    assert at > 0 and any(a <= at < b for a, b in layout.metadata_bodies)
    damaged = data[:at] + b'x5.0' + data[at + 4:]
    bag = damaged_copy(valid_bag, tmp_path_factory, damaged)
    status, _, stderr = run_cli(['check', str(bag)])
    assert_refused_in_one_line(status, stderr, {1, 2}, f'JSON value at {at} ({key.decode()})')


def run_command(argv: list, timeout_s: float) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'gyrocompass_sim', *argv], capture_output=True, text=True,
                          timeout=timeout_s)


def damage(data: bytes, cut: bool, where: float, xor: int) -> tuple:
    offset = int(where * len(data))
    if cut:
        return data[:offset], offset, f'cut at {offset}'
    damaged = bytearray(data)
    damaged[offset] ^= xor
    return bytes(damaged), offset, f'byte {offset} ^ {xor:#x}'


@settings(FUZZ, max_examples=4)
@given(cut=st.booleans(), where=st.floats(min_value=0.0, max_value=1.0, exclude_max=True), xor=st.integers(1, 255))
def test_check_command_never_hangs_nor_tracebacks(valid_bag, tmp_path_factory, cut, where, xor):
    _, name, data, layout, _ = valid_bag
    content, offset, what = damage(data, cut, where, xor)
    bag = damaged_copy(valid_bag, tmp_path_factory, content)
    before = sha256_of(bag)
    proc = run_command(['check', str(bag)], CHECK_TIMEOUT_S)
    assert 'Traceback' not in proc.stderr + proc.stdout, proc.stderr
    assert_refused_in_one_line(proc.returncode, proc.stderr, {2} if cut else layout.allowed(offset), what)
    assert sha256_of(bag) == before


@settings(FUZZ, max_examples=5)
@given(cut=st.booleans(), where=st.floats(min_value=0.0, max_value=1.0, exclude_max=True), xor=st.integers(1, 255))
@example(cut=True, where=0.5, xor=1)
def test_replay_never_hangs_nor_tracebacks(valid_bag, tmp_path_factory, cut, where, xor):
    """Replay reads what the structure check reads, chunk by chunk as it plays: the same verdicts,
    except that it does not compare metadata records (0 there unless they do not parse)."""
    _, name, data, layout, _ = valid_bag
    content, offset, what = damage(data, cut, where, xor)
    bag = damaged_copy(valid_bag, tmp_path_factory, content)
    before = sha256_of(bag)
    proc = run_command(['replay', str(bag), '--rate', '1000'], REPLAY_TIMEOUT_S)
    assert 'Traceback' not in proc.stderr + proc.stdout, proc.stderr
    allowed = {2} if cut else layout.allowed(offset)
    assert_refused_in_one_line(proc.returncode, proc.stderr, allowed, what)
    assert sha256_of(bag) == before


def test_the_valid_bag_is_unchanged_by_all_this(valid_bag):
    bag, _, _, _, hashes = valid_bag
    assert sha256_of(bag) == hashes
