# The default scenario: a moored ship at 45 N, the compass switched on 10 deg off its
# equilibrium, settling for six hours (the IMO A.424 settling time).
/**/gyrocompass_node:
  ros__parameters:
    model: koshlyakov
    publish_rate_hz: 10.0
    real_time_factor: 1.0
    duration_s: 21600.0
    seed: 1
    start:
      latitude_deg: 45.0
      longitude_deg: 10.0
      heading_deg: 0.0
      speed_kn: 0.0
    gyro:
      damping_b1: 2.5e-4
      damping_b2: 2.5e-4
      initial_azimuth_error_deg: 10.0
    noise:
      heading_stddev_deg: 0.02
      bias_stddev_deg: 0.02
      bias_correlation_time_s: 1800.0
      quantization_deg: 0.1
