# IMO A.424 course-change check: under way at 20 kn on 000 deg at 45 N, settled, five hours
# on course (long enough for ISO 22090-1's settle point: three readings 30 min apart, then
# 10 readings 20 min apart), a 180 deg turn to starboard at 1 deg/s, then two hours on the
# reciprocal course. `gyrocompass report` judges the error after the turn against 3 deg.
/**/gyrocompass_node:
  ros__parameters:
    publish_rate_hz: 1.0
    seed: 180
    start:
      latitude_deg: 45.0
      heading_deg: 0.0
      speed_kn: 20.0
    noise:
      heading_stddev_deg: 0.05
      bias_stddev_deg: 0.05
      bias_correlation_time_s: 3600.0
      quantization_deg: 0.1
    maneuvers:
      kinds: [cruise, turn, cruise]
      durations_s: [18000.0, 180.0, 7200.0]
      turn_rates_dps: [0.0, 1.0, 0.0]
      speeds_kn: [20.0, 20.0, 20.0]
