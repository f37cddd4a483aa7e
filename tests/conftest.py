"""Shared test set-up: every ROS 2 process stays on loopback, in a domain of this run's own.

The domain keeps a test's graph apart from any other ROS 2 processes on the machine
(a developer's own nodes, a parallel test run), which would otherwise subscribe to the
same topics and slow or confuse the run.
"""

import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
