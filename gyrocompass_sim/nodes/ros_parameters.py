"""Declaring the parameter table on a node, with descriptors, and reading it back validated."""

from __future__ import annotations

import math
import re

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node

from gyrocompass_sim.sim import parameter_file, params, topics

# Parameters every rclpy node has; they are not ours to validate.
ROS_OWN_PARAMETERS = ('use_sim_time', 'start_type_description_service')
# The Node keyword arguments declare_and_read needs: rclpy (7.1, Jazzy) shows a node the
# overrides it was started with (-p, --params-file) only as parameters declared from them.
OVERRIDES_DECLARED = {'automatically_declare_parameters_from_overrides': True}


def descriptor(spec: params.ParamSpec) -> ParameterDescriptor:
    """A ParameterDescriptor carrying the spec's description, unit and range."""
    unit = f' [{spec.unit}]' if spec.unit else ''
    d = ParameterDescriptor(description=spec.description + unit, additional_constraints=spec.allowed(),
                            read_only=spec.read_only, dynamic_typing=True)
    if spec.kind == params.DOUBLE and math.isfinite(spec.min_value) and math.isfinite(spec.max_value):
        d.floating_point_range = [FloatingPointRange(from_value=float(spec.min_value),
                                                     to_value=float(spec.max_value), step=0.0)]
    elif spec.kind == params.INTEGER:
        d.integer_range = [IntegerRange(from_value=int(spec.min_value), to_value=int(spec.max_value), step=1)]
    return d


def declare_and_read(node: Node, specs) -> dict:
    """Declare every spec on ``node`` and return the values set (overrides and defaults).

    ``node`` is created with :data:`OVERRIDES_DECLARED`, so that each override it was started
    with is a parameter already; each of ours is undeclared and declared again with its
    descriptor, which applies the override once more. Types are dynamic so that
    ``latitude_deg: 60`` in a YAML file is as good as 60.0; ParamSpec.check does the typing.
    Raises params.ParameterError (one line) for a value rclpy refuses, and for an override
    that names no parameter of ours.
    """
    given = {name: node.get_parameter(name).value for name in node.list_parameters([], 0).names}
    values = {}
    for spec in specs:
        if spec.name in given:
            node.undeclare_parameter(spec.name)
        default = spec.default if not isinstance(spec.default, list) or spec.default else None
        try:
            value = node.declare_parameter(spec.name, default, descriptor(spec)).value
        except (InvalidParameterValueException, InvalidParameterTypeException) as err:
            raw = given.get(spec.name, spec.default)
            spec.check(_plain(raw))  # raises our one-line message
            raise params.ParameterError(spec.name, _plain(raw), str(err).splitlines()[0]) from None
        value = spec.default if value is None else _plain(value)
        spec.check(value)  # rclpy's descriptor checks a range, not a type: input_depth:=1.5 gets here
        values[spec.name] = value
    known = {s.name for s in specs}
    for name, value in given.items():
        if name not in known and name not in ROS_OWN_PARAMETERS:
            raise params.ParameterError(name, _plain(value), 'unknown parameter')
    # rclpy only logs an override of its own use_sim_time of another type, and runs on.
    if 'use_sim_time' in given and not isinstance(given['use_sim_time'], bool):
        raise params.ParameterError('use_sim_time', _plain(given['use_sim_time']), 'must be true or false')
    return values


def init_node(node: Node, name: str, **kwargs) -> None:
    """``Node.__init__`` with :data:`OVERRIDES_DECLARED` (and ``kwargs``).

    rclpy declares its own parameters (``use_sim_time``) there, and refuses an override of the
    wrong type (``use_sim_time:=foo``) with an exception: it becomes a ConfigError (one line).
    """
    try:
        Node.__init__(node, name, **OVERRIDES_DECLARED, **kwargs)
    except (InvalidParameterValueException, InvalidParameterTypeException) as err:
        text = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise params.ConfigError(f'parameter {text}') from None
    except ValueError as err:
        # rcl gives an empty YAML sequence no type, and rclpy refuses to declare an untyped override.
        if 'PARAMETER_NOT_SET' not in str(err):
            raise
        raise params.ConfigError('a parameter is given as an empty list ([]), which has no type in ROS 2 '
                                 'parameters (rcl reads it as unset); leave the parameter out, '
                                 'or give a non-empty list') from None
    files = parameter_files(_STARTED_WITH) if kwargs.get('use_global_arguments', True) else []
    for path in files + parameter_files(kwargs.get('cli_args') or []):
        parameter_file.read_parameter_file(path, node.get_fully_qualified_name())


# The command line init_ros gave rclpy: the --params-file arguments every node of the process reads.
_STARTED_WITH: list[str] = []


