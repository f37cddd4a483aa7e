"""ROS 2 parameter files (``node: ros__parameters: ...``) read as the nodes read them.

A node gets its ``--params-file`` from rcl's YAML parser (rcl_yaml_param_parser), whose
scalar rules are not PyYAML's: ``1e1`` is the double 10.0 to rcl and a string to PyYAML,
``010`` is the integer 8, ``y`` and ``n`` are booleans, ``~`` and ``null`` are strings,
``1_000`` is a string. The batch mode, the sweeps and stability_node's ``scenario_file`` read
their files here, with rcl's rules, so that a file means the same to every entry point
(``tests/sim/test_parameter_file.py`` holds this reading against rcl's own):

* a quoted scalar is a string; a plain one is a bool if it is one of rcl's words
  (Y y yes Yes YES true True TRUE on On ON, N n no No NO false False FALSE off Off OFF), an
  integer if C's ``strtol`` with base 0 reads all of it within int64 (decimal, ``0x`` hex,
  ``0`` octal), a double if ``strtod`` reads all of it without overflow or underflow
  (``.inf``, ``.nan`` and their spellings included), and otherwise a string;
* a sequence holds scalars of one type; an empty one sets nothing (the default applies); a
  sequence of sequences or mappings is an error (rcl refuses it too, but for ``[[x]]``);
* an empty plain value and an alias are errors.

The document is walked as events within the budgets of :mod:`gyrocompass_sim.untrusted_yaml`
before anything is built from it.
"""

from __future__ import annotations

import math
from pathlib import Path
import re

import yaml

from gyrocompass_sim import untrusted_yaml
from gyrocompass_sim.sim.params import ConfigError

_TRUE = frozenset(('Y', 'y', 'yes', 'Yes', 'YES', 'true', 'True', 'TRUE', 'on', 'On', 'ON'))
_FALSE = frozenset(('N', 'n', 'no', 'No', 'NO', 'false', 'False', 'FALSE', 'off', 'Off', 'OFF'))
# rcl's own spellings of infinity and NaN (YAML 1.1's), besides what strtod reads.
_YAML_SPECIAL_FLOATS = {f'{sign}.{word}': -math.inf if sign == '-' else math.inf
                        for sign in ('', '+', '-') for word in ('inf', 'Inf', 'INF')}
_YAML_SPECIAL_FLOATS.update({'.nan': math.nan, '.NaN': math.nan, '.NAN': math.nan})
_INT64 = (-2**63, 2**63 - 1)
# What C's strtol (base 0) and strtod read, whole, in the C locale.
_STRTOL = re.compile(r'[ \t\n\v\f\r]*([+-]?)(?:0[xX]([0-9a-fA-F]+)|(0[0-7]*)|([1-9][0-9]*))')
_STRTOD_DECIMAL = re.compile(r'[ \t\n\v\f\r]*[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?')
_STRTOD_HEX = re.compile(r'[ \t\n\v\f\r]*([+-]?)(0[xX](?:[0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)'
                         r'(?:[pP][+-]?[0-9]+)?)')
_STRTOD_WORD = re.compile(r'[ \t\n\v\f\r]*([+-]?)(inf|infinity|nan(?:\([0-9A-Za-z_]*\))?)', re.IGNORECASE)


class ParameterFileError(ConfigError):
    """A parameter file that cannot be read; the message is one line naming the file."""


def _strtol(text: str) -> int | None:
    m = _STRTOL.fullmatch(text)
    if m is None:
        return None
    sign, hex_digits, octal, decimal = m.groups()
    value = int(hex_digits, 16) if hex_digits else int(octal, 8) if octal else int(decimal)
    value = -value if sign == '-' else value
    return value if _INT64[0] <= value <= _INT64[1] else None  # ERANGE: not an integer


def _strtod(text: str) -> float | None:
    if _STRTOD_DECIMAL.fullmatch(text):
        value = float(text.strip())
        digits = re.sub(r'[eE].*', '', text)
        if math.isinf(value) or (value == 0.0 and any(c in '123456789' for c in digits)):
            return None  # ERANGE: overflow or underflow
        return value
    m = _STRTOD_HEX.fullmatch(text)
    if m is not None:
        body = m.group(2)
        value = float.fromhex(body if 'p' in body.lower() else body + 'p0')
        if math.isinf(value):
            return None
        return -value if m.group(1) == '-' else value
    m = _STRTOD_WORD.fullmatch(text)
    if m is not None:
        value = math.nan if m.group(2).lower().startswith('nan') else math.inf
        return -value if m.group(1) == '-' else value
    return None


def scalar_value(text: str, quoted: bool):
    """The value rcl gives a scalar (rcl_yaml_param_parser's get_value): bool, int, float or str."""
    if quoted:
        return text
    if text in _TRUE:
        return True
    if text in _FALSE:
        return False
    as_int = _strtol(text)
    if as_int is not None:
        return as_int
    if text in _YAML_SPECIAL_FLOATS:
        return _YAML_SPECIAL_FLOATS[text]
    as_float = _strtod(text)
    return text if as_float is None else as_float


_KINDS = {bool: 'boolean', int: 'integer', float: 'double', str: 'string'}


