# IMO A.424 speed-change check: settled at 20 kn on 000 deg at 45 N for five hours, a rapid
# speed change to 5 kn in two minutes, then two hours at the new speed. `gyrocompass
# report` judges the error after the speed change against 2 deg.
gyrocompass_node:
  ros__parameters:
    publish_rate_hz: 1.0
    seed: 2005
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
      kinds: [cruise, accelerate, cruise]
      durations_s: [18000.0, 120.0, 7200.0]
      turn_rates_dps: [0.0, 0.0, 0.0]
      speeds_kn: [20.0, 5.0, 5.0]
