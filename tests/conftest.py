"""Shared test set-up: every ROS 2 process stays on loopback."""

import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