class _Builder:
    """The document of a parameter file from its events, with rcl's rules (see the module)."""

    def __init__(self, events, where: str):
        self._events = iter(events)
        self._where = where

    def _error(self, event, text: str) -> ParameterFileError:
        return ParameterFileError(f'{self._where} line {event.start_mark.line + 1}: {text}')

    def document(self):
        root = None
        for event in self._events:
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent, yaml.ScalarEvent)):
                if root is not None:
                    raise self._error(event, 'more than one YAML document')
                root = self._node(event)
        return root

    def _node(self, event):
        if isinstance(event, yaml.ScalarEvent):
            if event.style is None and event.value == '':
                raise self._error(event, 'no value')
            return scalar_value(event.value, quoted=event.style in ("'", '"'))
        if isinstance(event, yaml.SequenceStartEvent):
            return self._sequence(event)
        return self._mapping(event)

    def _mapping(self, start) -> dict:
        out: dict = {}
        for event in self._events:
            if isinstance(event, yaml.MappingEndEvent):
                return out
            if not isinstance(event, yaml.ScalarEvent) or event.value == '':
                raise self._error(event, 'a key must be a name')
            key = event.value
            value_event = next(self._events)
            value = self._node(value_event)
            if value is not _NOT_SET:
                out[key] = value
        raise self._error(start, 'the mapping does not end')  # pragma: no cover - the parser ends it

    def _sequence(self, start):
        items: list = []
        for event in self._events:
            if isinstance(event, yaml.SequenceEndEvent):
                break
            if not isinstance(event, yaml.ScalarEvent):
                raise self._error(event, 'a list of lists or of mappings is not a parameter value')
            item = self._node(event)
            if items and type(item) is not type(items[0]):
                raise self._error(event, f'a list mixes {_KINDS[type(items[0])]} and {_KINDS[type(item)]} values; '
                                  'a ROS 2 parameter array holds one type (write 2.0, not 2, in a list of doubles)')
            items.append(item)
        return items if items else _NOT_SET


_NOT_SET = object()  # an empty sequence: rcl leaves the parameter unset


def parse(text: str | bytes, where: str):
    """The document of a parameter file's text, with rcl's rules; ParameterFileError (one line)."""
    try:
        return _Builder(untrusted_yaml.events(text, where), where).document()
    except untrusted_yaml.YamlBudgetError as err:
        raise ParameterFileError(str(err)) from None


def flatten(tree: dict, prefix: str = '') -> dict:
    """Nested YAML mappings to dotted parameter names, as ROS 2 parameter files nest them."""
    out = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, dict):
            out.update(flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def node_name_pattern(section: str) -> re.Pattern:
    """The fully qualified node names a section of a parameter file applies to, as rclpy matches them.

    A name without a leading slash is absolute (``gyrocompass_node`` is ``/gyrocompass_node``,
    in no namespace); ``/*`` stands for one namespace or name token and ``/**`` for any number
    of them, none included (``/**/gyrocompass_node`` is the node in every namespace, ``/**``
    is every node). rclcpp and rclpy resolve the names so (rclcpp parameter_map.cpp,
    parameter_map_from: ``/*`` becomes the regular expression ``(/\\w+)``, hence ``/**`` is
    ``(/\\w+)*``).
    """
    name = section if section.startswith('/') else '/' + section
    tokens = {'/**': r'(/\w+)*', '/*': r'(/\w+)'}
    return re.compile(''.join(tokens.get(part) or re.escape(part) for part in re.split(r'(/\*\*|/\*)', name)))


def sections_for(tree: dict, node_fqn: str) -> list:
    """The names of the sections of a parameter file's document that apply to ``node_fqn``, in file order."""
    return [key for key in tree if isinstance(key, str) and node_name_pattern(key).fullmatch(node_fqn)]


def read_document(path) -> dict:
    """The document of the parameter file at ``path``, a mapping of node names; ParameterFileError
    (one line naming the file) if it cannot be read, is not UTF-8 YAML within the budgets of
    :mod:`gyrocompass_sim.untrusted_yaml`, or is not such a mapping."""
    path = Path(path)
    try:
        text = untrusted_yaml.read(path)
    except OSError as err:
        raise ParameterFileError(f'cannot read {path}: {err.strerror}') from None
    except untrusted_yaml.YamlBudgetError as err:
        raise ParameterFileError(str(err)) from None
    tree = parse(text, str(path))
    if not isinstance(tree, dict):
        raise ParameterFileError(f'{path}: expected a mapping of node names to ros__parameters')
    return tree


def read_parameter_file(path, node: str = 'gyrocompass_node') -> dict:
    """Parameter values from a ROS 2 parameter YAML file (``node: ros__parameters: ...``) for ``node``.

    ``node`` is a fully qualified node name (``/gyro2/gyrocompass_node``), or a name in no
    namespace. Every section whose name applies to it (:func:`node_name_pattern`: its own
    name, ``/**/gyrocompass_node``, ``/**``, ...) is taken; they merge in file order, a later
    one winning, as rclpy merges them. ParameterFileError (one line naming the file) if none
    applies: a file written for another node is refused, not silently ignored.
    """
    path = Path(path)
    node_fqn = node if node.startswith('/') else '/' + node
    tree = read_document(path)
    merged, found = {}, False
    for key in sections_for(tree, node_fqn):
        section = tree[key]
        if isinstance(section, dict) and 'ros__parameters' in section:
            found = True
            values = section['ros__parameters']
            if not isinstance(values, dict):
                raise ParameterFileError(f'{path}: {key}.ros__parameters must be a mapping')
            merged.update(flatten(values))
    if not found:
        named = ', '.join(str(k) for k in tree) or 'none'
        raise ParameterFileError(f'{path}: no ros__parameters section applies to {node_fqn} (sections: {named}); '
                                 f'name it {node_fqn}, /**{node_fqn[node_fqn.rindex("/"):]} or /**')
    return merged
