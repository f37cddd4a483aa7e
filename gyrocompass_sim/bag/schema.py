"""Message definitions and type hashes, as rosbag2 writes them into MCAP schemas.

The schema of a channel (encoding ``ros2msg``) is the full concatenated definition that
rosbag2_storage_mcap's ``MessageDefinitionCache::get_full_text`` builds: the .msg text of the
type itself, then, depth first and each type once, for every dependency in sorted order::

    <newline>
    ================================================================================   (80 '=')
    MSG: pkg/Type
    <text of share/pkg/msg/Type.msg>

A dependency is named as it is spelled in the .msg file (``std_msgs/Header``), or prefixed with
the package of the referring file when it has no package (``KeyValue`` in diagnostic_msgs).

The type hash (``RIHS01_<sha256>``) is the one rosidl generated into ``share/pkg/msg/Type.json``
(key ``type_hashes``): the hash a publisher announces on the graph.
"""

from __future__ import annotations

import functools
import json
import re
from pathlib import Path

from gyrocompass_sim.bag.errors import MissingSchemaError

DELIMITER = '=' * 80 + '\n'

# As rosbag2_storage_mcap: foo_msgs/Bar or foo_msgs/msg/Bar.
_TYPE_NAME = re.compile(r'^([a-zA-Z][a-zA-Z0-9_]*)/(?:(msg)/)?([a-zA-Z][a-zA-Z0-9_]*)$')
# The field type at the start of a line ("foo_msgs/Bar" in "foo_msgs/Bar[] bar").
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string', 'wstring'))


def split_type_name(type_name: str) -> tuple[str, str]:
    """``('pkg', 'Type')`` of ``pkg/msg/Type`` or ``pkg/Type``."""
    match = _TYPE_NAME.match(type_name)
    if match is None:
        raise MissingSchemaError(f'{type_name!r} is not a message type name (pkg/msg/Type)')
    return match.group(1), match.group(3)


def full_type_name(type_name: str) -> str:
    """``pkg/msg/Type`` of ``pkg/msg/Type`` or ``pkg/Type``."""
    package, name = split_type_name(type_name)
    return f'{package}/msg/{name}'


def _interface_file(type_name: str, suffix: str) -> Path:
    from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

    package, name = split_type_name(type_name)
    try:
        share = Path(get_package_share_directory(package))
    except PackageNotFoundError:
        raise MissingSchemaError(
            f'no definition of {type_name}: package {package!r} is not installed '
            '(is the workspace sourced?)') from None
    path = share / 'msg' / f'{name}{suffix}'
    if not path.is_file():
        raise MissingSchemaError(f'no definition of {type_name}: {path} does not exist')
    return path


@functools.lru_cache(maxsize=None)
def msg_text(type_name: str) -> str:
    """The text of the installed .msg file of a type."""
    return _interface_file(type_name, '.msg').read_text(encoding='utf-8')


def _dependencies(text: str, package: str) -> list[str]:
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        found.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(found)


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """The full concatenated ``ros2msg`` definition of a type and all types nested in it."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise MissingSchemaError(f'definition of {type_name} nests too deep (at {name})')
        text = msg_text(name)
        package, _ = split_type_name(name)
        result = text
        for dependency in _dependencies(text, package):
            if dependency not in seen:
                seen.add(dependency)
                result += '\n' + DELIMITER + f'MSG: {dependency}\n' + append(dependency, depth - 1)
        return result

    return append(type_name, 50)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The RIHS01 hash of a type, from the rosidl-generated ``share/pkg/msg/Type.json``."""
    path = _interface_file(type_name, '.json')
    wanted = full_type_name(type_name)
    try:
        hashes = json.loads(path.read_text(encoding='utf-8'))['type_hashes']
        for entry in hashes:
            if entry['type_name'] == wanted:
                return str(entry['hash_string'])
    except (ValueError, KeyError, TypeError) as exc:
        raise MissingSchemaError(f'{path} has no readable type_hashes: {exc}') from None
    raise MissingSchemaError(f'{path} has no type hash for {wanted}')
