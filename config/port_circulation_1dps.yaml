# Port circulations at 1 deg/s (a full circle every 6 min) at 20 kn, 60 N, from a
# southerly heading as in Koshlyakov section 4, for one hour, then cruising on.
/**/gyrocompass_node:
  ros__parameters:
    publish_rate_hz: 10.0
    duration_s: 7200.0
    seed: 3
    start:
      latitude_deg: 60.0
      heading_deg: 180.0
      speed_kn: 20.0
    maneuvers:
      kinds: [cruise, turn]
      durations_s: [600.0, 3600.0]
      turn_rates_dps: [0.0, -1.0]
      speeds_kn: [20.0, 20.0]
