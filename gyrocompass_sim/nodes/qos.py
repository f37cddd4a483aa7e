"""The QoS profiles of the simulation's topics."""

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

# Deep enough that a paced publisher never overwrites what a subscriber has not taken.
RELIABLE_DEPTH = 1000
PACING_SAMPLES = 100  # samples between waits for acknowledgement when running unpaced by the clock


def topic_qos(name: str) -> QoSProfile:
    """``reliable`` (the default: reliable, volatile, keep last 1000) or ``sensor_data``."""
    if name == 'sensor_data':
        return qos_profile_sensor_data
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=RELIABLE_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
