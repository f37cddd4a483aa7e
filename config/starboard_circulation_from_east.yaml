# Starboard circulations at 0.5 deg/s at 15 kn, 50 N, entered from an easterly heading.
/**/gyrocompass_node:
  ros__parameters:
    publish_rate_hz: 10.0
    duration_s: 7200.0
    seed: 4
    start:
      latitude_deg: 50.0
      heading_deg: 90.0
      speed_kn: 15.0
    maneuvers:
      kinds: [cruise, turn]
      durations_s: [600.0, 2880.0]
      turn_rates_dps: [0.0, 0.5]
      speeds_kn: [15.0, 15.0]
