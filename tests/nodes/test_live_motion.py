"""The live input's message adapters (nodes/live_motion.py), without a graph: ShipMotion and Odometry to samples."""

import math

import pytest
from gyrocompass_msgs.msg import ShipMotion
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message

from gyrocompass_sim.physics.motion import carried
from gyrocompass_sim.nodes.live_motion import odometry_cdr_parts, odometry_parts, ship_motion_sample
from gyrocompass_sim.motion.odometry import odometry_sample
from gyrocompass_sim.physics.earth import EARTH
from gyrocompass_sim.sim.stamps import ns_to_sec_nanosec


def odometry(stamp_ns: int, heading_rad: float, v_north_mps: float, v_east_mps: float) -> Odometry:
    """An Odometry on REP-105: yaw = pi/2 - heading in ENU, the velocity rotated into the body frame (FLU)."""
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = (int(x) for x in ns_to_sec_nanosec(stamp_ns))
    yaw = math.pi / 2 - heading_rad
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    msg.twist.twist.linear.x = v_east_mps * math.cos(yaw) + v_north_mps * math.sin(yaw)
    msg.twist.twist.linear.y = -v_east_mps * math.sin(yaw) + v_north_mps * math.cos(yaw)
    return msg


@pytest.mark.parametrize('heading_deg, drift_deg', [(0.0, 0.0), (10.0, 3.0), (135.0, -5.0), (200.0, 0.5),
                                                    (359.0, 2.0)])
def test_odometry_gives_the_heading_and_the_course_it_was_made_from(heading_deg, drift_deg):
    speed = 7.5
    course = math.radians(heading_deg + drift_deg)
    msg = odometry(1_700_000_000_123_456_789, math.radians(heading_deg), speed * math.cos(course),
                   speed * math.sin(course))
    stamp_ns, orientation, velocity = odometry_parts(msg)
    sample = odometry_sample(stamp_ns, orientation, velocity, 0.9, 0.1)
    assert stamp_ns == 1_700_000_000_123_456_789
    assert math.isclose(sample.speed_mps, speed, rel_tol=1e-12)
    # The drift angle is the difference between course over ground and heading.
    assert abs(math.remainder(sample.course_rad - course, 2 * math.pi)) < 1e-12
    assert abs(math.remainder(sample.heading_rad - math.radians(heading_deg), 2 * math.pi)) < 1e-12


def test_ship_motion_gives_its_own_fields_and_the_course_of_its_velocity():
    msg = ShipMotion(latitude=0.95, longitude=-0.2, heading=1.0, speed=5.0, v_north=3.0, v_east=4.0)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 1_700_000_000, 5
    sample = ship_motion_sample(msg)
    assert (sample.stamp_ns, sample.latitude_rad, sample.longitude_rad, sample.speed_mps, sample.heading_rad) == \
        (1_700_000_000_000_000_005, 0.95, -0.2, 5.0, 1.0)
    assert math.isclose(sample.course_rad, math.atan2(4.0, 3.0), rel_tol=1e-15)


def test_a_ship_at_rest_has_no_course():
    assert math.isnan(ship_motion_sample(ShipMotion(heading=1.0)).course_rad)


@pytest.mark.parametrize('latitude_deg', [0.0, 45.0, 70.0])
def test_carried_position_follows_the_closed_form_of_a_northbound_and_an_eastbound_run(latitude_deg):
    phi = math.radians(latitude_deg)
    dt, v = 1.0, 10.0
    # Northbound: phi grows by v dt / R, the longitude stays.
    lat, lon = carried(phi, 0.3, v, 0.0, dt, EARTH)
    # (wrap_pi of the longitude costs an ulp or two)
    assert math.isclose(lat, phi + v * dt / EARTH.radius_m, rel_tol=0, abs_tol=1e-15)
    assert math.isclose(lon, 0.3, rel_tol=0, abs_tol=1e-15)
    # Eastbound: lambda grows by v dt / (R cos phi) (on a parallel, exact).
    lat, lon = carried(phi, 0.3, 0.0, v, dt, EARTH)
    assert lat == phi and math.isclose(lon, 0.3 + v * dt / (EARTH.radius_m * math.cos(phi)), rel_tol=1e-14)


@pytest.mark.parametrize('frame_id, child_frame_id', [('odom', 'base_link'), ('', ''), ('o', 'ab'), ('map', 'abc'),
                                                      ('abcdefg', 'h'), ('world_enu', 'ship/base_link_0')])
def test_odometry_cdr_parts_read_what_deserialization_gives(frame_id, child_frame_id):
    # Frame ids of 0 to 16 characters move the pose through every 8-byte alignment.
    msg = odometry(1_700_000_000_123_456_789, math.radians(37.0), 3.0, -4.0)
    msg.header.frame_id, msg.child_frame_id = frame_id, child_frame_id
    msg.pose.pose.orientation.x, msg.pose.pose.orientation.y = 0.01, -0.02
    msg.pose.covariance[0] = msg.twist.covariance[35] = 7.0
    msg.twist.twist.linear.z, msg.twist.twist.angular.z = 9.0, 11.0
    parts = odometry_cdr_parts(serialize_message(msg))
    assert parts == (frame_id, child_frame_id, *odometry_parts(msg))


@pytest.mark.parametrize('cut', [0, 1, 11, 20, 100, -1])
def test_odometry_cdr_parts_refuse_truncated_data_in_one_line(cut):
    data = serialize_message(odometry(1_700_000_000_000_000_000, 0.5, 1.0, 2.0))
    with pytest.raises(ValueError, match='too few|does not fit|not little-endian'):
        odometry_cdr_parts(data[:cut])


def test_odometry_cdr_parts_refuse_big_endian_cdr():
    data = serialize_message(odometry(1_700_000_000_000_000_000, 0.5, 1.0, 2.0))
    with pytest.raises(ValueError, match='not little-endian CDR'):
        odometry_cdr_parts(b'\x00\x00' + data[2:])
