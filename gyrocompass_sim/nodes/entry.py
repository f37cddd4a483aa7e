"""The nodes' executables and the ``main()`` they share: start ROS, build the node, run it, end cleanly.

SIGINT and SIGTERM end a node with status 0 and no traceback, however many arrive and
whenever they arrive:

* the console scripts (``ros2 run gyrocompass_sim <node>``) are the functions at the end of
  this module, which import nothing heavy: they install the handlers before rclpy, numpy or
  the node's own module is imported, so a signal during those seconds of start-up ends the
  process as one during the run does;
* the first signal raises :class:`Stop` wherever the main thread is (as Python's own SIGINT
  handler raises KeyboardInterrupt) and marks the process as ending; every later signal is
  ignored, so the cleanup (executor, node, rclpy) runs to its end. ``ros2 launch`` forwards
  SIGINT to its children and a terminal's Ctrl-C reaches the whole process group as well,
  so two signals in a row are the usual case;
* rclpy's own handlers, installed by ``rclpy.init`` on top of these, chain to them and wake
  the executor's wait, so a node blocked in ``spin_once`` sees the signal at once;
* an object of rclpy that the Stop interrupted half-built (a Task of the executor) fails in its
  ``__del__`` later; once a signal has come, :func:`_unraisable` drops that failure instead of
  printing its traceback.

A configuration the node cannot run with gives one line and status 2.
"""

from __future__ import annotations

import importlib
import os
import signal
import sys
import warnings

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
EXECUTOR_SHUTDOWN_TIMEOUT_S = 2.0


class Stop(BaseException):
    """A SIGINT or SIGTERM asked the process to end (a BaseException, as KeyboardInterrupt is)."""


class _Ending:
    """The Python-level handler of the stop signals, and what they have done so far.

    ``signalled``: a stop signal has arrived. ``closing``: the process is ending (a signal, an
    error, the end of the run) and ignores every further signal.
    """

    def __init__(self) -> None:
        self.signalled = False
        self.closing = False

    def handle(self, number: int, frame: object) -> None:
        if self.signalled or self.closing:
            return
        self.signalled = True
        raise Stop(signal.Signals(number).name)

    def close(self) -> None:
        """From now on the stop signals are ignored, by the kernel: Python resets the handlers it
        set to the default action when the interpreter finalizes, and a signal then would kill
        the process; an ignored one stays ignored to the end."""
        self.closing = True
        for number in STOP_SIGNALS:
            signal.signal(number, signal.SIG_IGN)


ENDING = _Ending()


def install_signal_handlers() -> None:
    """SIGINT and SIGTERM raise :class:`Stop` once, then are ignored."""
    for number in STOP_SIGNALS:
        signal.signal(number, ENDING.handle)
    sys.unraisablehook = _unraisable


def _unraisable(unraisable) -> None:
    """sys.unraisablehook: after a stop signal, drop the AttributeError of an rclpy object's ``__del__``
    (the Stop left it without the attributes its ``__init__`` had yet to set); report the rest."""
    where = getattr(unraisable.object, '__module__', None) or ''
    if ENDING.signalled and isinstance(unraisable.exc_value, AttributeError) and where.startswith('rclpy'):
        return
    sys.__unraisablehook__(unraisable)


def stop_requested() -> bool:
    """True once a SIGINT or SIGTERM has arrived: loops of a node's own end on it."""
    return ENDING.signalled


def spin(node, executor) -> None:
    """Spin until a signal, or until the context is shut down."""
    while not ENDING.signalled and executor.context.ok():
        executor.spin_once()


def run_node(name: str, make_node, args=None, *, body=spin, failures=()) -> int:
    """Run ``make_node()`` under ``body(node, executor)``; the process's exit status.

    Args:
        name: the node's name, for its error lines.
        make_node: builds the node (after rclpy.init); may raise params.ConfigError.
        args: the command line (rclpy's own, with --ros-args).
        body: what runs the node; by default the executor spins until a signal.
        failures: exception types that end the run with one line and status 1.
    """
    install_signal_handlers()
    node = executor = None
    status = 0
    try:
        from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

        from gyrocompass_sim.nodes.ros_parameters import init_ros, node_creation_error
        from gyrocompass_sim.sim import params

        try:
            init_ros(args)
            executor = SingleThreadedExecutor()
            try:
                with warnings.catch_warnings():
                    warnings.filterwarnings('ignore', message='Failed to fini rosout publisher',
                                            category=RuntimeWarning)
                    node = make_node()
            except RuntimeError as err:
                # rcl's RCLError (see init_ros): a namespace its parser let through, node.c refuses
                line = None if ENDING.signalled else node_creation_error(err, args)
                if line is None:
                    raise
                raise params.ConfigError(line) from None
            executor.add_node(node)
            body(node, executor)
        except params.ConfigError as err:
            ENDING.close()
            print(f'{name}: error: {err}', file=sys.stderr)
            status = 2
        except failures as err:
            ENDING.close()
            print(f'{name}: error: {err}', file=sys.stderr)
            status = 1
        except ExternalShutdownException:
            pass
        except Exception:
            # A signal that lands inside a pybind11 call of rclpy surfaces as a RuntimeError
            # ("Unable to convert call argument"); once a signal has come it is the shutdown.
            if not ENDING.signalled:
                raise
    except Stop:
        pass
    finally:
        ENDING.close()
        _close(executor, node)
    return status


def _close(executor, node) -> None:
    """Shut down the executor, destroy the node, shut down rclpy: each step whatever the others did."""
    if executor is not None:
        _quietly(executor.shutdown, EXECUTOR_SHUTDOWN_TIMEOUT_S)
    if node is not None:
        _quietly(node.destroy_node)
    if 'rclpy' in sys.modules:
        _quietly(sys.modules['rclpy'].try_shutdown)


def _quietly(step, *args) -> None:
    try:
        step(*args)
    except Exception:  # a step that a signal interrupted midway may fail; it has nothing left to free
        if not ENDING.signalled:
            raise


EXIT_WITH_PARENT = 'GYROCOMPASS_SIM_EXIT_WITH_PARENT'


def _exit_with_parent() -> bool:
    """With ``GYROCOMPASS_SIM_EXIT_WITH_PARENT=1`` (the launch files set it), have the kernel send
    this process SIGTERM when its parent dies: ``ros2 launch`` stopped by SIGTERM exits without
    stopping its processes. False if the parent is gone already."""
    if os.environ.get(EXIT_WITH_PARENT) != '1':
        return True
    from gyrocompass_sim.processes import die_with_parent

    die_with_parent()
    return os.getppid() != 1


def _console_script(module: str):
    def main() -> int:
        install_signal_handlers()
        if not _exit_with_parent():
            return 0
        try:
            status = importlib.import_module(module).main()
        except Stop:
            status = 0
        except Exception:
            # rclpy's import of its C extension turns any exception into an ImportError.
            if not ENDING.signalled:
                raise
            status = 0
        ENDING.close()
        return status

    main.__doc__ = f'``ros2 run gyrocompass_sim {module.rsplit(".", 1)[1]}``: {module}.main() under the stop handlers.'
    return main


gyrocompass_node = _console_script('gyrocompass_sim.nodes.gyrocompass_node')
stability_node = _console_script('gyrocompass_sim.nodes.stability_node')
recorder_node = _console_script('gyrocompass_sim.nodes.recorder_node')
heading_monitor = _console_script('gyrocompass_sim.nodes.heading_monitor')
