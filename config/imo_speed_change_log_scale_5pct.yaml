# The run of config/imo_speed_change_auto.yaml with a speed log that reads 5 % high: at 20 kn
# the corrector takes out alpha* of 21 kn, leaving about -0.13 deg at 60 N, inside the 0.25 deg
# sec(latitude) = 0.5 deg of the residual under way; stopped, the log reads 0 and nothing is
# left. `gyrocompass report` PASSES every row.
/**/gyrocompass_node:
  ros__parameters:
    publish_rate_hz: 1.0
    seed: 2005
    start:
      latitude_deg: 60.0
      heading_deg: 0.0
      speed_kn: 20.0
    corrector:
      mode: auto
      log_scale_error_pct: 5.0
    noise:
      heading_stddev_deg: 0.05
      bias_stddev_deg: 0.05
      bias_correlation_time_s: 3600.0
      quantization_deg: 0.1
    maneuvers:
      kinds: [cruise, accelerate, cruise]
      durations_s: [18000.0, 120.0, 7200.0]
      turn_rates_dps: [0.0, 0.0, 0.0]
      speeds_kn: [20.0, 0.0, 0.0]
