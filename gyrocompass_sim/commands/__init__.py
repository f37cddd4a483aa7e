"""Subcommands of the ``gyrocompass`` command line, one module each.

Each module defines ``register(subparsers)``, which adds its parser and sets
``func`` to its ``run(args) -> int``. Heavy imports live inside ``run`` so that
``gyrocompass --help`` stays fast.
"""

# In the order ``gyrocompass --help`` lists them.
COMMANDS = ('run', 'replay', 'check', 'stability', 'plot', 'report', 'sweep')