def _ros_options(args):
    """(option, value) of each option with a value within the ``--ros-args`` of a command line, as rcl reads them."""
    ros_args = False
    words = iter(args)
    for word in words:
        if word == '--ros-args':
            ros_args = True
        elif word == '--':
            ros_args = False
        elif ros_args and word in ('--params-file', '-p', '--param', '-r', '--remap', '--log-level'):
            yield word, next(words, '')


def parameter_files(args) -> list[str]:
    """The files of the ``--params-file FILE`` arguments of a command line."""
    return [value for option, value in _ros_options(args) if option == '--params-file']


def _parameter_values(args, name: str) -> list:
    """The value of each ``-p name:=VALUE`` of a command line, VALUE read as rcl reads it."""
    rules = [value for option, value in _ros_options(args) if option in ('-p', '--param')]
    return [parameter_file.parse(rule[len(name) + 2:], f'-p {rule}') if rule[len(name) + 2:] else ''
            for rule in rules if rule.startswith(name + ':=')]


def check_started_with(args) -> None:
    """Refuse, before rclpy reads them, a ``--params-file`` that is no parameter file (not UTF-8
    YAML text, or over the budgets of untrusted YAML: rcl reads a binary file as no parameters
    at all) and a ``use_sim_time`` of ``-p`` or of a file that is not a boolean (rclpy logs
    its own error line for it, then raises). ConfigError (one line)."""
    for value in _parameter_values(args, 'use_sim_time'):
        if not isinstance(value, bool):
            raise params.ParameterError('use_sim_time', value, 'must be true or false')
    for path in parameter_files(args):
        for key, section in parameter_file.read_document(path).items():
            values = section.get('ros__parameters') if isinstance(section, dict) else None
            value = values.get('use_sim_time', False) if isinstance(values, dict) else False
            if not isinstance(value, bool):
                raise params.ParameterError('use_sim_time', value, f'must be true or false (in {path}, {key})')


def _plain(value):
    """rclpy hands arrays back as array.array or lists; make them plain lists."""
    if hasattr(value, 'tolist'):
        return value.tolist()
    if isinstance(value, tuple):
        return list(value)
    return value


def init_ros(args=None, **kwargs) -> None:
    """rclpy.init, after :func:`check_started_with`, with rcl's own complaint about a bad command line held back.

    rcl logs "Failed to parse global arguments" to stderr itself before the exception
    that says why; the caller prints one line instead. Raises ConfigError with it. The
    nodes made in the context it starts check their sections of its ``--params-file``
    arguments (:func:`init_node`) until the context shuts down.
    """
    import os
    import sys
    import tempfile

    import rclpy

    _STARTED_WITH[:] = sys.argv if args is None else args
    check_started_with(_STARTED_WITH)
    sys_stderr = 2
    saved = os.dup(sys_stderr)
    with tempfile.TemporaryFile() as held:
        os.dup2(held.fileno(), sys_stderr)
        try:
            rclpy.init(args=args, **kwargs)
        # rcl's RCLError derives from RuntimeError; rclpy 7.1.6 (Jazzy) defines it only in the
        # private rclpy._rclpy_pybind11, so its public base class is caught.
        except RuntimeError as err:
            raise params.ConfigError(ros_init_error(err)) from None
        finally:
            os.dup2(saved, sys_stderr)
            os.close(saved)
        held.seek(0)
        os.write(sys_stderr, held.read())  # what rcl said on a good start (warnings) still shows
    (kwargs.get('context') or rclpy.get_default_context()).on_shutdown(_STARTED_WITH.clear)


_NAMESPACE_RULE = re.compile(r"Couldn't parse remap rule: '(?:-r |--remap )?(?:\S+:)?__ns:=(.*)'")


def ros_init_error(err: Exception) -> str:
    """rcl's complaint about the command line, shortened to its first clause.

    A namespace rcl refuses (``-r __ns:=gyro2``) is named as such, with what a namespace must be.
    """
    text = str(err).splitlines()[0] if str(err) else type(err).__name__
    text = text.split(', at /')[0].replace('failed to initialize rcl: ', '')
    rule = _NAMESPACE_RULE.search(text)
    if rule is not None:
        try:
            topics.check_namespace(rule.group(1))
        except ValueError as bad:
            return str(bad)
    return text


def node_creation_error(err: Exception, args=None) -> str | None:
    """One line for a node rcl refuses to create (a namespace its parser let through, as ``/a/``); else None."""
    import sys

    text = str(err)
    if 'invalid node' not in text:
        return None
    for arg in (args if args is not None else sys.argv):
        if '__ns:=' in arg:
            try:
                topics.check_namespace(arg.split('__ns:=', 1)[1])
            except ValueError as bad:
                return str(bad)
    return ros_init_error(err).replace('error creating node: ', '')

