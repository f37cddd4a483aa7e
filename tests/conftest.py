"""Shared test set-up: every ROS 2 process stays on loopback, in a domain of this run's own.

The domain keeps a test's graph apart from any other ROS 2 processes on the machine
(a developer's own nodes, a parallel test run), which would otherwise subscribe to the
same topics and slow or confuse the run.
"""

import os
import random

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
# 1..101: the domains whose DDS ports stay below Linux's ephemeral range.
os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 101)))
# Loopback UDP only: Fast DDS's shared-memory segments outlive a process killed with -9 (the
# fault tests do that), and a stale one has silently swallowed a later test's traffic.
os.environ.setdefault('FASTDDS_BUILTIN_TRANSPORTS', 'UDPv4')
