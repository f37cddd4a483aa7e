"""gyrocompass_sim: a ship gyrocompass simulator for ROS 2 Jazzy.

The physics core (:mod:`gyrocompass_sim.physics`) depends on numpy and scipy
only; the ROS adapters live in :mod:`gyrocompass_sim.nodes`.
"""

__version__ = '0.1.0'
