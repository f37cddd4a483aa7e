# Northbound at 20 kn at 55 N, a 180 deg turn to starboard at 1 deg/s, an hour on the
# reciprocal course, then a speed change from 20 to 10 kn over two minutes.
/**/gyrocompass_node:
  ros__parameters:
    publish_rate_hz: 10.0
    seed: 5
    start:
      latitude_deg: 55.0
      heading_deg: 0.0
      speed_kn: 20.0
    maneuvers:
      kinds: [cruise, turn, cruise, accelerate, cruise]
      durations_s: [3600.0, 180.0, 3600.0, 120.0, 3600.0]
      turn_rates_dps: [0.0, 1.0, 0.0, 0.0, 0.0]
      speeds_kn: [20.0, 20.0, 20.0, 10.0, 10.0]
