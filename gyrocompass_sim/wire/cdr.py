"""CDR of whole blocks of ROS messages at once, with numpy: the layout read from the generated classes.

A block of n messages of one type whose strings are the same in every message
(a frame_id, a model name, a segment kind) has one fixed layout: every field sits
at the same offset in each message. :class:`BlockLayout` computes that layout
(XCDR1, little endian, as rmw_fastrtps writes it: each primitive aligned to its
size counted from the end of the 4-byte encapsulation header, strings as uint32
length + bytes + NUL) as a numpy structured dtype, fills every field of all n
messages from one column each, and cuts the buffer into n ``bytes``: about a
microsecond a message, against ~10 us to build an rclpy message and ~8 us to
serialise it. Padding bytes are zero (``serialize_message`` leaves them as it finds
them), which is the canonical form the bag checks compare.

Supported: primitives, fixed-size arrays of primitives, strings constant over the
block, and nested messages made of these. Sequences and bounded arrays are refused.
"""

from __future__ import annotations

from dataclasses import dataclass
import importlib

import numpy as np

ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR, little endian
_HEADER = len(ENCAPSULATION)

PRIMITIVES = {'double': '<f8', 'float': '<f4', 'boolean': '?', 'octet': 'u1', 'uint8': 'u1', 'int8': 'i1',
              'char': 'u1', 'byte': 'u1', 'uint16': '<u2', 'int16': '<i2', 'uint32': '<u4', 'int32': '<i4',
              'uint64': '<u8', 'int64': '<i8'}


def put_string(buf: bytearray, text: str) -> None:
    """Append a CDR string to a message being built in ``buf`` (which starts with the
    encapsulation header): zero padding to a 4-byte boundary counted from the end of the
    header, the uint32 length of the UTF-8 bytes plus the NUL, the bytes, the NUL."""
    data = text.encode()
    buf += bytes(-(len(buf) - _HEADER) % 4)
    buf += (len(data) + 1).to_bytes(4, 'little')
    buf += data
    buf += b'\x00'


def _nested_class(type_name: str) -> type:
    """The generated class of a nested field's type, ``pkg/Name`` as get_fields_and_field_types names it."""
    package, *_, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def leaf_fields(cls: type, prefix: str = '') -> list:
    """The leaves of a message type in wire order: [(dotted path, base type, count)],
    count 0 for a scalar, N for a fixed array [N]; base type 'string' or a primitive."""
    leaves = []
    for name, kind in cls.get_fields_and_field_types().items():
        path = prefix + name
        base, bracket, count = kind.partition('[')
        if base in PRIMITIVES or base == 'string':
            if bracket and not count[:-1].isdigit():
                raise ValueError(f'{cls.__name__}.{name}: {kind} has no fixed size')
            if bracket and base == 'string':
                raise ValueError(f'{cls.__name__}.{name}: arrays of strings are not supported')
            leaves.append((path, base, int(count[:-1]) if bracket else 0))
        elif '/' in base and '<' not in base and not bracket:
            leaves += leaf_fields(_nested_class(base), path + '.')
        else:
            raise ValueError(f'{cls.__name__}.{name}: {kind} is not supported')
    return leaves


@dataclass(frozen=True)
class BlockLayout:
    """The wire layout of one message type for given string values.

    ``dtype`` has one field per primitive leaf (named by its dotted path) at its
    offset in the serialized message, encapsulation header included; ``template``
    is a message with the strings (and the encapsulation) in place and zeros
    elsewhere.
    """

    dtype: np.dtype
    template: bytes

    @classmethod
    def of(cls, msg_type: type, strings: dict) -> 'BlockLayout':
        """``strings``: dotted path -> the str of every string leaf."""
        names, formats, offsets = [], [], []
        template = bytearray(ENCAPSULATION)
        for path, base, count in leaf_fields(msg_type):
            if base == 'string':
                if path not in strings:
                    raise KeyError(f'{msg_type.__name__}: no value for the string {path}')
                put_string(template, strings[path])
                continue
            element = np.dtype(PRIMITIVES[base])
            template += bytes(-(len(template) - _HEADER) % element.itemsize)
            names.append(path)
            formats.append((element, (count,)) if count else element)
            offsets.append(len(template))
            template += bytes(element.itemsize * max(count, 1))
        dtype = np.dtype({'names': names, 'formats': formats, 'offsets': offsets, 'itemsize': len(template)})
        return cls(dtype, bytes(template))

    def encode(self, n: int, columns: dict) -> list:
        """n serialized messages: ``columns`` maps a leaf's path to an array of shape (n,)
        (or (n, N) for an array field) or to one value for all n. Leaves left out stay zero."""
        size = self.dtype.itemsize
        raw = np.frombuffer(self.template * n, dtype=np.uint8).copy()
        rows = raw.view(self.dtype)
        for path, column in columns.items():
            rows[path] = column
        data = raw.tobytes()
        return [data[i:i + size] for i in range(0, n * size, size)]


class BlockEncoder:
    """A message type's BlockLayout for each combination of string values, built once."""

    def __init__(self, msg_type: type):
        self.msg_type = msg_type
        self.string_paths = tuple(path for path, base, _ in leaf_fields(msg_type) if base == 'string')
        self._layouts = {}

    def encode(self, n: int, columns: dict, strings: dict) -> list:
        """See :meth:`BlockLayout.encode`; ``strings``: dotted path -> str for every string leaf."""
        key = tuple(strings[p] for p in self.string_paths)
        layout = self._layouts.get(key)
        if layout is None:
            layout = self._layouts[key] = BlockLayout.of(self.msg_type, strings)
        return layout.encode(n, columns)


def string_cdr(text: str) -> bytes:
    """The CDR of a ``std_msgs/String`` holding ``text``."""
    buf = bytearray(ENCAPSULATION)
    put_string(buf, text)
    return bytes(buf)


def string_of_cdr(data: bytes) -> str:
    """The text of a ``std_msgs/String`` from its CDR (the inverse of :func:`string_cdr`)."""
    return string_at(data, _HEADER)[0]


def string_at(data: bytes, offset: int) -> tuple:
    """(text, the offset after it) of the CDR string at ``offset`` of a serialized message, as
    :func:`put_string` writes it: ``offset`` is first aligned to 4 bytes counted from the end of the
    header. Raises ValueError when the string does not fit in ``data``."""
    offset += -(offset - _HEADER) % 4
    length = int.from_bytes(data[offset:offset + 4], 'little')
    end = offset + 4 + length
    if offset + 4 > len(data) or length < 1 or end > len(data):
        raise ValueError(f'a CDR string at byte {offset} does not fit in {len(data)} bytes')
    return data[offset + 4:end - 1].decode(errors='replace'), end
