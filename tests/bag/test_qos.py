"""QoS profiles in rosbag2's two spellings (metadata.yaml sequence, channel-metadata string)."""

from __future__ import annotations

import pytest
import yaml
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

from gyrocompass_sim.bag import qos as qos_mod
from gyrocompass_sim.bag.qos import INFINITE_NS, QosProfile

PROFILES = [
    QosProfile(),
    QosProfile(history='keep_last', depth=1000),
    QosProfile(history='keep_all', reliability='best_effort', durability='transient_local',
               deadline_ns=1_500_000_000, lifespan_ns=7, liveliness='manual_by_topic',
               liveliness_lease_duration_ns=0, avoid_ros_namespace_conventions=True),
]

# rosbag2 Jazzy's channel metadata for a reliable default publisher, as yaml-cpp dumps it.
JAZZY_CHANNEL_STRING = """- history: unknown
  depth: 0
  reliability: reliable
  durability: volatile
  deadline:
    sec: 9223372036
    nsec: 854775807
  lifespan:
    sec: 9223372036
    nsec: 854775807
  liveliness: automatic
  liveliness_lease_duration:
    sec: 9223372036
    nsec: 854775807
  avoid_ros_namespace_conventions: false"""


def test_the_channel_string_of_a_default_publisher_is_jazzys():
    assert qos_mod.dump_profiles([qos_mod.RELIABLE]) == JAZZY_CHANNEL_STRING


@pytest.mark.parametrize('profiles', [PROFILES[:1], PROFILES[1:2], PROFILES, []])
def test_string_and_sequence_forms_parse_to_the_same_profiles(profiles):
    as_string = qos_mod.dump_profiles(profiles)
    as_sequence = yaml.safe_load(qos_mod.dump_yaml(qos_mod.to_yaml_list(profiles)))
    assert qos_mod.parse_profiles(as_string) == tuple(profiles)
    assert qos_mod.parse_profiles(as_sequence or []) == tuple(profiles)


def test_version_8_integers_and_foxy_infinities_parse():
    # rosbag2 <= 8 wrote enum integers; Foxy-era rmw wrote other "infinite" durations.
    v8 = """- history: 3
  depth: 0
  reliability: 1
  durability: 2
  deadline: {sec: 2147483647, nsec: 4294967295}
  lifespan: {sec: 9223372036, nsec: 854775807}
  liveliness: 1
  liveliness_lease_duration: {sec: 2147483647, nsec: 2147483647}
  avoid_ros_namespace_conventions: false"""
    assert qos_mod.parse_profiles(v8) == (QosProfile(),)


@pytest.mark.parametrize('text', ['- history: keep_last', 'not: [yaml', '42'])
def test_broken_profiles_are_value_errors(text):
    with pytest.raises(ValueError):
        qos_mod.parse_profiles(text)


def test_rclpy_profiles_convert_both_ways():
    from rclpy.duration import Duration

    profile = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=3,
                         reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         deadline=Duration(seconds=2))
    ours = qos_mod.from_rclpy(profile)
    assert (ours.history, ours.depth, ours.reliability, ours.durability, ours.deadline_ns) == (
        'keep_last', 3, 'best_effort', 'transient_local', 2_000_000_000)
    offer = qos_mod.to_rclpy_offer([ours], default_depth=10)
    assert offer.reliability == ReliabilityPolicy.BEST_EFFORT
    assert offer.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert offer.deadline.nanoseconds == 2_000_000_000
    assert offer.history == HistoryPolicy.KEEP_LAST and offer.depth == 10
    # Infinite durations stay unset in the offer: rmw's default is infinite.
    assert qos_mod.to_rclpy_offer([QosProfile()]).deadline.nanoseconds == 0
    assert qos_mod.from_rclpy(qos_profile_sensor_data).reliability == 'best_effort'


@pytest.mark.parametrize('offers, prefer_reliable, reliability, durability', [
    ([qos_mod.RELIABLE], True, ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE),
    ([qos_mod.RELIABLE, qos_mod.SENSOR_DATA], True, ReliabilityPolicy.BEST_EFFORT,
     DurabilityPolicy.VOLATILE),
    ([qos_mod.RELIABLE], False, ReliabilityPolicy.BEST_EFFORT, DurabilityPolicy.VOLATILE),
    ([QosProfile(durability='transient_local')] * 2, True, ReliabilityPolicy.RELIABLE,
     DurabilityPolicy.TRANSIENT_LOCAL),
    ([QosProfile(durability='transient_local'), qos_mod.RELIABLE], True,
     ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE),
])
def test_the_request_matches_every_offer(offers, prefer_reliable, reliability, durability):
    request = qos_mod.request_for_offers(offers, prefer_reliable=prefer_reliable, depth=7)
    assert (request.reliability, request.durability, request.depth) == (
        reliability, durability, 7)


def test_invalid_profiles_are_refused():
    with pytest.raises(ValueError):
        QosProfile(reliability='sometimes')
    with pytest.raises(ValueError):
        QosProfile(deadline_ns=INFINITE_NS + 1)
