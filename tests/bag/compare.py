"""Field-by-field, NaN-aware comparison of messages decoded by rclpy, rosbags or mcap_ros2."""

from __future__ import annotations

import math


def _plain(value):
    if hasattr(value, 'tolist'):
        value = value.tolist()
    if isinstance(value, (bytes, bytearray)):  # rclpy's 'byte' is a 1-byte bytes object
        return value[0] if len(value) == 1 else list(value)
    if isinstance(value, tuple):
        return list(value)
    return value


def differences(expected, actual, path: str = '') -> list[str]:
    """Where ``actual`` (any library's decoded message) differs from the rclpy ``expected``."""
    if hasattr(expected, 'get_fields_and_field_types'):
        out = []
        for name in expected.get_fields_and_field_types():
            out += differences(getattr(expected, name), getattr(actual, name), f'{path}.{name}')
        return out
    expected, actual = _plain(expected), _plain(actual)
    if isinstance(expected, list):
        actual = list(actual)
        if len(expected) != len(actual):
            return [f'{path}: {len(actual)} elements, expected {len(expected)}']
        out = []
        for i, (e, a) in enumerate(zip(expected, actual)):
            out += differences(e, a, f'{path}[{i}]')
        return out
    if isinstance(expected, float) and math.isnan(expected):
        if isinstance(actual, float) and math.isnan(actual):
            return []
        return [f'{path}: {actual!r}, expected nan']
    return [] if expected == actual else [f'{path}: {actual!r}, expected {expected!r}']
